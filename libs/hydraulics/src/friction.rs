//! Stribeck friction (eq. 13) with real stiction.
//!
//! Switched stick/slip model, decided at the start of an integration step and at a velocity
//! reversal inside it (never inside an RK4 stage):
//! - a **stuck** body has zero velocity and acceleration; it breaks away at the start of a step when
//!   the magnitude of the net driving torque (everything but friction) exceeds T_s;
//! - a **sliding** body feels eq. 13; when its velocity reverses within a step, the plant locates
//!   the reversal, stops the body there and decides ([`StickSlip::stopped`]): it sticks (velocity
//!   exactly 0) when the net driving torque is then at most T_s, otherwise it slides the other way
//!   for the rest of the step, so the Coulomb part never points along the motion (friction never
//!   does positive work); a velocity that just reaches zero at the end of a step is judged the
//!   same way ([`StickSlip::after_step`]).
//!
//! Because the sign of the velocity is never used at v = 0 (a breakaway uses the direction of the
//! driving torque), the model does not chatter: a body held by friction stays at exactly zero velocity.

use crate::params::FrictionParams;

/// Stribeck friction torque opposing motion (eq. 13) for a body sliding in `direction` (±1).
///
/// The sign of the Coulomb/Stribeck part is the slide direction decided at the start of the step
/// (or at a reversal located inside it), not the sign of the RK4 stage velocity: a stage velocity
/// that dips through zero would otherwise flip the friction and pump the body (sign chatter).
#[inline]
pub fn stribeck_torque_nm(f: &FrictionParams, velocity_rad_s: f64, direction: f64) -> f64 {
    let s = direction;
    let level = f.coulomb_torque_nm
        + (f.static_torque_nm - f.coulomb_torque_nm)
            * (-velocity_rad_s.abs() / f.stribeck_velocity_rad_s).exp();
    level * s + f.viscous_nm_s_per_rad * velocity_rad_s
}

/// Stick/slip state of one body.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StickSlip {
    pub stuck: bool,
    /// direction of the current slide (±1); meaningless while stuck
    pub direction: f64,
    /// number of stick → slip transitions, for chatter checks and diagnostics
    pub breakaways: u64,
}

impl Default for StickSlip {
    fn default() -> Self {
        Self {
            stuck: true,
            direction: 0.0,
            breakaways: 0,
        }
    }
}

impl StickSlip {
    /// Start of a step: a stuck body breaks away when |driving torque| > T_s.
    pub fn before_step(&mut self, driving_torque_nm: f64, breakaway_torque_nm: f64) {
        if self.stuck && driving_torque_nm.abs() > breakaway_torque_nm {
            self.stuck = false;
            self.direction = driving_torque_nm.signum();
            self.breakaways += 1;
        }
    }

    /// A sliding body stopped at a velocity reversal inside a step (its velocity set to exactly
    /// 0): it sticks when friction can hold it, |driving torque| ≤ T_s, otherwise it slides on in
    /// the direction of the driving torque. Not a breakaway (it never stuck).
    pub fn stopped(&mut self, driving_torque_nm: f64, breakaway_torque_nm: f64) {
        if driving_torque_nm.abs() <= breakaway_torque_nm {
            self.stuck = true;
        } else {
            self.direction = driving_torque_nm.signum();
        }
    }

    /// End of a step: returns true when the body must be stopped (velocity set to 0).
    pub fn after_step(
        &mut self,
        velocity_rad_s: f64,
        driving_torque_nm: f64,
        breakaway_torque_nm: f64,
    ) -> bool {
        if self.stuck {
            return true;
        }
        if velocity_rad_s * self.direction <= 0.0 {
            // stopped or reversed within the step
            if driving_torque_nm.abs() <= breakaway_torque_nm {
                self.stuck = true;
                return true;
            }
            self.direction = if velocity_rad_s != 0.0 {
                velocity_rad_s.signum()
            } else {
                driving_torque_nm.signum()
            };
        }
        false
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn eq_13_levels() {
        let f = FrictionParams::actuator_reference();
        assert_eq!(stribeck_torque_nm(&f, 0.0, 1.0), 3.0);
        assert_eq!(stribeck_torque_nm(&f, 0.0, -1.0), -3.0);
        let fast = stribeck_torque_nm(&f, 10.0, 1.0);
        assert!((fast - (2.0 + 1.0)).abs() < 1e-9, "{fast}"); // T_c + f_v·10
        let v = 0.05;
        assert!(
            (stribeck_torque_nm(&f, -v, -1.0) + (2.0 + (-1.0_f64).exp() + 0.1 * v)).abs() < 1e-12
        );
    }
}
