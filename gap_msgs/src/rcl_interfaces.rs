//! `rcl_interfaces`: Log (`/rosout`).

use serde::{Deserialize, Serialize};

use crate::builtin_interfaces::Time;

/// `rcl_interfaces/msg/Log`
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq, Default)]
pub struct Log {
    pub stamp: Time,
    pub level: u8,
    pub name: String,
    pub msg: String,
    pub file: String,
    pub function: String,
    pub line: u32,
}
crate::message!(Log, "rcl_interfaces/msg/Log", "interfaces/rcl_interfaces/msg/Log.msg");

impl Log {
    pub const DEBUG: u8 = 10;
    pub const INFO: u8 = 20;
    pub const WARN: u8 = 30;
    pub const ERROR: u8 = 40;
    pub const FATAL: u8 = 50;
}
