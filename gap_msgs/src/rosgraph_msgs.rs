//! `rosgraph_msgs`: Clock (`/clock`, the simulated time that nodes with `use_sim_time` follow).

use serde::{Deserialize, Serialize};

use crate::builtin_interfaces::Time;

/// `rosgraph_msgs/msg/Clock`
#[derive(Serialize, Deserialize, Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Clock {
    pub clock: Time,
}
crate::message!(Clock, "rosgraph_msgs/msg/Clock", "interfaces/rosgraph_msgs/msg/Clock.msg");
