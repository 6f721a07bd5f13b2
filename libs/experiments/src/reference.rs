//! Reference signals: the linear chirp of the torque experiments and the position step.

use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// `A·sin(2π·(f0·t + ½·k·t²))`, k = (f1 − f0)/T: the frequency rises linearly from f0 to f1 over T.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LinearChirp {
    pub amplitude: f64,
    pub start_frequency_hz: f64,
    pub end_frequency_hz: f64,
    pub duration_s: f64,
}

impl LinearChirp {
    pub fn sweep_rate_hz_per_s(&self) -> f64 {
        (self.end_frequency_hz - self.start_frequency_hz) / self.duration_s
    }
    /// instantaneous phase φ(t), rad
    pub fn phase_rad(&self, t: f64) -> f64 {
        2.0 * PI * (self.start_frequency_hz * t + 0.5 * self.sweep_rate_hz_per_s() * t * t)
    }
    /// instantaneous frequency, Hz
    pub fn frequency_hz(&self, t: f64) -> f64 {
        self.start_frequency_hz + self.sweep_rate_hz_per_s() * t
    }
    /// the instant the sweep passes `f`
    pub fn time_at_frequency_s(&self, f: f64) -> f64 {
        (f - self.start_frequency_hz) / self.sweep_rate_hz_per_s()
    }
    pub fn value(&self, t: f64) -> f64 {
        if t < 0.0 || t > self.duration_s {
            0.0
        } else {
            self.amplitude * self.phase_rad(t).sin()
        }
    }
    /// d/dt of the value
    pub fn rate(&self, t: f64) -> f64 {
        if t < 0.0 || t > self.duration_s {
            0.0
        } else {
            self.amplitude * self.phase_rad(t).cos() * 2.0 * PI * self.frequency_hz(t)
        }
    }
}

/// A step of `amplitude` at `start_s`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Step {
    pub amplitude: f64,
    pub start_s: f64,
}

impl Step {
    pub fn value(&self, t: f64) -> f64 {
        if t >= self.start_s {
            self.amplitude
        } else {
            0.0
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Reference {
    Chirp(LinearChirp),
    Step(Step),
}

impl Reference {
    pub fn value(&self, t: f64) -> f64 {
        match self {
            Reference::Chirp(c) => c.value(t),
            Reference::Step(s) => s.value(t),
        }
    }
    /// time derivative (0 for the step, whose jump is not differentiable)
    pub fn rate(&self, t: f64) -> f64 {
        match self {
            Reference::Chirp(c) => c.rate(t),
            Reference::Step(_) => 0.0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn chirp_sweeps_linearly() {
        let c = LinearChirp {
            amplitude: 5.0,
            start_frequency_hz: 1.0,
            end_frequency_hz: 10.0,
            duration_s: 10.0,
        };
        assert_eq!(c.frequency_hz(0.0), 1.0);
        assert!((c.frequency_hz(10.0) - 10.0).abs() < 1e-12);
        assert!((c.time_at_frequency_s(5.5) - 5.0).abs() < 1e-12);
        // the rate is the derivative of the value
        let t = 3.3;
        let h = 1e-6;
        let numeric = (c.value(t + h) - c.value(t - h)) / (2.0 * h);
        assert!((numeric - c.rate(t)).abs() < 1e-4 * c.rate(t).abs().max(1.0));
        assert_eq!(c.value(0.0), 0.0);
    }

    #[test]
    fn step_switches_at_its_start() {
        let s = Step {
            amplitude: 0.05,
            start_s: 0.1,
        };
        assert_eq!(s.value(0.099), 0.0);
        assert_eq!(s.value(0.1), 0.05);
    }
}
