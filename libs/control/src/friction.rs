//! Error-driven friction compensation for the position loops (issue 23; the paper's discussion
//! suggests compensating the seal friction).
//!
//! The joint starts every step at rest and stuck: the summed breakaway torque of vane and bearing
//! (T_s ≈ 3.5 N·m on the reference plant, eq. 13) must be exceeded before anything moves. A cascade
//! tuned on the largest step asks p·e for a step e; with p = 200 N·m/rad a 10 mrad step asks 2 N·m
//! and waits for the integrator. The compensation adds a torque in the direction of the position
//! error,
//!
//! ```text
//! T_fc = T̂_f · tanh(e / e_f)
//! ```
//!
//! which is ±T̂_f once |e| ≫ e_f and fades to zero at the goal (so the joint can stick there without a
//! relay chattering around it). While the joint moves towards the goal the term cancels Coulomb
//! friction; while it moves away (overshoot) it brakes together with the friction. With T̂_f no larger
//! than the Coulomb torque it cannot add energy to a motion, so it does not make a limit cycle;
//! between Coulomb and breakaway torque it shortens the stuck time of small steps at the cost of a
//! little push while moving. The amplitude and the band are parameters; T̂_f = 0 switches it off (the
//! paper's cascade).

use crate::pid::GainError;
use limbact_param_doc::ParamDoc;
use serde::{Deserialize, Serialize};

/// `…friction_compensation`: T_fc = torque_nm · tanh(e / error_band_rad).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ParamDoc)]
#[serde(deny_unknown_fields, default)]
pub struct FrictionCompensation {
    /// T̂_f: torque added in the direction of the position error far from the goal (0 = off)
    #[param(unit = "N·m", min = 0.0, max = 50.0)]
    pub torque_nm: f64,
    /// e_f: position error at which the added torque is tanh(1) = 76 % of T̂_f
    #[param(unit = "rad", min = 1.0e-6, max = 1.0)]
    pub error_band_rad: f64,
}

impl Default for FrictionCompensation {
    /// Off.
    fn default() -> Self {
        Self {
            torque_nm: 0.0,
            error_band_rad: 1.0e-3,
        }
    }
}

impl FrictionCompensation {
    pub fn validate(&self, group: &str) -> Result<(), GainError> {
        if !(self.torque_nm.is_finite() && (0.0..=50.0).contains(&self.torque_nm)) {
            return Err(GainError {
                field: format!("{group}.torque_nm"),
                reason: format!("must be in [0, 50] N·m, got {}", self.torque_nm),
            });
        }
        if !(self.error_band_rad.is_finite() && (1.0e-6..=1.0).contains(&self.error_band_rad)) {
            return Err(GainError {
                field: format!("{group}.error_band_rad"),
                reason: format!("must be in [1e-6, 1] rad, got {}", self.error_band_rad),
            });
        }
        Ok(())
    }

    /// T_fc for the position error `error_rad` (reference − measurement), N·m.
    pub fn torque_for_error(&self, error_rad: f64) -> f64 {
        if self.torque_nm == 0.0 {
            return 0.0;
        }
        self.torque_nm * (error_rad / self.error_band_rad).tanh()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn it_pushes_towards_the_goal_and_fades_there() {
        let f = FrictionCompensation {
            torque_nm: 3.0,
            error_band_rad: 2.0e-3,
        };
        assert_eq!(f.torque_for_error(0.0), 0.0);
        assert!((f.torque_for_error(0.05) - 3.0).abs() < 1e-9);
        assert!((f.torque_for_error(-0.05) + 3.0).abs() < 1e-9);
        let at_band = f.torque_for_error(2.0e-3);
        assert!((at_band - 3.0 * 1f64.tanh()).abs() < 1e-12, "{at_band}");
        assert_eq!(FrictionCompensation::default().torque_for_error(0.1), 0.0);
    }

    #[test]
    fn validation_names_the_field_and_the_value() {
        let e = FrictionCompensation {
            torque_nm: -1.0,
            ..FrictionCompensation::default()
        }
        .validate("mb_cascade_friction")
        .unwrap_err();
        assert_eq!(e.field, "mb_cascade_friction.torque_nm");
        assert!(e.reason.contains("got -1"), "{e}");
        let e = FrictionCompensation {
            error_band_rad: 0.0,
            ..FrictionCompensation::default()
        }
        .validate("x")
        .unwrap_err();
        assert_eq!(e.field, "x.error_band_rad");
    }
}
