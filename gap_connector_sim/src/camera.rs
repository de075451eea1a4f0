//! Cameras: OpenCV-convention poses and intrinsics, lazy offscreen rendering (EGL), ray-cast
//! segmentation, and the agentview video buffer.
//!
//! **Optical convention**: [`Sim::camera_pose`] is camera-to-world with the OpenCV axes
//! (x right, y down, z forward along the optical axis), not MuJoCo's (-z forward, y up).
//! Pixel `(u, v)` (column, row, origin top-left, integer coordinates at pixel centres) sees
//! direction `((u - cx)/fx, (v - cy)/fy, 1)`, with `cx = (W-1)/2`, `cy = (H-1)/2`,
//! `fx = fy = (H/2) / tan(fovy/2)`. Depth is z-depth in metres along the optical axis.

use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use mujoco_rs::prelude::*;
use mujoco_rs::renderer::MjRenderer;
use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};

use crate::error::{Result, SimError};
use crate::pose::Pose;
use crate::scene::CAMERAS;
use crate::sim::{Sim, mat_to_quat};

/// Which images to produce.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RenderRequest {
    /// RGB uint8.
    pub rgb: bool,
    /// Depth float32 metres.
    pub depth: bool,
    /// Per-pixel body ids (ray cast, -1 = nothing).
    pub segmentation: bool,
}

impl Default for RenderRequest {
    fn default() -> Self {
        Self { rgb: true, depth: true, segmentation: false }
    }
}

/// One camera image set.
#[derive(Debug, Clone)]
pub struct CameraFrame {
    /// Camera name.
    pub name: String,
    /// Width, pixels.
    pub width: usize,
    /// Height, pixels.
    pub height: usize,
    /// RGB, row-major H×W×3 (empty if not requested).
    pub rgb: Vec<u8>,
    /// Depth, row-major H×W metres (empty if not requested).
    pub depth: Vec<f32>,
    /// Body id per pixel, row-major H×W, -1 where the ray hits nothing (empty if not
    /// requested); map ids to names with [`Sim::body_name`].
    pub segmentation: Vec<i32>,
    /// 3×3 pinhole intrinsics, row-major.
    pub intrinsics: [[f64; 3]; 3],
    /// Camera-to-world, OpenCV optical axes.
    pub pose: Pose,
}

/// What [`Sim::save_video`] wrote.
#[derive(Debug, Clone, PartialEq)]
pub struct VideoReport {
    /// Whether the file was written.
    pub success: bool,
    /// The path written (may differ from the request in extension, see `save_video`).
    pub file_path: PathBuf,
    /// Frames in the file.
    pub num_frames: usize,
    /// Encoder problem, if any.
    pub error: Option<String>,
}

impl Sim {
    /// Camera names.
    pub fn camera_names(&self) -> Vec<&'static str> {
        CAMERAS.to_vec()
    }

    fn camera_id(&self, name: &str) -> Result<usize> {
        CAMERAS.iter().position(|c| *c == name).map(|i| self.ids.cameras[i]).ok_or_else(|| SimError::UnknownCamera {
            name: name.to_string(),
            known: CAMERAS.iter().map(|s| s.to_string()).collect(),
        })
    }

    fn optical_pose(&self, cam: usize) -> Isometry3<f64> {
        let p = self.data.cam_xpos()[cam];
        let r_mj = mat_to_quat(&self.data.cam_xmat()[cam]);
        // MuJoCo camera: x right, y up, looks along -z. OpenCV: x right, y down, z forward.
        let flip = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(Matrix3::new(
            1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, -1.0,
        )));
        Isometry3::from_parts(Translation3::new(p[0], p[1], p[2]), r_mj * flip)
    }

    /// Camera-to-world pose in the OpenCV optical convention (z forward, y down).
    pub fn camera_pose(&self, name: &str) -> Result<Pose> {
        let cam = self.camera_id(name)?;
        Ok(Pose::from_isometry(&self.optical_pose(cam)))
    }

    /// 3×3 pinhole intrinsics for the configured image size.
    pub fn intrinsics(&self, name: &str) -> Result<[[f64; 3]; 3]> {
        let cam = self.camera_id(name)?;
        Ok(self.intrinsics_of(cam))
    }

    fn intrinsics_of(&self, cam: usize) -> [[f64; 3]; 3] {
        let fovy = self.model.cam_fovy()[cam].to_radians();
        let (w, h) = (self.config.width as f64, self.config.height as f64);
        let f = (h / 2.0) / (fovy / 2.0).tan();
        [[f, 0.0, (w - 1.0) / 2.0], [0.0, f, (h - 1.0) / 2.0], [0.0, 0.0, 1.0]]
    }

    fn ensure_renderer(&mut self) -> Result<()> {
        if self.renderer.is_none() {
            let r = MjRenderer::builder()
                .width(self.config.width as u32)
                .height(self.config.height as u32)
                .rgb(true)
                .depth(true)
                .build(&self.model)
                .map_err(|e| SimError::Render(e.to_string()))?;
            self.renderer = Some(r);
        }
        Ok(())
    }

    /// Renders one camera. The renderer (an EGL context) is created on first use.
    pub fn render(&mut self, name: &str, req: RenderRequest) -> Result<CameraFrame> {
        let cam = self.camera_id(name)?;
        let (w, h) = (self.config.width, self.config.height);
        let mut rgb = Vec::new();
        let mut depth = Vec::new();
        if req.rgb || req.depth {
            self.ensure_renderer()?;
            let Some(r) = self.renderer.as_mut() else {
                return Err(SimError::Render("no renderer".into()));
            };
            r.set_camera(MjvCamera::new_fixed(cam));
            r.sync_data(&mut self.data).map_err(|e| SimError::Render(e.to_string()))?;
            r.render().map_err(|e| SimError::Render(e.to_string()))?;
            if req.rgb {
                rgb = r.rgb_flat().map(<[u8]>::to_vec).unwrap_or_default();
            }
            if req.depth {
                depth = r.depth_flat().map(<[f32]>::to_vec).unwrap_or_default();
            }
        }
        let segmentation = if req.segmentation { self.segmentation(cam) } else { Vec::new() };
        Ok(CameraFrame {
            name: name.to_string(),
            width: w,
            height: h,
            rgb,
            depth,
            segmentation,
            intrinsics: self.intrinsics_of(cam),
            pose: Pose::from_isometry(&self.optical_pose(cam)),
        })
    }

    /// Ray-cast segmentation: body id hit by each pixel's ray, -1 for none.
    fn segmentation(&mut self, cam: usize) -> Vec<i32> {
        let k = self.intrinsics_of(cam);
        let pose = self.optical_pose(cam);
        let (w, h) = (self.config.width, self.config.height);
        let mut dirs = Vec::with_capacity(w * h);
        for v in 0..h {
            for u in 0..w {
                let d = Vector3::new((u as f64 - k[0][2]) / k[0][0], (v as f64 - k[1][2]) / k[1][1], 1.0);
                let dw = pose.rotation * d.normalize();
                dirs.push([dw.x, dw.y, dw.z]);
            }
        }
        let p = pose.translation.vector;
        let (geoms, _dist) = self.data.multi_ray(&[p.x, p.y, p.z], &dirs, None, true, None, 100.0, None);
        let geom_body = self.model.geom_bodyid();
        geoms.into_iter().map(|g| g.map_or(-1, |g| geom_body[g])).collect()
    }

    /// Starts/stops buffering one agentview RGB frame per control step; `clear` drops the buffer.
    pub fn enable_video(&mut self, enabled: bool, clear: bool) {
        self.video_enabled = enabled;
        if clear {
            self.video_frames.clear();
        }
    }

    /// Frames buffered so far.
    pub fn video_frame_count(&self) -> usize {
        self.video_frames.len()
    }

    pub(crate) fn capture_video_frame(&mut self) {
        let req = RenderRequest { rgb: true, depth: false, segmentation: false };
        if let Ok(f) = self.render(CAMERAS[0], req) {
            self.video_frames.push(f.rgb);
        }
    }

    /// Writes the buffered frames. An `.mp4` path uses `ffmpeg` (H.264) when it is on `PATH`;
    /// otherwise (or for any other extension) an animated GIF is written, with the extension
    /// changed to `.gif`. An empty buffer gives `success: true, num_frames: 0`; encoder
    /// failures are reported in the result, not raised.
    pub fn save_video(&mut self, path: &Path, fps: u32, clear: bool) -> VideoReport {
        let n = self.video_frames.len();
        let fps = if fps == 0 { 20 } else { fps };
        let report = if n == 0 {
            VideoReport { success: true, file_path: path.to_path_buf(), num_frames: 0, error: None }
        } else {
            let is_mp4 = path.extension().is_some_and(|e| e.eq_ignore_ascii_case("mp4"));
            let res = if is_mp4 && ffmpeg_available() {
                self.write_mp4(path, fps).map(|_| path.to_path_buf())
            } else {
                let gif_path = path.with_extension("gif");
                self.write_gif(&gif_path, fps).map(|_| gif_path)
            };
            match res {
                Ok(p) => VideoReport { success: true, file_path: p, num_frames: n, error: None },
                Err(e) => VideoReport {
                    success: false,
                    file_path: path.to_path_buf(),
                    num_frames: 0,
                    error: Some(e.to_string()),
                },
            }
        };
        if clear {
            self.video_frames.clear();
        }
        report
    }

    fn write_gif(&self, path: &Path, fps: u32) -> Result<()> {
        let io = |source| SimError::Io { path: path.display().to_string(), source };
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(io)?;
        }
        let file = std::fs::File::create(path).map_err(io)?;
        let (w, h) = (self.config.width as u16, self.config.height as u16);
        let mut enc =
            gif::Encoder::new(std::io::BufWriter::new(file), w, h, &[]).map_err(|e| SimError::Encode(e.to_string()))?;
        enc.set_repeat(gif::Repeat::Infinite).map_err(|e| SimError::Encode(e.to_string()))?;
        let delay = (100.0 / f64::from(fps)).round().max(1.0) as u16;
        for rgb in &self.video_frames {
            let mut frame = gif::Frame::from_rgb_speed(w, h, rgb, 20);
            frame.delay = delay;
            enc.write_frame(&frame).map_err(|e| SimError::Encode(e.to_string()))?;
        }
        Ok(())
    }

    fn write_mp4(&self, path: &Path, fps: u32) -> Result<()> {
        let size = format!("{}x{}", self.config.width, self.config.height);
        let mut child = Command::new("ffmpeg")
            .args(["-y", "-loglevel", "error", "-f", "rawvideo", "-pix_fmt", "rgb24", "-s", &size, "-r"])
            .arg(fps.to_string())
            .args(["-i", "-", "-c:v", "libx264", "-pix_fmt", "yuv420p"])
            .arg(path)
            .stdin(Stdio::piped())
            .spawn()
            .map_err(|source| SimError::Io { path: "ffmpeg".into(), source })?;
        if let Some(mut stdin) = child.stdin.take() {
            for f in &self.video_frames {
                stdin.write_all(f).map_err(|source| SimError::Io { path: "ffmpeg stdin".into(), source })?;
            }
        }
        let status = child.wait().map_err(|source| SimError::Io { path: "ffmpeg".into(), source })?;
        if status.success() { Ok(()) } else { Err(SimError::Encode(format!("ffmpeg exited with {status}"))) }
    }
}

fn ffmpeg_available() -> bool {
    Command::new("ffmpeg")
        .arg("-version")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success())
}

/// Writes an RGB image as PNG (debug helper).
pub fn write_png(path: &Path, width: usize, height: usize, rgb: &[u8]) -> Result<()> {
    let io = |source| SimError::Io { path: path.display().to_string(), source };
    let file = std::fs::File::create(path).map_err(io)?;
    let mut enc = png::Encoder::new(std::io::BufWriter::new(file), width as u32, height as u32);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    let mut wr = enc.write_header().map_err(|e| SimError::Encode(e.to_string()))?;
    wr.write_image_data(rgb).map_err(|e| SimError::Encode(e.to_string()))?;
    Ok(())
}
