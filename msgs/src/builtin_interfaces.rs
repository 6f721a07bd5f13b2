//! `builtin_interfaces`: Time and Duration.

use serde::{Deserialize, Serialize};

/// `builtin_interfaces/msg/Time`: seconds and nanoseconds since the epoch of the clock in use
/// (wall clock, or simulation time when `use_sim_time` is true).
#[derive(
    Debug, Clone, Copy, Default, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize,
)]
pub struct Time {
    pub sec: i32,
    /// Always < 1e9.
    pub nanosec: u32,
}

/// `builtin_interfaces/msg/Duration`.
#[derive(
    Debug, Clone, Copy, Default, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize,
)]
pub struct Duration {
    pub sec: i32,
    /// Always < 1e9.
    pub nanosec: u32,
}

const NS_PER_S: i64 = 1_000_000_000;

impl Time {
    /// From nanoseconds since the epoch (negative values round towards minus infinity, as rcl).
    pub fn from_nanos(ns: i64) -> Self {
        let sec = ns.div_euclid(NS_PER_S);
        let nanosec = ns.rem_euclid(NS_PER_S);
        Self {
            sec: sec.clamp(i32::MIN as i64, i32::MAX as i64) as i32,
            nanosec: nanosec as u32,
        }
    }
    pub fn to_nanos(self) -> i64 {
        self.sec as i64 * NS_PER_S + self.nanosec as i64
    }
    pub fn from_secs_f64(s: f64) -> Self {
        Self::from_nanos((s * 1e9).round() as i64)
    }
    pub fn as_secs_f64(self) -> f64 {
        self.sec as f64 + self.nanosec as f64 * 1e-9
    }
    /// The wall clock now.
    pub fn now_system() -> Self {
        let d = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .unwrap_or_default();
        Self::from_nanos(d.as_nanos().min(i64::MAX as u128) as i64)
    }
}

impl Duration {
    pub fn from_nanos(ns: i64) -> Self {
        let t = Time::from_nanos(ns);
        Self {
            sec: t.sec,
            nanosec: t.nanosec,
        }
    }
    pub fn to_nanos(self) -> i64 {
        self.sec as i64 * NS_PER_S + self.nanosec as i64
    }
}

crate::ros_message! {
    Time => "builtin_interfaces/msg/Time",
    Duration => "builtin_interfaces/msg/Duration",
}
