//! Simulation stamps: period k starts at k·T, kept in integer nanoseconds so that every node computes
//! the same stamp for the same period.

use limbact_msgs::builtin_interfaces::Time;

/// A controller period the stamps cannot be computed from (the value of `period_s`).
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum PeriodError {
    #[error("period_s must be in (0, 1] s, got {0}")]
    OutOfRange(f64),
    #[error("period_s {0} is not a whole number of nanoseconds")]
    NotWholeNanoseconds(f64),
}

/// T in whole nanoseconds; refuses periods that are not a whole number of ns or out of range.
pub fn period_ns(period_s: f64) -> Result<u64, PeriodError> {
    if !(period_s.is_finite() && period_s > 0.0 && period_s <= 1.0) {
        return Err(PeriodError::OutOfRange(period_s));
    }
    let ns = (period_s * 1e9).round();
    if (ns - period_s * 1e9).abs() > 1e-3 {
        return Err(PeriodError::NotWholeNanoseconds(period_s));
    }
    Ok(ns as u64)
}

pub fn time_from_ns(ns: u64) -> Time {
    Time {
        sec: (ns / 1_000_000_000) as i32,
        nanosec: (ns % 1_000_000_000) as u32,
    }
}

pub fn ns_from_time(t: &Time) -> Option<u64> {
    if t.sec < 0 || t.nanosec >= 1_000_000_000 {
        return None;
    }
    Some(t.sec as u64 * 1_000_000_000 + t.nanosec as u64)
}

/// Stamp of period `k`.
pub fn stamp_of_period(k: u64, period_ns: u64) -> Time {
    time_from_ns(k * period_ns)
}

pub fn seconds(t: &Time) -> f64 {
    t.sec as f64 + t.nanosec as f64 * 1e-9
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stamps_are_exact() {
        let p = period_ns(1.0e-3).unwrap();
        assert_eq!(p, 1_000_000);
        let t = stamp_of_period(1_234_567, p);
        assert_eq!((t.sec, t.nanosec), (1234, 567_000_000));
        assert_eq!(ns_from_time(&t), Some(1_234_567_000_000));
        assert!(period_ns(0.0).is_err());
        assert!(period_ns(f64::NAN).is_err());
    }
}
