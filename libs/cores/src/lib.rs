//! The per-period behaviour of every limbact node, without DDS and without async.
//!
//! Each node of the graph is a thin shell (subscriptions, publishers, services) around one core of
//! this crate; the in-process closed loop (`limbact_experiments`) and `limbact-sim` run the same
//! cores, so the simulation and the graph cannot drift apart.
//!
//! - [`plant::PlantCore`]: the simulated plant behind the actuator guard, lifecycle (active = armed),
//!   lockstep stepping (advance when the current period's command is in) and realtime ticks.
//! - [`controller::ControllerCore`] with [`controller::TorqueLaw`] or [`controller::PositionLaw`]:
//!   the inbox that matches one period's inputs, the reference gate, re-answering a re-published
//!   period, the safe output, live parameters at the next sample.
//! - [`diagnostic::DiagnosticLaw`]: the diagnostic controller (transparent mode and position
//!   tracking on a family's torque loop, issue 16) behind the same core.
//! - [`pacing::RepublishTimer`]: when the lockstep plant re-publishes a period it waits on.
//! - [`tick`]: the realtime tick (absolute deadlines, at most one pending tick, missed periods).
//!
//! Stamps are integer nanoseconds of the node's clock ([`StampNs`]); the shells convert message
//! stamps with [`stamp_ns`], which refuses the invalid ones instead of reading them as t = 0.

pub mod controller;
pub mod diagnostic;
pub mod inbox;
pub mod pacing;
pub mod plant;
pub mod tick;

/// A stamp: nanoseconds since the clock's epoch (simulation: period k is k·T).
pub type StampNs = u64;

/// How a node paces itself (the `time_mode` parameter).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Pacing {
    /// simulation: the plant advances one period once that period's command is in; the
    /// controllers act on a period once every input carries its stamp
    Lockstep,
    /// wall clock: the plant ticks at 1/T and applies the newest command; the controllers answer
    /// each fresh state with the newest other inputs
    Realtime,
}

/// A stamp that is not a time (negative seconds or nanoseconds ≥ 1 s).
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("invalid stamp {sec} s {nanosec} ns")]
pub struct InvalidStamp {
    pub sec: i32,
    pub nanosec: u32,
}

/// A `builtin_interfaces/Time` as [`StampNs`].
pub fn stamp_ns(sec: i32, nanosec: u32) -> Result<StampNs, InvalidStamp> {
    if sec < 0 || nanosec >= 1_000_000_000 {
        return Err(InvalidStamp { sec, nanosec });
    }
    Ok(sec as u64 * 1_000_000_000 + nanosec as u64)
}

/// `/diagnostics` severity.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Level {
    Ok,
    Warn,
    Error,
}

/// One `/diagnostics` status of a core, to be published by its shell.
#[derive(Debug, Clone, PartialEq)]
pub struct Report {
    pub level: Level,
    pub name: &'static str,
    pub message: String,
    pub values: Vec<(&'static str, String)>,
}

impl Report {
    pub fn new(level: Level, name: &'static str, message: impl Into<String>) -> Self {
        Self {
            level,
            name,
            message: message.into(),
            values: Vec::new(),
        }
    }
    pub fn value(mut self, key: &'static str, value: impl ToString) -> Self {
        self.values.push((key, value.to_string()));
        self
    }
    /// The value of `key`, for tests and tools.
    pub fn get(&self, key: &str) -> Option<&str> {
        self.values
            .iter()
            .find(|(k, _)| *k == key)
            .map(|(_, v)| v.as_str())
    }
}

/// What a core wants its shell to log on `/rosout`.
#[derive(Debug, Clone, PartialEq)]
pub enum Log {
    Info(String),
    Warn(String),
    Error(String),
}

/// Lifecycle primary states (the ids of `lifecycle_msgs/State`).
pub mod lifecycle {
    pub const UNCONFIGURED: u8 = 1;
    pub const INACTIVE: u8 = 2;
    pub const ACTIVE: u8 = 3;
    pub const FINALIZED: u8 = 4;
    /// transition ids of `lifecycle_msgs/Transition`
    pub const CONFIGURE: u8 = 1;
    pub const ACTIVATE: u8 = 3;
    pub const DEACTIVATE: u8 = 4;

    pub fn label(id: u8) -> &'static str {
        match id {
            UNCONFIGURED => "unconfigured",
            INACTIVE => "inactive",
            ACTIVE => "active",
            FINALIZED => "finalized",
            _ => "unknown",
        }
    }

    /// A transition taken, for `~/transition_event`.
    #[derive(Debug, Clone, Copy, PartialEq, Eq)]
    pub struct Transition {
        pub stamp_ns: super::StampNs,
        pub id: u8,
        pub label: &'static str,
        pub from: u8,
        pub to: u8,
    }
}

/// Nearest-rank percentile of sorted values (NaN when empty).
pub fn percentile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    sorted[((sorted.len() - 1) as f64 * q).round() as usize]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn invalid_stamps_are_refused_not_read_as_zero() {
        assert_eq!(stamp_ns(1, 5), Ok(1_000_000_005));
        assert!(stamp_ns(-1, 0).is_err());
        assert!(stamp_ns(0, 1_000_000_000).is_err());
    }
}
