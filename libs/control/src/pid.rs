//! Discrete PID at a fixed period with output clamps and anti-windup. Parameter names follow
//! ros2_control's `control_toolbox` (`p`, `i`, `d`, `u_clamp_max`, `u_clamp_min`,
//! `antiwindup_strategy`, `tracking_time_constant`), so gains read the same in both.
//!
//! - P on the error, I by forward Euler (`I[k+1] = I[k] + i·T·e[k]`), D on the **measurement**
//!   (no kick on reference steps) through a first-order filter of time constant
//!   `d_filter_time_constant_s` (backward Euler).
//! - `conditional_integration`: while the output is clamped, the integrator only moves in the
//!   direction that leaves the clamp. `back_calculation`: the integrator is pulled back by
//!   `(u − u_unclamped)/tracking_time_constant`. `none`: plain integration (for comparison).

use limbact_param_doc::ParamDoc;
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, ParamDoc)]
#[serde(rename_all = "snake_case")]
pub enum AntiWindup {
    None,
    ConditionalIntegration,
    BackCalculation,
}

/// Gains and limits, in the units of the loop they serve: each field holding a `PidGains` says
/// them with `#[param(leaf("p", unit = …))]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ParamDoc)]
#[serde(deny_unknown_fields, default)]
pub struct PidGains {
    /// proportional gain
    pub p: f64,
    /// integral gain
    pub i: f64,
    /// derivative gain, on the measurement
    pub d: f64,
    /// upper clamp of the output
    pub u_clamp_max: f64,
    /// lower clamp of the output
    pub u_clamp_min: f64,
    /// what the integrator does while the output is clamped
    pub antiwindup_strategy: AntiWindup,
    /// back-calculation time constant T_t; 0 means √(T_i·T_d) or, without D, T_i = p/i
    #[param(unit = "s")]
    pub tracking_time_constant: f64,
    /// time constant of the first-order filter on the derivative
    #[param(unit = "s")]
    pub d_filter_time_constant_s: f64,
}

impl Default for PidGains {
    fn default() -> Self {
        Self {
            p: 0.0,
            i: 0.0,
            d: 0.0,
            u_clamp_max: f64::INFINITY,
            u_clamp_min: f64::NEG_INFINITY,
            antiwindup_strategy: AntiWindup::ConditionalIntegration,
            tracking_time_constant: 0.0,
            d_filter_time_constant_s: 2.0e-3,
        }
    }
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{field}: {reason}")]
pub struct GainError {
    pub field: String,
    pub reason: String,
}

impl PidGains {
    /// Checks the gains; `group` prefixes the field names in errors (e.g. `seha_pi`).
    pub fn validate(&self, group: &str) -> Result<(), GainError> {
        self.validate_fields(&format!("{group}."))
    }

    /// [`Self::validate`] with `prefix` put verbatim in front of the field names.
    fn validate_fields(&self, prefix: &str) -> Result<(), GainError> {
        let e = |f: &str, r: String| {
            Err(GainError {
                field: format!("{prefix}{f}"),
                reason: r,
            })
        };
        for (name, v) in [
            ("p", self.p),
            ("i", self.i),
            ("d", self.d),
            ("tracking_time_constant", self.tracking_time_constant),
            ("d_filter_time_constant_s", self.d_filter_time_constant_s),
        ] {
            if !v.is_finite() {
                return e(name, format!("must be finite, got {v}"));
            }
            if v < 0.0 {
                return e(name, format!("must be ≥ 0, got {v}"));
            }
        }
        if self.u_clamp_max.is_nan() {
            return e("u_clamp_max", "must not be NaN".into());
        }
        if self.u_clamp_min.is_nan() {
            return e("u_clamp_min", "must not be NaN".into());
        }
        if self.u_clamp_min >= self.u_clamp_max {
            return e(
                "u_clamp_min",
                format!(
                    "must be < u_clamp_max ({} ≥ {})",
                    self.u_clamp_min, self.u_clamp_max
                ),
            );
        }
        Ok(())
    }
}

/// What the controller did in one sample, for recording.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PidTerms {
    pub error: f64,
    pub p_term: f64,
    pub i_term: f64,
    pub d_term: f64,
    pub feedforward: f64,
    /// clamped output
    pub output: f64,
    pub saturated: bool,
}

impl PidTerms {
    /// +1 when the output was clamped at its upper limit, −1 at its lower limit, 0 otherwise.
    pub fn saturation_direction(&self) -> f64 {
        if !self.saturated {
            return 0.0;
        }
        let unclamped = self.p_term + self.i_term + self.d_term + self.feedforward;
        if unclamped > self.output {
            1.0
        } else if unclamped < self.output {
            -1.0
        } else {
            0.0
        }
    }
}

#[derive(Debug, Clone)]
pub struct Pid {
    gains: PidGains,
    period_s: f64,
    integral: f64,
    d_state: f64,
    previous_measurement: Option<f64>,
    last_increment: f64,
    /// bumpless transfer: the output the next update must give (see [`Pid::preset_output`])
    output_preset: Option<f64>,
}

impl Pid {
    /// Refuses gains that [`PidGains::validate`] refuses (NaN, negative gains, `u_clamp_min ≥
    /// u_clamp_max`: `f64::clamp` would panic on them in [`Pid::update`]) and a period that is not
    /// finite and > 0. Field names in the error are bare (`p`, `u_clamp_min`, `period_s`).
    pub fn new(gains: PidGains, period_s: f64) -> Result<Self, GainError> {
        gains.validate_fields("")?;
        if !(period_s.is_finite() && period_s > 0.0) {
            return Err(GainError {
                field: "period_s".into(),
                reason: format!("must be finite and > 0, got {period_s}"),
            });
        }
        Ok(Self {
            gains,
            period_s,
            integral: 0.0,
            d_state: 0.0,
            previous_measurement: None,
            last_increment: 0.0,
            output_preset: None,
        })
    }

    pub fn gains(&self) -> &PidGains {
        &self.gains
    }

    /// New gains take effect at the next sample; the integrator keeps its contribution. Invalid
    /// gains are refused and change nothing.
    pub fn set_gains(&mut self, gains: PidGains) -> Result<(), GainError> {
        gains.validate_fields("")?;
        self.gains = gains;
        Ok(())
    }

    pub fn reset(&mut self) {
        self.integral = 0.0;
        self.d_state = 0.0;
        self.previous_measurement = None;
        self.last_increment = 0.0;
        self.output_preset = None;
    }

    /// Bumpless transfer: the next [`Pid::update`] sets the integrator so that its (unclamped)
    /// output is `output`, whatever the error then is; integration goes on from there. Cleared by
    /// [`Pid::reset`].
    pub fn preset_output(&mut self, output: f64) {
        self.output_preset = output.is_finite().then_some(output);
    }

    /// Presets the integrator so that the next output equals `output` for zero error (bumpless
    /// transfer).
    pub fn preset_integral(&mut self, value: f64) {
        self.integral = value;
    }

    pub fn integral(&self) -> f64 {
        self.integral
    }

    /// One sample: `reference − measurement` is the error, D acts on `measurement` only.
    pub fn update(&mut self, reference: f64, measurement: f64, feedforward: f64) -> PidTerms {
        let g = &self.gains;
        let t = self.period_s;
        let error = reference - measurement;
        let p_term = g.p * error;
        // D on the measurement, filtered: D[k] = τ/(τ+T)·D[k−1] − d/(τ+T)·(y[k] − y[k−1])
        let dy = self
            .previous_measurement
            .map_or(0.0, |prev| measurement - prev);
        self.previous_measurement = Some(measurement);
        let tau = g.d_filter_time_constant_s;
        self.d_state = (tau * self.d_state - g.d * dy) / (tau + t);
        if let Some(target) = self.output_preset.take() {
            self.integral = target - p_term - self.d_state - feedforward;
        }
        let i_term = self.integral;
        let unclamped = p_term + i_term + self.d_state + feedforward;
        let output = unclamped.clamp(g.u_clamp_min, g.u_clamp_max);
        let saturated = output != unclamped;

        let increment = g.i * t * error;
        self.last_increment = match g.antiwindup_strategy {
            AntiWindup::None => increment,
            AntiWindup::ConditionalIntegration => {
                if saturated && increment * (unclamped - output) > 0.0 {
                    0.0
                } else {
                    increment
                }
            }
            AntiWindup::BackCalculation => {
                let tt = if g.tracking_time_constant > 0.0 {
                    g.tracking_time_constant
                } else if g.d > 0.0 && g.i > 0.0 {
                    ((g.p / g.i) * (g.d / g.p.max(f64::MIN_POSITIVE))).sqrt()
                } else if g.i > 0.0 {
                    g.p / g.i
                } else {
                    1.0
                };
                increment + t * (output - unclamped) / tt.max(t)
            }
        };
        self.integral += self.last_increment;
        PidTerms {
            error,
            p_term,
            i_term,
            d_term: self.d_state,
            feedforward,
            output,
            saturated,
        }
    }

    /// Conditional integration for a saturation that happens downstream of this PID (e.g. in the
    /// valve after the MB inverse): undoes the last integrator step if it pushed further in
    /// `direction` (the sign of the excess the actuator could not deliver).
    pub fn hold_integrator_against(&mut self, direction: f64) {
        if self.gains.antiwindup_strategy != AntiWindup::None
            && self.last_increment * direction > 0.0
        {
            self.integral -= self.last_increment;
            self.last_increment = 0.0;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn gains(p: f64, i: f64) -> PidGains {
        PidGains {
            p,
            i,
            ..PidGains::default()
        }
    }

    #[test]
    fn pi_terms_follow_the_discrete_law() {
        let mut pid = Pid::new(gains(2.0, 10.0), 0.001).unwrap();
        let t0 = pid.update(1.0, 0.0, 0.5);
        assert_eq!(
            (t0.p_term, t0.i_term, t0.feedforward, t0.output),
            (2.0, 0.0, 0.5, 2.5)
        );
        let t1 = pid.update(1.0, 0.0, 0.0);
        assert!((t1.i_term - 0.01).abs() < 1e-15);
        assert!((t1.output - 2.01).abs() < 1e-15);
    }

    #[test]
    fn derivative_acts_on_the_measurement_only() {
        let mut pid = Pid::new(
            PidGains {
                d: 1.0,
                d_filter_time_constant_s: 0.0,
                ..PidGains::default()
            },
            0.001,
        )
        .unwrap();
        pid.update(0.0, 0.0, 0.0);
        // a reference step gives no derivative kick
        assert_eq!(pid.update(5.0, 0.0, 0.0).d_term, 0.0);
        // a measurement ramp of 1/s gives −d·1
        let t = pid.update(5.0, 0.001, 0.0);
        assert!((t.d_term + 1.0).abs() < 1e-9, "{t:?}");
    }

    #[test]
    fn derivative_filter_is_first_order() {
        let tau = 0.01;
        let mut pid = Pid::new(
            PidGains {
                d: 1.0,
                d_filter_time_constant_s: tau,
                ..PidGains::default()
            },
            0.001,
        )
        .unwrap();
        pid.update(0.0, 0.0, 0.0);
        let mut y = 0.0;
        let mut last = 0.0;
        for _ in 0..10 {
            y += 0.001;
            last = pid.update(0.0, y, 0.0).d_term;
        }
        // after one time constant of a unit-slope ramp, ≈ 1 − e⁻¹ of the final −1 (backward Euler: 1 − (τ/(τ+T))^n)
        let expected = -(1.0 - (tau / (tau + 0.001_f64)).powi(10));
        assert!((last - expected).abs() < 1e-9, "{last} vs {expected}");
    }

    fn windup_run(strategy: AntiWindup) -> (f64, usize) {
        let g = PidGains {
            p: 1.0,
            i: 50.0,
            u_clamp_max: 1.0,
            u_clamp_min: -1.0,
            antiwindup_strategy: strategy,
            tracking_time_constant: 0.02,
            ..PidGains::default()
        };
        let mut pid = Pid::new(g, 0.001).unwrap();
        // a plant that cannot follow: long saturation, then the reference drops
        for _ in 0..2000 {
            pid.update(5.0, 0.0, 0.0);
        }
        let wound = pid.integral();
        // steps needed for the output to leave the upper clamp once the error reverses
        let mut n = 0;
        while pid.update(-0.5, 0.0, 0.0).output >= 1.0 {
            n += 1;
            if n > 100_000 {
                break;
            }
        }
        (wound, n)
    }

    #[test]
    fn anti_windup_limits_the_integrator_and_the_recovery() {
        let (none_int, none_steps) = windup_run(AntiWindup::None);
        let (ci_int, ci_steps) = windup_run(AntiWindup::ConditionalIntegration);
        let (bc_int, bc_steps) = windup_run(AntiWindup::BackCalculation);
        assert!(none_int > 400.0, "{none_int}");
        assert!(ci_int.abs() < 1e-9, "{ci_int}"); // integration stopped at once while clamped
        assert!(bc_int < 5.0, "{bc_int}");
        assert!(
            none_steps > 10 * ci_steps.max(1) && none_steps > 10 * bc_steps.max(1),
            "{none_steps} {ci_steps} {bc_steps}"
        );
    }

    #[test]
    fn gains_are_validated() {
        assert!(gains(1.0, 1.0).validate("g").is_ok());
        let e = gains(f64::NAN, 1.0).validate("g").unwrap_err();
        assert_eq!(e.field, "g.p");
        let e = PidGains {
            u_clamp_min: 1.0,
            u_clamp_max: 1.0,
            ..PidGains::default()
        }
        .validate("g")
        .unwrap_err();
        assert_eq!(e.field, "g.u_clamp_min");
        let e = gains(1.0, -1.0).validate("g").unwrap_err();
        assert_eq!(e.field, "g.i");
    }

    #[test]
    fn new_and_set_gains_refuse_what_clamp_would_panic_on() {
        // before: Pid::new took these and the first update panicked in f64::clamp
        let inverted = PidGains {
            u_clamp_min: 1.0,
            u_clamp_max: -1.0,
            ..gains(1.0, 1.0)
        };
        assert_eq!(
            Pid::new(inverted.clone(), 0.001).unwrap_err().field,
            "u_clamp_min"
        );
        let nan_min = PidGains {
            u_clamp_min: f64::NAN,
            ..gains(1.0, 1.0)
        };
        assert_eq!(
            Pid::new(nan_min.clone(), 0.001).unwrap_err().field,
            "u_clamp_min"
        );
        let nan_max = PidGains {
            u_clamp_max: f64::NAN,
            ..gains(1.0, 1.0)
        };
        assert_eq!(Pid::new(nan_max, 0.001).unwrap_err().field, "u_clamp_max");
        assert_eq!(
            Pid::new(gains(f64::NAN, 1.0), 0.001).unwrap_err().field,
            "p"
        );
        assert_eq!(
            Pid::new(gains(1.0, 1.0), 0.0).unwrap_err().field,
            "period_s"
        );
        let mut pid = Pid::new(gains(2.0, 0.0), 0.001).unwrap();
        assert!(pid.set_gains(inverted).is_err());
        assert!(pid.set_gains(nan_min).is_err());
        // refused sets changed nothing, and the update does not panic
        assert_eq!(pid.gains(), &gains(2.0, 0.0));
        assert_eq!(pid.update(1.0, 0.0, 0.0).output, 2.0);
    }
}
