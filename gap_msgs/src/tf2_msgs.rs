//! `tf2_msgs`: TFMessage (`/tf`, `/tf_static`).

use serde::{Deserialize, Serialize};

use crate::geometry_msgs::TransformStamped;

/// `tf2_msgs/msg/TFMessage`
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq, Default)]
pub struct TFMessage {
    pub transforms: Vec<TransformStamped>,
}
crate::message!(TFMessage, "tf2_msgs/msg/TFMessage", "interfaces/tf2_msgs/msg/TFMessage.msg");
