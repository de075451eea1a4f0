//! `builtin_interfaces`: Time and Duration.

use serde::{Deserialize, Serialize};

/// `builtin_interfaces/msg/Time`: seconds and nanoseconds (`nanosec` in `[0, 1e9)`).
#[derive(Serialize, Deserialize, Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Default)]
pub struct Time {
    pub sec: i32,
    pub nanosec: u32,
}
crate::message!(Time, "builtin_interfaces/msg/Time", "interfaces/builtin_interfaces/msg/Time.msg");

/// `builtin_interfaces/msg/Duration`
#[derive(Serialize, Deserialize, Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Default)]
pub struct Duration {
    pub sec: i32,
    pub nanosec: u32,
}
crate::message!(Duration, "builtin_interfaces/msg/Duration", "interfaces/builtin_interfaces/msg/Duration.msg");

fn split_secs(secs: f64) -> (i32, u32) {
    let whole = secs.floor();
    let mut nanos = ((secs - whole) * 1e9).round() as i64;
    let mut whole = whole as i64;
    if nanos >= 1_000_000_000 {
        whole += 1;
        nanos -= 1_000_000_000;
    }
    (whole.clamp(i32::MIN as i64, i32::MAX as i64) as i32, nanos as u32)
}

impl Time {
    /// From seconds (negative times floor: -1.7 s is `{sec: -2, nanosec: 3e8}`).
    pub fn from_secs_f64(secs: f64) -> Self {
        let (sec, nanosec) = split_secs(secs);
        Time { sec, nanosec }
    }

    pub fn as_secs_f64(self) -> f64 {
        self.sec as f64 + self.nanosec as f64 * 1e-9
    }

    /// The current wall-clock time (since the Unix epoch).
    pub fn now() -> Self {
        let d = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap_or_default();
        Time { sec: d.as_secs().min(i32::MAX as u64) as i32, nanosec: d.subsec_nanos() }
    }
}

impl Duration {
    pub fn from_secs_f64(secs: f64) -> Self {
        let (sec, nanosec) = split_secs(secs);
        Duration { sec, nanosec }
    }

    pub fn as_secs_f64(self) -> f64 {
        self.sec as f64 + self.nanosec as f64 * 1e-9
    }
}

impl From<std::time::Duration> for Duration {
    fn from(d: std::time::Duration) -> Self {
        Duration { sec: d.as_secs().min(i32::MAX as u64) as i32, nanosec: d.subsec_nanos() }
    }
}
