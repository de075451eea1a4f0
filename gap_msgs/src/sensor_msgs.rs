//! `sensor_msgs`: Image, CameraInfo (+ RegionOfInterest), JointState.

use serde::{Deserialize, Serialize};

use crate::Bytes;
use crate::std_msgs::Header;

/// `sensor_msgs/msg/Image`. `data` is [`Bytes`]: encoded as one byte string, never per element.
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq, Default)]
pub struct Image {
    pub header: Header,
    pub height: u32,
    pub width: u32,
    /// `rgb8`, `32FC1` (depth in metres), ... (sensor_msgs/image_encodings.hpp)
    pub encoding: String,
    pub is_bigendian: u8,
    /// Full row length in bytes.
    pub step: u32,
    pub data: Bytes,
}
crate::message!(Image, "sensor_msgs/msg/Image", "interfaces/sensor_msgs/msg/Image.msg");

/// `sensor_msgs/msg/RegionOfInterest`
#[derive(Serialize, Deserialize, Debug, Clone, Copy, PartialEq, Default)]
pub struct RegionOfInterest {
    pub x_offset: u32,
    pub y_offset: u32,
    pub height: u32,
    pub width: u32,
    pub do_rectify: bool,
}
crate::message!(
    RegionOfInterest,
    "sensor_msgs/msg/RegionOfInterest",
    "interfaces/sensor_msgs/msg/RegionOfInterest.msg"
);

/// `sensor_msgs/msg/CameraInfo` (`k`, `r` row-major 3×3, `p` row-major 3×4).
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq, Default)]
pub struct CameraInfo {
    pub header: Header,
    pub height: u32,
    pub width: u32,
    pub distortion_model: String,
    pub d: Vec<f64>,
    pub k: [f64; 9],
    pub r: [f64; 9],
    pub p: [f64; 12],
    pub binning_x: u32,
    pub binning_y: u32,
    pub roi: RegionOfInterest,
}
crate::message!(CameraInfo, "sensor_msgs/msg/CameraInfo", "interfaces/sensor_msgs/msg/CameraInfo.msg");

/// `sensor_msgs/msg/JointState`: match joints by `name`, never by position in the arrays.
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq, Default)]
pub struct JointState {
    pub header: Header,
    pub name: Vec<String>,
    pub position: Vec<f64>,
    pub velocity: Vec<f64>,
    pub effort: Vec<f64>,
}
crate::message!(JointState, "sensor_msgs/msg/JointState", "interfaces/sensor_msgs/msg/JointState.msg");

/// Distortion model names (sensor_msgs/distortion_models.hpp).
pub mod distortion_models {
    pub const PLUMB_BOB: &str = "plumb_bob";
    pub const RATIONAL_POLYNOMIAL: &str = "rational_polynomial";
    pub const EQUIDISTANT: &str = "equidistant";
}

/// Image encodings gap uses (sensor_msgs/image_encodings.hpp).
pub mod image_encodings {
    pub const RGB8: &str = "rgb8";
    pub const BGR8: &str = "bgr8";
    pub const MONO8: &str = "mono8";
    /// Depth in metres.
    pub const TYPE_32FC1: &str = "32FC1";
    /// Depth in millimetres.
    pub const TYPE_16UC1: &str = "16UC1";
}
