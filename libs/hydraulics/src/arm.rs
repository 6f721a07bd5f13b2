//! A human forearm on the load side (`load: arm`), for the diagnostic measurement of issue 16.
//!
//! The forearm is rigidly strapped to the exoskeleton's forearm through a cuff that carries an
//! interaction-torque sensor. About the elbow it is (one degree of freedom, angle q = q_load):
//!
//! ```text
//! J_arm·q̈ = τ_int + τ_muscle
//! τ_muscle = −K·(q − q_eq(t)) − B·(q̇ − q̇_eq(t)) − G_v·(q̇ − q̇_eq)(t − τ_d)
//! ```
//!
//! - J_arm, K, B: inertia and the intrinsic (muscle + tissue) stiffness and damping about a moving
//!   equilibrium q_eq(t) (the equilibrium-point view of a voluntary movement);
//! - G_v, τ_d: the stretch reflex as delayed velocity feedback (muscle-spindle Ia afferents are mostly
//!   velocity sensitive); linear and bidirectional, no activation dynamics (a stated simplification);
//! - q_eq(t): a minimum-jerk reach of amplitude a in duration T starting at t_0;
//! - τ_int: the torque the cuff applies on the arm, positive in +q. Because the cuff is rigid, the
//!   exoskeleton's load body and the arm share q; the sensor reads τ_int = J_arm·q̈ − τ_muscle, with
//!   seeded Gaussian noise and quantisation.
//!
//! Literature orders of magnitude for a relaxed elbow are in `docs/diagnostic-measurement.md`.

use crate::param_error::ParamError;
use limbact_param_doc::ParamDoc;
use serde::{Deserialize, Serialize};

/// `plant_sim` group `arm`: used when `load` is `arm`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ParamDoc)]
#[serde(deny_unknown_fields, default)]
pub struct ArmParams {
    /// J_arm, forearm and hand about the elbow
    #[param(unit = "kg·m²")]
    pub inertia_kg_m2: f64,
    /// B, intrinsic damping
    #[param(unit = "N·m·s/rad")]
    pub damping_nm_s_per_rad: f64,
    /// K, intrinsic stiffness
    #[param(unit = "N·m/rad")]
    pub stiffness_nm_per_rad: f64,
    /// G_v, stretch-reflex gain on the delayed velocity relative to the equilibrium's
    #[param(unit = "N·m·s/rad")]
    pub reflex_velocity_gain_nm_s_per_rad: f64,
    /// τ_d, reflex loop delay
    #[param(unit = "s")]
    pub reflex_delay_s: f64,
    /// t_0: the voluntary reach (minimum-jerk equilibrium) starts this long after the plant's reset
    #[param(unit = "s")]
    pub reach_start_s: f64,
    /// a: equilibrium change of the reach (0 = the arm holds still)
    #[param(unit = "rad")]
    pub reach_amplitude_rad: f64,
    /// T: duration of the reach
    #[param(unit = "s")]
    pub reach_duration_s: f64,
    /// interaction-torque sensor: resolution (0 = not quantised)
    #[param(unit = "N·m")]
    pub torque_sensor_resolution_nm: f64,
    /// interaction-torque sensor: standard deviation of its seeded Gaussian noise (0 = none)
    #[param(unit = "N·m")]
    pub torque_sensor_noise_sd_nm: f64,
    /// seed of the interaction-torque sensor noise
    pub torque_sensor_seed: u64,
}

impl Default for ArmParams {
    fn default() -> Self {
        Self {
            inertia_kg_m2: 0.065,
            damping_nm_s_per_rad: 1.0,
            stiffness_nm_per_rad: 10.0,
            reflex_velocity_gain_nm_s_per_rad: 1.0,
            reflex_delay_s: 0.040,
            reach_start_s: 0.2,
            reach_amplitude_rad: 0.5,
            reach_duration_s: 0.8,
            torque_sensor_resolution_nm: 0.005,
            torque_sensor_noise_sd_nm: 0.02,
            torque_sensor_seed: 16,
        }
    }
}

fn err(field: &str, reason: String) -> ParamError {
    ParamError {
        field: format!("arm.{field}"),
        reason,
    }
}

fn check(field: &str, v: f64, min: f64, max: f64, strict_min: bool) -> Result<(), ParamError> {
    let ok = v.is_finite() && (if strict_min { v > min } else { v >= min }) && v <= max;
    if ok {
        Ok(())
    } else {
        let lower = if strict_min { ">" } else { "≥" };
        Err(err(
            field,
            format!("must be finite, {lower} {min} and ≤ {max}, got {v}"),
        ))
    }
}

impl ArmParams {
    /// Checks every field (dotted name `arm.…`). The bounds are physical: a forearm is not heavier
    /// than 1 kg·m² about the elbow, a reflex loop is not slower than 200 ms.
    pub fn validate(&self) -> Result<(), ParamError> {
        check("inertia_kg_m2", self.inertia_kg_m2, 0.0, 1.0, true)?;
        check(
            "damping_nm_s_per_rad",
            self.damping_nm_s_per_rad,
            0.0,
            100.0,
            false,
        )?;
        check(
            "stiffness_nm_per_rad",
            self.stiffness_nm_per_rad,
            0.0,
            1000.0,
            false,
        )?;
        check(
            "reflex_velocity_gain_nm_s_per_rad",
            self.reflex_velocity_gain_nm_s_per_rad,
            0.0,
            100.0,
            false,
        )?;
        check("reflex_delay_s", self.reflex_delay_s, 0.0, 0.2, false)?;
        check("reach_start_s", self.reach_start_s, 0.0, 3600.0, false)?;
        check(
            "reach_amplitude_rad",
            self.reach_amplitude_rad,
            -2.5,
            2.5,
            false,
        )?;
        check("reach_duration_s", self.reach_duration_s, 0.0, 60.0, true)?;
        check(
            "torque_sensor_resolution_nm",
            self.torque_sensor_resolution_nm,
            0.0,
            10.0,
            false,
        )?;
        check(
            "torque_sensor_noise_sd_nm",
            self.torque_sensor_noise_sd_nm,
            0.0,
            10.0,
            false,
        )
    }

    /// q_eq(t), q̇_eq(t): the minimum-jerk reach a·(10s³ − 15s⁴ + 6s⁵), s = (t − t_0)/T in [0, 1].
    pub fn equilibrium(&self, t_s: f64) -> (f64, f64) {
        minimum_jerk(
            t_s - self.reach_start_s,
            self.reach_duration_s,
            self.reach_amplitude_rad,
        )
    }

    /// τ_muscle without the reflex: −K·(q − q_eq) − B·(q̇ − q̇_eq).
    pub fn intrinsic_torque_nm(&self, t_s: f64, q_rad: f64, qd_rad_s: f64) -> f64 {
        let (q_eq, qd_eq) = self.equilibrium(t_s);
        -self.stiffness_nm_per_rad * (q_rad - q_eq) - self.damping_nm_s_per_rad * (qd_rad_s - qd_eq)
    }

    /// Undamped natural frequency √(K/J)/(2π) of the arm alone, Hz.
    pub fn natural_frequency_hz(&self) -> f64 {
        (self.stiffness_nm_per_rad / self.inertia_kg_m2).sqrt() / (2.0 * std::f64::consts::PI)
    }
}

/// Position and velocity of a minimum-jerk rest-to-rest move of `amplitude` in `duration_s`,
/// `t_s` after its start (before: 0; after: the amplitude).
pub fn minimum_jerk(t_s: f64, duration_s: f64, amplitude: f64) -> (f64, f64) {
    if t_s <= 0.0 {
        return (0.0, 0.0);
    }
    if t_s >= duration_s {
        return (amplitude, 0.0);
    }
    let s = t_s / duration_s;
    let s2 = s * s;
    let q = amplitude * s2 * s * (10.0 - 15.0 * s + 6.0 * s2);
    let qd = amplitude / duration_s * 30.0 * s2 * (1.0 - 2.0 * s + s2);
    (q, qd)
}

/// The delayed velocity the reflex sees: a record of (time, q̇ − q̇_eq) at every integration step,
/// read by linear interpolation (0 before the record starts).
#[derive(Debug, Clone, Default)]
pub struct ReflexHistory {
    samples: std::collections::VecDeque<(f64, f64)>,
}

impl ReflexHistory {
    pub fn clear(&mut self) {
        self.samples.clear();
    }

    /// Appends a sample and forgets what is older than `keep_s` before it (one sample beyond is kept
    /// for the interpolation).
    pub fn push(&mut self, t_s: f64, value: f64, keep_s: f64) {
        self.samples.push_back((t_s, value));
        while self.samples.len() > 2 && self.samples[1].0 < t_s - keep_s {
            self.samples.pop_front();
        }
    }

    /// The value at `t_s` (linear interpolation; 0 before the first sample, the newest after the last).
    pub fn at(&self, t_s: f64) -> f64 {
        let Some(&(t_first, _)) = self.samples.front() else {
            return 0.0;
        };
        if t_s < t_first {
            return 0.0;
        }
        let i = self.samples.partition_point(|&(t, _)| t <= t_s);
        if i >= self.samples.len() {
            return self.samples.back().map_or(0.0, |s| s.1);
        }
        let (t0, v0) = self.samples[i - 1];
        let (t1, v1) = self.samples[i];
        if t1 > t0 {
            v0 + (v1 - v0) * (t_s - t0) / (t1 - t0)
        } else {
            v1
        }
    }
}

/// The arm's true signals at one instant.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ArmOutputs {
    pub equilibrium_rad: f64,
    pub equilibrium_velocity_rad_s: f64,
    /// −K·(q − q_eq) − B·(q̇ − q̇_eq)
    pub intrinsic_torque_nm: f64,
    /// −G_v·(q̇ − q̇_eq)(t − τ_d)
    pub reflex_torque_nm: f64,
    /// τ_int, the torque of the cuff on the arm (true, before the sensor)
    pub interaction_torque_nm: f64,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid_and_in_the_literature_ranges() {
        let a = ArmParams::default();
        a.validate().unwrap();
        assert!((0.05..=0.08).contains(&a.inertia_kg_m2));
        assert!((0.5..=2.0).contains(&a.damping_nm_s_per_rad));
        assert!((5.0..=30.0).contains(&a.stiffness_nm_per_rad));
        assert!((0.030..=0.050).contains(&a.reflex_delay_s));
        assert!((0.6..=1.0).contains(&a.reach_duration_s));
    }

    #[test]
    fn invalid_values_are_refused_naming_the_field() {
        let a = ArmParams {
            inertia_kg_m2: 0.0,
            ..ArmParams::default()
        };
        assert_eq!(a.validate().unwrap_err().field, "arm.inertia_kg_m2");
        let a = ArmParams {
            reflex_delay_s: 0.5,
            ..ArmParams::default()
        };
        assert_eq!(a.validate().unwrap_err().field, "arm.reflex_delay_s");
        let a = ArmParams {
            damping_nm_s_per_rad: f64::NAN,
            ..ArmParams::default()
        };
        assert_eq!(a.validate().unwrap_err().field, "arm.damping_nm_s_per_rad");
        let a = ArmParams {
            reach_duration_s: -1.0,
            ..ArmParams::default()
        };
        assert_eq!(a.validate().unwrap_err().field, "arm.reach_duration_s");
        let a = ArmParams {
            torque_sensor_noise_sd_nm: -0.1,
            ..ArmParams::default()
        };
        let e = a.validate().unwrap_err();
        assert_eq!(e.field, "arm.torque_sensor_noise_sd_nm");
        assert!(e.reason.contains("-0.1"), "{e}");
    }

    #[test]
    fn minimum_jerk_is_rest_to_rest_with_the_known_peak_velocity() {
        let (q0, v0) = minimum_jerk(0.0, 0.8, 0.5);
        let (q1, v1) = minimum_jerk(0.8, 0.8, 0.5);
        assert_eq!((q0, v0, q1, v1), (0.0, 0.0, 0.5, 0.0));
        let (qm, vm) = minimum_jerk(0.4, 0.8, 0.5);
        assert!((qm - 0.25).abs() < 1e-12);
        // peak velocity of a minimum-jerk move: 1.875·a/T
        assert!((vm - 1.875 * 0.5 / 0.8).abs() < 1e-12);
        // velocity is the derivative of position
        let h = 1e-6;
        let (qa, _) = minimum_jerk(0.3 - h, 0.8, 0.5);
        let (qb, vb) = minimum_jerk(0.3 + h, 0.8, 0.5);
        let (_, v) = minimum_jerk(0.3, 0.8, 0.5);
        assert!(((qb - qa) / (2.0 * h) - v).abs() < 1e-6, "{vb}");
    }

    #[test]
    fn reflex_history_interpolates_and_forgets() {
        let mut h = ReflexHistory::default();
        assert_eq!(h.at(1.0), 0.0);
        for k in 0..=100 {
            let t = k as f64 * 1e-3;
            h.push(t, 2.0 * t, 0.05);
        }
        assert!((h.at(0.0805) - 0.161).abs() < 1e-12);
        assert_eq!(
            h.at(0.01),
            0.0,
            "forgotten samples read as before the record"
        );
        assert!((h.at(0.2) - 0.2).abs() < 1e-12);
    }
}
