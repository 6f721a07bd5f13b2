//! `mb_trajectory`: the position loop beyond the paper (see `docs/beyond-the-paper.md`).
//!
//! A set-point change is turned into a smooth trajectory q_ref(t) ([`crate::trajectory`]). The
//! torque reference sent to the MB torque loop is the inverse rigid-body model of that trajectory
//! plus a PID on the tracking error:
//!
//! ```text
//! T_ff(t)  = J·q̈_ref(t) + T_c·tanh(q̇_ref(t)/q̇_ε) + f_v·q̇_ref(t)          (eqs. 10 and 13, rigid body)
//! T_r(t)   = T_ff(t) + p·e + i·∫e dt + d·ė,     e = q_ref(t − τ_d) − q_load(t)
//! Ṫ_r(t)   = J·q⃛_ref + (T_c/q̇_ε)·(1 − tanh²)·q̈_ref + f_v·q̈_ref  (+ a fraction of the feedback part's rate)
//! ```
//!
//! The trajectory passes a zero-vibration shaper tuned to the first hose mode
//! ([`crate::trajectory::ShaperParams`]) before it is used: a step response measured open loop shows
//! the actuator torque ringing with the hose echo (≈ 20 ms period), and the shaped trajectory does not
//! excite it.
//!
//! The feedback compares the measurement with the trajectory **delayed by τ_d**, the time the
//! actuator needs to turn a torque reference into torque (hose wave delay L/c ≈ 8 ms plus the valve
//! and loop lags): the feed-forward leads, the joint follows τ_d later, and the feedback only sees the
//! real tracking error instead of fighting the unavoidable delay. The rate Ṫ_r is passed to the MB
//! torque loop, whose ΔṖ_r feed-forward (`mb_feedforward` torque mode) turns it straight into valve
//! flow through the inverse of eqs. 17–19.
//!
//! The PID is the control_toolbox PID ([`crate::pid`]) driven with the reference 0 and the
//! "measurement" q_load − q_ref(t − τ_d): its P and I act on e and its D (on the measurement) on ė,
//! so the D term damps the tracking error and does not brake the planned motion.

use crate::feedback::{JointFeedback, LoopState};
use crate::friction::FrictionCompensation;
use crate::pid::{GainError, Pid, PidGains};
use crate::trajectory::{
    SetpointTrajectory, ShaperParams, TrajectoryHistory, TrajectoryLimits, TrajectoryPoint,
};
use limbact_param_doc::ParamDoc;
use serde::{Deserialize, Serialize};

/// Longest look-back [`MbTrajectoryParams::validate`] accepts (2·τ_d + t₂), s.
pub const MAX_HISTORY_SPAN_S: f64 = 5.0;

/// `position_controller.mb_trajectory`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ParamDoc)]
#[serde(deny_unknown_fields, default)]
pub struct MbTrajectoryParams {
    /// PID on the tracking error q_ref(t − τ_d) − q_load; its clamps bound the whole torque
    /// reference, feed-forward included
    #[param(
        leaf("p", unit = "N·m/rad", min = 0.0, max = 10000.0),
        leaf("i", unit = "N·m/(rad·s)", min = 0.0, max = 100000.0),
        leaf("d", unit = "N·m·s/rad", min = 0.0, max = 1000.0),
        leaf("u_clamp_max", unit = "N·m", min = -500.0, max = 500.0),
        leaf("u_clamp_min", unit = "N·m", min = -500.0, max = 500.0)
    )]
    pub pid: PidGains,
    /// limits of the minimum-jerk segment per set-point change
    pub trajectory: TrajectoryLimits,
    /// ZV shaper on the trajectory for the first hose mode
    pub shaper: ShaperParams,
    /// τ_d: the feedback compares q_load with the trajectory this long ago
    #[param(unit = "s")]
    pub feedback_delay_s: f64,
    /// J of the rigid body (J_act + J_load) in the feed-forward
    #[param(unit = "kg·m²")]
    pub inertia_kg_m2: f64,
    /// T_c (actuator + load) in the feed-forward
    #[param(unit = "N·m")]
    pub coulomb_torque_nm: f64,
    /// f_v (actuator + load) in the feed-forward
    #[param(unit = "N·m·s/rad")]
    pub viscous_nm_s_per_rad: f64,
    /// q̇_ε of the tanh that smooths sign(q̇_ref) in the friction feed-forward
    #[param(unit = "rad/s")]
    pub friction_smoothing_velocity_rad_s: f64,
    /// K_h = 2·V_r²/C_h (mid-stroke, hose included): turns the velocity the joint will have τ_d
    /// from now into the torque rate that makes the MB inverse send the displacement flow ahead of
    /// the hose delay; 0 switches it off
    #[param(unit = "N·m/rad")]
    pub displacement_flow_gain_nm_per_rad: f64,
    /// w: the displacement flow asked for is that of w·q̇_ref(t + τ_d) + (1 − w)·q̇_ref(t − τ_d);
    /// the lossless line inverse gives w = ½
    #[param(min = 0.0, max = 1.0)]
    pub displacement_lead_weight: f64,
    /// C_hose/(C_hose + C_chamber) at mid-stroke (0.759 for the reference 4 m hose): the share of
    /// the compressibility flow that goes through the line inverse
    #[param(min = 0.0, max = 1.0)]
    pub hose_compliance_fraction: f64,
    /// share of the feedback part's rate (backward difference) added to the torque rate
    #[param(min = 0.0, max = 1.0)]
    pub feedback_rate_fraction: f64,
    /// friction compensation on the tracking error: T̂_f·tanh(e/e_f) added to the torque reference
    /// (issue 23; torque_nm 0 = off), for the breakaway of short steps
    pub friction_compensation: FrictionCompensation,
}

impl Default for MbTrajectoryParams {
    fn default() -> Self {
        Self {
            // issue 23: tuned on every step size at once (docs/tuning.md): 36 ms minimum segment,
            // a_max 280 rad/s², Coulomb feed-forward 1.75 N·m, PID p 750 / d 20
            pid: PidGains {
                p: 750.0,
                i: 500.0,
                d: 20.0,
                u_clamp_max: 65.0,
                u_clamp_min: -65.0,
                d_filter_time_constant_s: 2.0e-3,
                ..PidGains::default()
            },
            trajectory: TrajectoryLimits {
                min_duration_s: 0.036,
                max_acceleration_rad_s2: 280.0,
                ..TrajectoryLimits::default()
            },
            // measured: with the transmission-line inverse the shaper only slows the step down
            // (docs/beyond-the-paper.md), so it ships switched off
            shaper: ShaperParams {
                frequency_hz: 0.0,
                damping_ratio: 0.05,
            },
            feedback_delay_s: 0.007,
            inertia_kg_m2: 0.102,
            coulomb_torque_nm: 1.75,
            viscous_nm_s_per_rad: 0.12,
            friction_smoothing_velocity_rad_s: 0.05,
            displacement_flow_gain_nm_per_rad: 664.0,
            displacement_lead_weight: 1.0,
            hose_compliance_fraction: 1.0,
            feedback_rate_fraction: 0.0,
            friction_compensation: FrictionCompensation::default(),
        }
    }
}

impl MbTrajectoryParams {
    pub fn validate(&self, group: &str) -> Result<(), GainError> {
        self.pid.validate(&format!("{group}.pid"))?;
        let err = |f: &str, r: String| {
            Err(GainError {
                field: format!("{group}.{f}"),
                reason: r,
            })
        };
        let l = &self.trajectory;
        for (n, v) in [
            ("trajectory.min_duration_s", l.min_duration_s),
            ("trajectory.max_velocity_rad_s", l.max_velocity_rad_s),
            (
                "trajectory.max_acceleration_rad_s2",
                l.max_acceleration_rad_s2,
            ),
            ("trajectory.max_jerk_rad_s3", l.max_jerk_rad_s3),
            (
                "friction_smoothing_velocity_rad_s",
                self.friction_smoothing_velocity_rad_s,
            ),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return err(n, format!("must be finite and > 0, got {v}"));
            }
        }
        for (n, v) in [
            ("feedback_delay_s", self.feedback_delay_s),
            ("shaper.frequency_hz", self.shaper.frequency_hz),
            ("shaper.damping_ratio", self.shaper.damping_ratio),
            ("inertia_kg_m2", self.inertia_kg_m2),
            ("coulomb_torque_nm", self.coulomb_torque_nm),
            ("viscous_nm_s_per_rad", self.viscous_nm_s_per_rad),
            (
                "displacement_flow_gain_nm_per_rad",
                self.displacement_flow_gain_nm_per_rad,
            ),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return err(n, format!("must be finite and ≥ 0, got {v}"));
            }
        }
        if self.shaper.damping_ratio >= 1.0 {
            return err(
                "shaper.damping_ratio",
                format!("must be < 1, got {}", self.shaper.damping_ratio),
            );
        }
        if self.feedback_delay_s > 1.0 {
            return err(
                "feedback_delay_s",
                format!("must be ≤ 1 s, got {}", self.feedback_delay_s),
            );
        }
        if self.shaper.frequency_hz > 0.0 && self.shaper.frequency_hz < 1.0 {
            return err(
                "shaper.frequency_hz",
                format!(
                    "must be 0 (off) or ≥ 1 Hz, got {}",
                    self.shaper.frequency_hz
                ),
            );
        }
        let span = self.history_span_s();
        if span > MAX_HISTORY_SPAN_S {
            return err(
                "feedback_delay_s",
                format!(
                    "the feed-forward looks back 2·feedback_delay_s + the shaper's t₂ = {span:.3} s; at most {MAX_HISTORY_SPAN_S} s"
                ),
            );
        }
        self.friction_compensation
            .validate(&format!("{group}.friction_compensation"))?;
        let f = self.feedback_rate_fraction;
        if !(f.is_finite() && (0.0..=1.0).contains(&f)) {
            return err(
                "feedback_rate_fraction",
                format!("must be in [0, 1], got {f}"),
            );
        }
        Ok(())
    }

    /// How far back [`MbTrajectoryLoop::update`] reads the trajectory: the transmission-line
    /// feed-forward at age 2·τ_d, through the shaper whose second impulse is t₂ older still.
    pub fn history_span_s(&self) -> f64 {
        2.0 * self.feedback_delay_s + self.shaper.impulses().2
    }

    /// Inverse rigid-body model of a trajectory point: (T_ff in N·m, Ṫ_ff in N·m/s).
    pub fn feedforward(&self, p: &TrajectoryPoint) -> (f64, f64) {
        let eps = self.friction_smoothing_velocity_rad_s;
        let th = (p.velocity_rad_s / eps).tanh();
        let torque = self.inertia_kg_m2 * p.acceleration_rad_s2
            + self.coulomb_torque_nm * th
            + self.viscous_nm_s_per_rad * p.velocity_rad_s;
        let rate = self.inertia_kg_m2 * p.jerk_rad_s3
            + self.coulomb_torque_nm / eps * (1.0 - th * th) * p.acceleration_rad_s2
            + self.viscous_nm_s_per_rad * p.acceleration_rad_s2;
        (torque, rate)
    }
}

/// The loop's state between samples.
#[derive(Debug, Clone)]
pub struct MbTrajectoryLoop {
    params: MbTrajectoryParams,
    period_s: f64,
    pid: Pid,
    trajectory: SetpointTrajectory,
    history: TrajectoryHistory,
    previous_feedback_nm: Option<f64>,
}

/// One sample's result.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MbTrajectoryOutput {
    pub torque_nm: f64,
    pub rate_nm_s: f64,
    pub state: LoopState,
}

impl MbTrajectoryLoop {
    pub fn new(params: MbTrajectoryParams, period_s: f64) -> Result<Self, GainError> {
        Ok(Self {
            pid: Pid::new(params.pid.clone(), period_s)?,
            trajectory: SetpointTrajectory::new(params.trajectory.clone()),
            history: TrajectoryHistory::new(params.history_span_s(), period_s),
            previous_feedback_nm: None,
            params,
            period_s,
        })
    }

    pub fn set_params(&mut self, params: MbTrajectoryParams) -> Result<(), GainError> {
        self.pid.set_gains(params.pid.clone())?;
        if params.history_span_s() > self.params.history_span_s() {
            // a longer look-back: restart the record (the loop is re-planned from the measurement)
            self.history = TrajectoryHistory::new(params.history_span_s(), self.period_s);
            self.trajectory.reset();
        }
        self.trajectory.set_limits(params.trajectory.clone());
        self.params = params;
        Ok(())
    }

    /// Anti-windup across the cascade ([`crate::PositionController::hold_against_inner_saturation`]).
    pub fn hold_integrator_against(&mut self, direction: f64) {
        self.pid.hold_integrator_against(direction);
    }

    /// Bumpless transfer: the next update's torque reference (feed-forward included) is
    /// `torque_nm`; the PID's integrator absorbs the difference.
    pub fn preset_output(&mut self, torque_nm: f64) {
        self.pid.preset_output(torque_nm);
    }

    pub fn reset(&mut self) {
        self.pid.reset();
        self.trajectory.reset();
        self.history.clear();
        self.previous_feedback_nm = None;
    }

    pub fn update(&mut self, setpoint_rad: f64, fb: &JointFeedback) -> MbTrajectoryOutput {
        let planned = self
            .trajectory
            .update(setpoint_rad, fb.q_load_rad, self.period_s);
        self.history.push(planned);
        let shaper = self.params.shaper.impulses();
        let now = self.history.shaped_at_age(0.0, shaper, self.period_s);
        let delayed: TrajectoryPoint =
            self.history
                .shaped_at_age(self.params.feedback_delay_s, shaper, self.period_s);
        // `now` is what the chamber must see τ_d from now, `delayed` what it must see now
        let tau = self.params.feedback_delay_s;
        let (ff, analytic_rate) = self.params.feedforward(&delayed);
        let ff_rate = if tau >= self.period_s {
            // transmission-line inverse: the chamber pressure answers the valve flow through the
            // hose as (P(t + τ) − P(t − τ))/(2·Z₀) instead of the lumped C·Ṗ, so the rate asked
            // for is the central difference over ±τ of the torque the chamber must see
            // (hose part); the chamber's own compliance takes the mean of the rates at t ± τ
            let past = self.history.shaped_at_age(2.0 * tau, shaper, self.period_s);
            let (t_now, rate_now) = self.params.feedforward(&now);
            let (t_past, rate_past) = self.params.feedforward(&past);
            let f = self.params.hose_compliance_fraction;
            f * (t_now - t_past) / (2.0 * tau) + (1.0 - f) * 0.5 * (rate_now + rate_past)
        } else {
            analytic_rate
        };
        let past_velocity = if tau >= self.period_s {
            self.history
                .shaped_at_age(2.0 * tau, shaper, self.period_s)
                .velocity_rad_s
        } else {
            now.velocity_rad_s
        };
        let friction = self
            .params
            .friction_compensation
            .torque_for_error(delayed.position_rad - fb.q_load_rad);
        let terms = self
            .pid
            .update(0.0, fb.q_load_rad - delayed.position_rad, ff + friction);
        let feedback_part = terms.output - ff;
        let feedback_rate = self
            .previous_feedback_nm
            .map_or(0.0, |prev| (feedback_part - prev) / self.period_s);
        self.previous_feedback_nm = Some(feedback_part);
        let mut state = LoopState::from_terms(delayed.position_rad, fb.q_load_rad, &terms);
        state.reference = delayed.position_rad;
        state.feedback = fb.q_load_rad;
        // the MB inverse adds 2·V_r·q̇ for the measured q̇ (≈ the delayed trajectory's); this asks for
        // the difference up to the velocity planned now, which reaches the chamber τ_d later
        let w = self.params.displacement_lead_weight;
        let displacement_rate = self.params.displacement_flow_gain_nm_per_rad
            * (w * now.velocity_rad_s + (1.0 - w) * past_velocity - delayed.velocity_rad_s);
        MbTrajectoryOutput {
            torque_nm: terms.output,
            rate_nm_s: ff_rate
                + displacement_rate
                + self.params.feedback_rate_fraction * feedback_rate,
            state,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_history_holds_everything_the_feedforward_reads() {
        // τ_d = 30 ms and a 10 Hz shaper: the feed-forward reads 2·τ_d + t₂ ≈ 110 ms back; the old
        // record kept τ_d + t₂ + 10 ms ≈ 90 ms and handed out its oldest point instead
        let period = 1.0e-3;
        let params = MbTrajectoryParams {
            feedback_delay_s: 0.03,
            shaper: ShaperParams {
                frequency_hz: 10.0,
                damping_ratio: 0.05,
            },
            ..MbTrajectoryParams::default()
        };
        params.validate("mb_trajectory").unwrap();
        let mut lp = MbTrajectoryLoop::new(params.clone(), period).unwrap();
        let n = 300;
        for k in 0..n {
            lp.history.push(TrajectoryPoint {
                position_rad: k as f64,
                ..TrajectoryPoint::default()
            });
        }
        let (a1, a2, t2) = params.shaper.impulses();
        let age = 2.0 * params.feedback_delay_s;
        let newest = (n - 1) as f64;
        let expected = a1 * (newest - age / period) + a2 * (newest - (age + t2) / period);
        let got = lp
            .history
            .shaped_at_age(age, params.shaper.impulses(), period)
            .position_rad;
        assert!((got - expected).abs() < 1e-9, "{got} vs {expected}");
    }

    #[test]
    fn validation_names_the_parameter_that_is_wrong_and_its_value() {
        let refused = |p: MbTrajectoryParams| p.validate("mb_trajectory").unwrap_err();
        let mut p = MbTrajectoryParams::default();
        p.shaper.damping_ratio = 1.0;
        let e = refused(p);
        assert_eq!(e.field, "mb_trajectory.shaper.damping_ratio");
        assert!(e.reason.contains("got 1"), "{e}");
        let mut p = MbTrajectoryParams::default();
        p.shaper.frequency_hz = 0.5;
        let e = refused(p);
        assert_eq!(e.field, "mb_trajectory.shaper.frequency_hz");
        assert!(e.reason.contains("got 0.5"), "{e}");
        let p = MbTrajectoryParams {
            feedback_delay_s: 1.5,
            ..MbTrajectoryParams::default()
        };
        let e = refused(p);
        assert_eq!(e.field, "mb_trajectory.feedback_delay_s");
        assert!(e.reason.contains("got 1.5"), "{e}");
        // a look-back longer than the record may be: 2·1 s + t₂(1 Hz, ζ 0.99) ≈ 5.5 s
        let p = MbTrajectoryParams {
            feedback_delay_s: 1.0,
            shaper: ShaperParams {
                frequency_hz: 1.0,
                damping_ratio: 0.99,
            },
            ..MbTrajectoryParams::default()
        };
        let e = refused(p);
        assert_eq!(e.field, "mb_trajectory.feedback_delay_s");
        assert!(e.reason.contains("2·feedback_delay_s"), "{e}");
    }
}
