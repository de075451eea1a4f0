//! `diagnostic_msgs`: DiagnosticArray, DiagnosticStatus and KeyValue (node health on
//! `/diagnostics`).

use serde::{Deserialize, Serialize};

use crate::std_msgs::Header;

/// `diagnostic_msgs/msg/KeyValue`
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq, Eq, Default)]
pub struct KeyValue {
    pub key: String,
    pub value: String,
}
crate::message!(KeyValue, "diagnostic_msgs/msg/KeyValue", "interfaces/diagnostic_msgs/msg/KeyValue.msg");

impl KeyValue {
    pub fn new(key: impl Into<String>, value: impl ToString) -> Self {
        KeyValue { key: key.into(), value: value.to_string() }
    }
}

/// `diagnostic_msgs/msg/DiagnosticStatus`
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq, Eq, Default)]
pub struct DiagnosticStatus {
    /// One of [`DiagnosticStatus::OK`], `WARN`, `ERROR`, `STALE` (the `.msg` type is `byte`).
    pub level: u8,
    pub name: String,
    pub message: String,
    pub hardware_id: String,
    pub values: Vec<KeyValue>,
}
crate::message!(
    DiagnosticStatus,
    "diagnostic_msgs/msg/DiagnosticStatus",
    "interfaces/diagnostic_msgs/msg/DiagnosticStatus.msg"
);

impl DiagnosticStatus {
    pub const OK: u8 = 0;
    pub const WARN: u8 = 1;
    pub const ERROR: u8 = 2;
    pub const STALE: u8 = 3;
}

/// `diagnostic_msgs/msg/DiagnosticArray` (what `/diagnostics` carries).
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq, Default)]
pub struct DiagnosticArray {
    pub header: Header,
    pub status: Vec<DiagnosticStatus>,
}
crate::message!(
    DiagnosticArray,
    "diagnostic_msgs/msg/DiagnosticArray",
    "interfaces/diagnostic_msgs/msg/DiagnosticArray.msg"
);
