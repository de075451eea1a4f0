//! `sensor_msgs/Image` → gap arrays: colour images become uint8 H×W×3 (RGB), depth images
//! float32 H×W in metres, as the sim connector's observations have them.
//!
//! Colour: `rgb8`, `bgr8`, `rgba8`, `bgra8`, `mono8`. Depth: `32FC1` (metres; NaN and ±inf
//! pass through) and `16UC1` (millimetres; 0 = no reading becomes NaN). Rows may be padded
//! (`step` > width × pixel size); `is_bigendian` is honoured for depth.

use gap_core::NdArray;
use gap_msgs::sensor_msgs::{Image, image_encodings};

/// Why an image cannot be converted.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ImageError {
    /// An encoding the connector does not convert.
    #[error("unsupported {kind} encoding `{encoding}` (supported: {supported})")]
    Encoding {
        /// `colour` or `depth`.
        kind: &'static str,
        /// The image's encoding.
        encoding: String,
        /// What would work.
        supported: &'static str,
    },
    /// `data` is shorter than `height × step`, or `step` is shorter than a row.
    #[error("image {width}x{height} `{encoding}` with step {step} has {len} bytes of data")]
    Size {
        /// Width in pixels.
        width: u32,
        /// Height in pixels.
        height: u32,
        /// Encoding.
        encoding: String,
        /// Row length in bytes.
        step: u32,
        /// Bytes present.
        len: usize,
    },
}

fn rows<'a>(img: &'a Image, pixel_bytes: usize) -> Result<impl Iterator<Item = &'a [u8]> + 'a, ImageError> {
    let (w, h, step) = (img.width as usize, img.height as usize, img.step as usize);
    let row = w * pixel_bytes;
    let data = &img.data.0;
    if step < row || data.len() < step * h.saturating_sub(1) + row {
        return Err(ImageError::Size {
            width: img.width,
            height: img.height,
            encoding: img.encoding.clone(),
            step: img.step,
            len: data.len(),
        });
    }
    Ok((0..h).map(move |r| &data[r * step..r * step + row]))
}

fn array_size(img: &Image) -> ImageError {
    ImageError::Size {
        width: img.width,
        height: img.height,
        encoding: img.encoding.clone(),
        step: img.step,
        len: img.data.0.len(),
    }
}

/// A colour image as uint8 H×W×3 RGB.
pub fn rgb_array(img: &Image) -> Result<NdArray, ImageError> {
    let (w, h) = (img.width as usize, img.height as usize);
    let (bytes, order): (usize, [usize; 3]) = match img.encoding.as_str() {
        image_encodings::RGB8 => (3, [0, 1, 2]),
        image_encodings::BGR8 => (3, [2, 1, 0]),
        "rgba8" => (4, [0, 1, 2]),
        "bgra8" => (4, [2, 1, 0]),
        image_encodings::MONO8 | "8UC1" => (1, [0, 0, 0]),
        other => {
            return Err(ImageError::Encoding {
                kind: "colour",
                encoding: other.into(),
                supported: "rgb8, bgr8, rgba8, bgra8, mono8",
            });
        }
    };
    let mut out = Vec::with_capacity(w * h * 3);
    for row in rows(img, bytes)? {
        for px in row.chunks_exact(bytes) {
            out.extend(order.iter().map(|&c| px[c]));
        }
    }
    NdArray::from_u8(vec![h, w, 3], out).map_err(|_| array_size(img))
}

/// A depth image as float32 H×W metres.
pub fn depth_array(img: &Image) -> Result<NdArray, ImageError> {
    let (w, h) = (img.width as usize, img.height as usize);
    let big = img.is_bigendian != 0;
    let mut out = Vec::with_capacity(w * h);
    match img.encoding.as_str() {
        image_encodings::TYPE_32FC1 => {
            for row in rows(img, 4)? {
                for b in row.chunks_exact(4) {
                    let b = [b[0], b[1], b[2], b[3]];
                    out.push(if big { f32::from_be_bytes(b) } else { f32::from_le_bytes(b) });
                }
            }
        }
        image_encodings::TYPE_16UC1 | "mono16" => {
            for row in rows(img, 2)? {
                for b in row.chunks_exact(2) {
                    let b = [b[0], b[1]];
                    let mm = if big { u16::from_be_bytes(b) } else { u16::from_le_bytes(b) };
                    out.push(if mm == 0 { f32::NAN } else { f32::from(mm) / 1000.0 });
                }
            }
        }
        other => {
            return Err(ImageError::Encoding { kind: "depth", encoding: other.into(), supported: "32FC1, 16UC1" });
        }
    }
    NdArray::from_f32(vec![h, w], &out).map_err(|_| array_size(img))
}

#[cfg(test)]
mod tests {
    use super::*;
    use gap_msgs::Bytes;

    fn image(encoding: &str, w: u32, h: u32, step: u32, data: Vec<u8>) -> Image {
        Image { width: w, height: h, encoding: encoding.into(), step, data: Bytes(data), ..Default::default() }
    }

    #[test]
    fn colour_encodings_become_rgb() {
        let rgb = rgb_array(&image("rgb8", 2, 1, 6, vec![1, 2, 3, 4, 5, 6])).unwrap();
        assert_eq!((rgb.shape(), rgb.bytes()), (&[1, 2, 3][..], &[1, 2, 3, 4, 5, 6][..]));
        let bgr = rgb_array(&image("bgr8", 2, 1, 6, vec![1, 2, 3, 4, 5, 6])).unwrap();
        assert_eq!(bgr.bytes(), &[3, 2, 1, 6, 5, 4]);
        let bgra = rgb_array(&image("bgra8", 1, 1, 4, vec![1, 2, 3, 255])).unwrap();
        assert_eq!(bgra.bytes(), &[3, 2, 1]);
        let mono = rgb_array(&image("mono8", 1, 2, 4, vec![7, 0, 0, 0, 9])).unwrap();
        assert_eq!((mono.shape(), mono.bytes()), (&[2, 1, 3][..], &[7, 7, 7, 9, 9, 9][..]));
        assert!(matches!(rgb_array(&image("yuv422", 1, 1, 2, vec![0, 0])), Err(ImageError::Encoding { .. })));
        assert!(matches!(rgb_array(&image("rgb8", 2, 2, 6, vec![0; 8])), Err(ImageError::Size { .. })));
    }

    #[test]
    fn depth_encodings_become_metres() {
        let mut data = 1.25f32.to_le_bytes().to_vec();
        data.extend(f32::NAN.to_le_bytes());
        let d = depth_array(&image("32FC1", 2, 1, 8, data)).unwrap();
        let v = d.to_f32_vec().unwrap();
        assert_eq!(d.shape(), &[1, 2]);
        assert_eq!(v[0], 1.25);
        assert!(v[1].is_nan());
        let mut be = image("32FC1", 1, 1, 4, 2.5f32.to_be_bytes().to_vec());
        be.is_bigendian = 1;
        assert_eq!(depth_array(&be).unwrap().to_f32_vec().unwrap(), vec![2.5]);
        let mm = depth_array(&image("16UC1", 2, 1, 4, [1500u16.to_le_bytes(), 0u16.to_le_bytes()].concat())).unwrap();
        let v = mm.to_f32_vec().unwrap();
        assert_eq!(v[0], 1.5);
        assert!(v[1].is_nan());
        assert!(matches!(depth_array(&image("rgb8", 1, 1, 3, vec![0; 3])), Err(ImageError::Encoding { .. })));
    }
}
