//! The diagnostic measurement's two outer laws (issue 16), on top of each family's torque loop:
//!
//! - **transparent**: the interaction torque τ_int measured at the cuff is controlled to zero while
//!   the subject moves. The torque reference handed to the family's torque loop is
//!
//!   ```text
//!   T_r = Ĵ·q̈̂ + T̂_c·tanh(q̇̂/q̇_ε) + f̂_v·q̇̂  −  p·τ_int − i·∫τ_int dt
//!   ```
//!
//!   the exoskeleton's own inertia and friction as the family sees them (SEHA: the load body behind
//!   the spring, the spring torque being the reference; MB and MBFF: actuator and load body, the
//!   actuator torque V_r·ΔP being the reference), minus a PI on the interaction torque. q̇̂ is the
//!   filtered encoder velocity, q̈̂ its filtered difference. Which terms a family uses is in its gains
//!   (`params/diagnostic.yaml`, `docs/diagnostic-measurement.md`).
//! - **tracking** (position control during the perturbation): the load follows q_ref(t) with
//!
//!   ```text
//!   T_r = Ĵ·q̈_ref(t + τ_lead) + T̂_c·tanh(q̇_ref(t + τ_lead)/q̇_ε) + f̂_v·q̇_ref(t + τ_lead)
//!         + w·τ_int + p·e + i·∫e dt + d·ė,   e = q_ref(t) − q_load
//!   ```
//!
//!   the inverse rigid body of the trajectory (led by τ_lead, as `mb_trajectory` does for the hose
//!   delay), the measured interaction torque fed forward with weight w (the arm's reaction is a
//!   disturbance the exoskeleton can measure), and a PID on the tracking error.
//!
//! SEHA: T_r is the spring torque (PI on the deflection, Fig. 3); MB: the paper's loop (eq. 19);
//! MBFF: `mb_feedforward` with the reference rate Ṫ_r of the feed-forward part.

use crate::feedback::{JointFeedback, LoopState};
use crate::pid::GainError;
use crate::torque::{TorqueController, TorqueControllerParams, TorqueMode};
use crate::trajectory::TrajectoryPoint;
use crate::VelocityFilter;
use limbact_param_doc::ParamDoc;
use serde::{Deserialize, Serialize};

/// Controller family of the diagnostic measurement.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize, ParamDoc)]
#[serde(rename_all = "snake_case")]
pub enum DiagnosticFamily {
    /// the SEHA torque PI on the spring torque (plant `mechanics: seha`)
    Seha,
    /// the paper's model-based torque loop (plant `mechanics: rigid`)
    #[default]
    Mb,
    /// the MB loop with the reference rate fed forward (plant `mechanics: rigid`)
    Mbff,
}

impl DiagnosticFamily {
    pub const ALL: [DiagnosticFamily; 3] = [Self::Seha, Self::Mb, Self::Mbff];
    pub fn label(self) -> &'static str {
        match self {
            Self::Seha => "SEHA",
            Self::Mb => "MB",
            Self::Mbff => "MBFF",
        }
    }
    /// The parameter spelling (`seha`, `mb`, `mbff`).
    pub fn name(self) -> &'static str {
        match self {
            Self::Seha => "seha",
            Self::Mb => "mb",
            Self::Mbff => "mbff",
        }
    }
    pub fn torque_mode(self) -> TorqueMode {
        match self {
            Self::Seha => TorqueMode::SehaPi,
            Self::Mb => TorqueMode::Mb,
            Self::Mbff => TorqueMode::MbFeedforward,
        }
    }
}

/// The exoskeleton model a family compensates: T̂ = Ĵ·q̈ + T̂_c·tanh(q̇/q̇_ε) + f̂_v·q̇.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ParamDoc)]
#[serde(deny_unknown_fields, default)]
pub struct Compensation {
    /// Ĵ, the inertia compensated
    #[param(unit = "kg·m²")]
    pub inertia_kg_m2: f64,
    /// T̂_c, the Coulomb friction compensated
    #[param(unit = "N·m")]
    pub coulomb_torque_nm: f64,
    /// f̂_v, the viscous friction compensated
    #[param(unit = "N·m·s/rad")]
    pub viscous_nm_s_per_rad: f64,
    /// q̇_ε of the smoothed friction sign tanh(q̇/q̇_ε)
    #[param(unit = "rad/s")]
    pub friction_velocity_rad_s: f64,
}

impl Default for Compensation {
    fn default() -> Self {
        Self {
            inertia_kg_m2: 0.0,
            coulomb_torque_nm: 0.0,
            viscous_nm_s_per_rad: 0.0,
            friction_velocity_rad_s: 0.1,
        }
    }
}

impl Compensation {
    pub fn torque_nm(&self, velocity_rad_s: f64, acceleration_rad_s2: f64) -> f64 {
        self.inertia_kg_m2 * acceleration_rad_s2
            + self.coulomb_torque_nm * (velocity_rad_s / self.friction_velocity_rad_s).tanh()
            + self.viscous_nm_s_per_rad * velocity_rad_s
    }

    fn validate(&self, group: &str) -> Result<(), GainError> {
        non_negative(&format!("{group}.inertia_kg_m2"), self.inertia_kg_m2)?;
        non_negative(
            &format!("{group}.coulomb_torque_nm"),
            self.coulomb_torque_nm,
        )?;
        non_negative(
            &format!("{group}.viscous_nm_s_per_rad"),
            self.viscous_nm_s_per_rad,
        )?;
        positive(
            &format!("{group}.friction_velocity_rad_s"),
            self.friction_velocity_rad_s,
        )
    }
}

/// Transparent mode of one family.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ParamDoc)]
#[serde(deny_unknown_fields, default)]
pub struct TransparentGains {
    /// the exoskeleton's own inertia and friction, fed forward from the filtered encoder velocity
    /// and acceleration
    pub compensation: Compensation,
    /// p on −τ_int (N·m of torque reference per N·m of interaction torque)
    #[param(unit = "N·m/(N·m)")]
    pub interaction_p: f64,
    /// i on −τ_int
    #[param(unit = "1/s")]
    pub interaction_i: f64,
    /// |i-term| limit of the interaction-torque PI
    #[param(unit = "N·m")]
    pub interaction_i_limit_nm: f64,
    /// SEHA only: p of the spring-torque PI while transparent (p and i both 0: the torque loop's
    /// own seha_pi gains)
    #[param(unit = "V/(N·m)")]
    pub spring_torque_p: f64,
    /// SEHA only: i of the spring-torque PI while transparent
    #[param(unit = "V/(N·m·s)")]
    pub spring_torque_i: f64,
    /// valve command added per rad/s of the filtered load velocity: the valve is nearly a velocity
    /// source, so the SEHA actuator follows the arm without first deflecting the spring (0 for MB
    /// and MBFF, whose inverse model already delivers the displacement flow 2·V_r·q̇)
    #[param(unit = "V·s/rad")]
    pub valve_velocity_feedforward_v_s_per_rad: f64,
    /// time constant of the first-order filter of the encoder velocity
    #[param(unit = "s")]
    pub velocity_filter_time_constant_s: f64,
    /// time constant of the first-order filter of the velocity's difference (acceleration)
    #[param(unit = "s")]
    pub acceleration_filter_time_constant_s: f64,
}

impl Default for TransparentGains {
    fn default() -> Self {
        Self {
            compensation: Compensation::default(),
            interaction_p: 1.0,
            interaction_i: 0.0,
            interaction_i_limit_nm: 10.0,
            spring_torque_p: 0.0,
            spring_torque_i: 0.0,
            valve_velocity_feedforward_v_s_per_rad: 0.0,
            velocity_filter_time_constant_s: 0.005,
            acceleration_filter_time_constant_s: 0.01,
        }
    }
}

/// Position tracking of one family during the perturbation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ParamDoc)]
#[serde(deny_unknown_fields, default)]
pub struct TrackingGains {
    /// the inverse rigid body of the trajectory, evaluated lead_s ahead
    pub feedforward: Compensation,
    /// τ_lead: the feed-forward is evaluated for the trajectory this far ahead (≤ 0.05 s)
    #[param(unit = "s")]
    pub lead_s: f64,
    /// w: weight of the measured interaction torque fed forward
    #[param(unit = "N·m/(N·m)")]
    pub interaction_feedforward: f64,
    /// p of the PID on e = q_ref − q_load
    #[param(unit = "N·m/rad")]
    pub p: f64,
    /// i of the PID on e
    #[param(unit = "N·m/(rad·s)")]
    pub i: f64,
    /// d of the PID on e (on ė = q̇_ref − q̇̂)
    #[param(unit = "N·m·s/rad")]
    pub d: f64,
    /// |i-term| limit
    #[param(unit = "N·m")]
    pub i_limit_nm: f64,
    /// |T_r| limit of the torque reference while tracking
    #[param(unit = "N·m")]
    pub torque_limit_nm: f64,
    /// SEHA only: p of the spring-torque PI while tracking (p and i both 0: the torque loop's own
    /// seha_pi gains)
    #[param(unit = "V/(N·m)")]
    pub spring_torque_p: f64,
    /// SEHA only: i of the spring-torque PI while tracking
    #[param(unit = "V/(N·m·s)")]
    pub spring_torque_i: f64,
}

impl Default for TrackingGains {
    fn default() -> Self {
        Self {
            feedforward: Compensation::default(),
            lead_s: 0.0,
            interaction_feedforward: 1.0,
            p: 300.0,
            i: 0.0,
            d: 10.0,
            i_limit_nm: 20.0,
            torque_limit_nm: 65.0,
            spring_torque_p: 0.0,
            spring_torque_i: 0.0,
        }
    }
}

/// One family's diagnostic gains (`gains.<family>` of `diagnostic_controller`).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize, ParamDoc)]
#[serde(deny_unknown_fields, default)]
pub struct FamilyGains {
    /// transparent mode: the interaction torque controlled to zero
    pub transparent: TransparentGains,
    /// tracking mode: position control during the perturbation
    pub tracking: TrackingGains,
}

/// All families' gains.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ParamDoc)]
#[serde(deny_unknown_fields, default)]
pub struct DiagnosticGains {
    /// the outer laws on the SEHA torque PI
    pub seha: FamilyGains,
    /// the outer laws on the MB torque loop
    pub mb: FamilyGains,
    /// the outer laws on the MBFF torque loop
    pub mbff: FamilyGains,
}

/// `diagnostic_controller`'s parameters (`params/diagnostic_controller.yaml`): the family, every
/// family's outer-law gains and the family's torque loop.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize, ParamDoc)]
#[serde(deny_unknown_fields, default)]
#[param(live)]
pub struct DiagnosticControllerParams {
    /// the torque loop under the outer laws: seha (SEHA torque PI), mb (model-based, eq. 19) or
    /// mbff (MB with the reference rate fed forward); a change resets the controller
    pub family: DiagnosticFamily,
    /// the outer laws' gains of each family (docs/diagnostic-measurement.md, "Tuning")
    pub gains: DiagnosticGains,
    /// the torque loop's parameters, named as torque_controller's (torque_loop.mode is replaced by
    /// the family's mode); the scenario sets them to torque_controller's for the D-* experiments
    pub torque_loop: TorqueControllerParams,
}

impl DiagnosticControllerParams {
    pub fn validate(&self) -> Result<(), GainError> {
        self.gains.validate()?;
        self.torque_loop.validate()
    }
    /// The family's torque loop parameters, its mode set from the family.
    pub fn loop_params(&self) -> TorqueControllerParams {
        let mut p = self.torque_loop.clone();
        p.mode = self.family.torque_mode();
        p
    }
}

/// The load body of the reference plant (J_load, load friction) and the rigid body (J_act + J_load,
/// both frictions summed) of `shared/design/plant-model.md`: what each family can know of the
/// exoskeleton.
fn load_body_model() -> Compensation {
    Compensation {
        inertia_kg_m2: 0.10,
        coulomb_torque_nm: 0.3,
        viscous_nm_s_per_rad: 0.02,
        friction_velocity_rad_s: 0.1,
    }
}
fn rigid_body_model() -> Compensation {
    Compensation {
        inertia_kg_m2: 0.102,
        coulomb_torque_nm: 2.3,
        viscous_nm_s_per_rad: 0.12,
        friction_velocity_rad_s: 0.1,
    }
}

impl Default for DiagnosticGains {
    /// The shipped gains (`docs/diagnostic-measurement.md`, "Tuning": grid searches with
    /// `limbact-sim diagnostic --set …` on the relaxed arm).
    fn default() -> Self {
        Self {
            seha: FamilyGains {
                transparent: TransparentGains {
                    compensation: load_body_model(),
                    interaction_p: 0.2,
                    interaction_i: 0.0,
                    // an integral-dominated spring-torque loop rides over the vane's stick-slip
                    spring_torque_p: 0.1,
                    spring_torque_i: 40.0,
                    ..TransparentGains::default()
                },
                tracking: TrackingGains {
                    feedforward: load_body_model(),
                    p: 100.0,
                    d: 5.0,
                    ..TrackingGains::default()
                },
            },
            // issue 23: retuned on the relaxed and the co-contracted arm together (docs/tuning.md):
            // the stiffer arm needs the integral of τ_int (i 500; 1200 oscillates), and the MB
            // loop does best without the lagging inertia compensation
            mb: FamilyGains {
                transparent: TransparentGains {
                    compensation: Compensation {
                        inertia_kg_m2: 0.0,
                        ..rigid_body_model()
                    },
                    interaction_p: 0.5,
                    interaction_i: 500.0,
                    ..TransparentGains::default()
                },
                tracking: TrackingGains {
                    feedforward: rigid_body_model(),
                    interaction_feedforward: 0.0,
                    p: 300.0,
                    d: 15.0,
                    ..TrackingGains::default()
                },
            },
            mbff: FamilyGains {
                transparent: TransparentGains {
                    compensation: Compensation {
                        inertia_kg_m2: 0.05,
                        ..rigid_body_model()
                    },
                    interaction_p: 0.3,
                    interaction_i: 300.0,
                    ..TransparentGains::default()
                },
                tracking: TrackingGains {
                    feedforward: rigid_body_model(),
                    interaction_feedforward: 0.0,
                    lead_s: 0.007,
                    p: 300.0,
                    i: 500.0,
                    d: 15.0,
                    ..TrackingGains::default()
                },
            },
        }
    }
}

fn positive(field: &str, v: f64) -> Result<(), GainError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(GainError {
            field: field.into(),
            reason: format!("must be finite and > 0, got {v}"),
        })
    }
}

fn non_negative(field: &str, v: f64) -> Result<(), GainError> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(GainError {
            field: field.into(),
            reason: format!("must be finite and ≥ 0, got {v}"),
        })
    }
}

impl FamilyGains {
    pub fn validate(&self, group: &str) -> Result<(), GainError> {
        let t = &self.transparent;
        let g = |n: &str| format!("{group}.transparent.{n}");
        t.compensation.validate(&g("compensation"))?;
        non_negative(&g("interaction_p"), t.interaction_p)?;
        non_negative(&g("interaction_i"), t.interaction_i)?;
        non_negative(&g("interaction_i_limit_nm"), t.interaction_i_limit_nm)?;
        non_negative(&g("spring_torque_p"), t.spring_torque_p)?;
        non_negative(&g("spring_torque_i"), t.spring_torque_i)?;
        if !t.valve_velocity_feedforward_v_s_per_rad.is_finite() {
            return Err(GainError {
                field: g("valve_velocity_feedforward_v_s_per_rad"),
                reason: "must be finite".into(),
            });
        }
        positive(
            &g("velocity_filter_time_constant_s"),
            t.velocity_filter_time_constant_s,
        )?;
        positive(
            &g("acceleration_filter_time_constant_s"),
            t.acceleration_filter_time_constant_s,
        )?;
        let k = &self.tracking;
        let g = |n: &str| format!("{group}.tracking.{n}");
        k.feedforward.validate(&g("feedforward"))?;
        non_negative(&g("lead_s"), k.lead_s)?;
        if k.lead_s > 0.05 {
            return Err(GainError {
                field: g("lead_s"),
                reason: format!("must be ≤ 0.05 s, got {}", k.lead_s),
            });
        }
        non_negative(&g("interaction_feedforward"), k.interaction_feedforward)?;
        non_negative(&g("p"), k.p)?;
        non_negative(&g("i"), k.i)?;
        non_negative(&g("d"), k.d)?;
        non_negative(&g("i_limit_nm"), k.i_limit_nm)?;
        non_negative(&g("spring_torque_p"), k.spring_torque_p)?;
        non_negative(&g("spring_torque_i"), k.spring_torque_i)?;
        positive(&g("torque_limit_nm"), k.torque_limit_nm)
    }
}

impl DiagnosticGains {
    pub fn family(&self, f: DiagnosticFamily) -> &FamilyGains {
        match f {
            DiagnosticFamily::Seha => &self.seha,
            DiagnosticFamily::Mb => &self.mb,
            DiagnosticFamily::Mbff => &self.mbff,
        }
    }
    pub fn validate(&self) -> Result<(), GainError> {
        self.seha.validate("seha")?;
        self.mb.validate("mb")?;
        self.mbff.validate("mbff")
    }
}

/// What the outer law does this period.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum DiagnosticCommand {
    /// interaction torque to zero
    Transparent,
    /// follow `now`; `ahead` is the trajectory τ_lead later (for the feed-forward)
    Track {
        now: TrajectoryPoint,
        ahead: TrajectoryPoint,
    },
}

/// The terms of one period, for recording.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct DiagnosticTerms {
    pub torque_reference_nm: f64,
    pub compensation_nm: f64,
    pub interaction_term_nm: f64,
    pub feedback_nm: f64,
    pub velocity_estimate_rad_s: f64,
    pub acceleration_estimate_rad_s2: f64,
    pub tracking: bool,
}

/// The outer law plus the family's torque loop: one call per controller period.
#[derive(Debug, Clone)]
pub struct DiagnosticController {
    family: DiagnosticFamily,
    gains: FamilyGains,
    period_s: f64,
    torque: TorqueController,
    /// the torque loop's own parameters (the spring-torque PI overrides apply on top)
    torque_params: TorqueControllerParams,
    velocity: VelocityFilter,
    acceleration: VelocityFilter,
    previous_velocity: Option<f64>,
    interaction_integral_nm: f64,
    error_integral_nm: f64,
    previous_error: Option<f64>,
    previous_feedforward_nm: Option<f64>,
    was_tracking: bool,
}

impl DiagnosticController {
    /// `torque` are the torque loop's parameters (its mode is set from the family).
    pub fn new(
        family: DiagnosticFamily,
        gains: FamilyGains,
        mut torque: TorqueControllerParams,
    ) -> Result<Self, GainError> {
        gains.validate(family.label())?;
        torque.mode = family.torque_mode();
        let period_s = torque.period_s;
        Ok(Self {
            velocity: VelocityFilter::new(
                gains.transparent.velocity_filter_time_constant_s,
                period_s,
            ),
            acceleration: VelocityFilter::new(
                gains.transparent.acceleration_filter_time_constant_s,
                period_s,
            ),
            torque: TorqueController::new(Self::loop_params(&torque, &gains, false))?,
            torque_params: torque,
            family,
            gains,
            period_s,
            previous_velocity: None,
            interaction_integral_nm: 0.0,
            error_integral_nm: 0.0,
            previous_error: None,
            previous_feedforward_nm: None,
            was_tracking: false,
        })
    }

    /// The torque loop's parameters for transparent (`tracking` false) or tracking mode.
    fn loop_params(
        base: &TorqueControllerParams,
        gains: &FamilyGains,
        tracking: bool,
    ) -> TorqueControllerParams {
        let mut p = base.clone();
        let (kp, ki) = if tracking {
            (
                gains.tracking.spring_torque_p,
                gains.tracking.spring_torque_i,
            )
        } else {
            (
                gains.transparent.spring_torque_p,
                gains.transparent.spring_torque_i,
            )
        };
        if kp > 0.0 || ki > 0.0 {
            p.seha_pi.p = kp;
            p.seha_pi.i = ki;
        }
        p
    }

    fn switch_loop(&mut self, tracking: bool) -> Result<(), GainError> {
        let p = Self::loop_params(&self.torque_params, &self.gains, tracking);
        if &p != self.torque.params() {
            self.torque.set_params(p)?;
        }
        Ok(())
    }

    pub fn family(&self) -> DiagnosticFamily {
        self.family
    }

    pub fn reset(&mut self) {
        self.torque.reset();
        self.velocity.reset();
        self.acceleration.reset();
        self.previous_velocity = None;
        self.interaction_integral_nm = 0.0;
        self.error_integral_nm = 0.0;
        self.previous_error = None;
        self.previous_feedforward_nm = None;
        self.was_tracking = false;
        let _ = self.switch_loop(false);
    }

    /// One period: valve command (V), the torque loop's state and the outer terms.
    pub fn update(
        &mut self,
        command: DiagnosticCommand,
        fb: &JointFeedback,
        interaction_torque_nm: f64,
    ) -> (f64, LoopState, DiagnosticTerms) {
        let v = self.velocity.update(fb.qd_load_rad_s);
        let raw_acc = match self.previous_velocity {
            Some(prev) => (v - prev) / self.period_s,
            None => 0.0,
        };
        self.previous_velocity = Some(v);
        let a = self.acceleration.update(raw_acc);
        let mut terms = DiagnosticTerms {
            velocity_estimate_rad_s: v,
            acceleration_estimate_rad_s2: a,
            ..DiagnosticTerms::default()
        };
        let tracking = matches!(command, DiagnosticCommand::Track { .. });
        if tracking != self.was_tracking {
            // validated at construction: the override gains cannot be refused here
            let _ = self.switch_loop(tracking);
        }
        let mut valve_ff = 0.0;
        let (torque_ref, feedforward) = match command {
            DiagnosticCommand::Transparent => {
                self.was_tracking = false;
                let g = &self.gains.transparent;
                let comp = g.compensation.torque_nm(v, a);
                let lim = g.interaction_i_limit_nm;
                self.interaction_integral_nm = (self.interaction_integral_nm
                    + g.interaction_i * interaction_torque_nm * self.period_s)
                    .clamp(-lim, lim);
                let inter = -g.interaction_p * interaction_torque_nm - self.interaction_integral_nm;
                terms.compensation_nm = comp;
                terms.interaction_term_nm = inter;
                valve_ff = g.valve_velocity_feedforward_v_s_per_rad * v;
                (comp + inter, comp)
            }
            DiagnosticCommand::Track { now, ahead } => {
                if !self.was_tracking {
                    // bumpless start of tracking: no stale error history
                    self.error_integral_nm = 0.0;
                    self.previous_error = None;
                    self.was_tracking = true;
                }
                let g = &self.gains.tracking;
                let ff = g
                    .feedforward
                    .torque_nm(ahead.velocity_rad_s, ahead.acceleration_rad_s2);
                let e = now.position_rad - fb.q_load_rad;
                let ed = now.velocity_rad_s - v;
                self.error_integral_nm = (self.error_integral_nm + g.i * e * self.period_s)
                    .clamp(-g.i_limit_nm, g.i_limit_nm);
                self.previous_error = Some(e);
                let fbk = g.p * e + self.error_integral_nm + g.d * ed;
                let inter = g.interaction_feedforward * interaction_torque_nm;
                terms.compensation_nm = ff;
                terms.interaction_term_nm = inter;
                terms.feedback_nm = fbk;
                terms.tracking = true;
                let t = (ff + inter + fbk).clamp(-g.torque_limit_nm, g.torque_limit_nm);
                (t, ff)
            }
        };
        let rate = match self.previous_feedforward_nm {
            Some(prev) => (feedforward - prev) / self.period_s,
            None => 0.0,
        };
        self.previous_feedforward_nm = Some(feedforward);
        terms.torque_reference_nm = torque_ref;
        let (u, state) = self.torque.update(torque_ref, rate, fb);
        let u_max = self.torque.params().seha_pi.u_clamp_max.abs();
        let u = if valve_ff != 0.0 {
            (u + valve_ff).clamp(-u_max, u_max)
        } else {
            u
        };
        (u, state, terms)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gains_are_validated_naming_the_field() {
        let mut g = FamilyGains::default();
        g.validate("mb").unwrap();
        g.tracking.lead_s = 0.2;
        assert_eq!(g.validate("mb").unwrap_err().field, "mb.tracking.lead_s");
        let mut g = FamilyGains::default();
        g.transparent.compensation.friction_velocity_rad_s = 0.0;
        assert_eq!(
            g.validate("seha").unwrap_err().field,
            "seha.transparent.compensation.friction_velocity_rad_s"
        );
        let mut g = FamilyGains::default();
        g.transparent.interaction_p = f64::NAN;
        assert!(DiagnosticController::new(
            DiagnosticFamily::Mb,
            g,
            TorqueControllerParams::default()
        )
        .is_err());
    }

    #[test]
    fn transparent_reference_opposes_the_interaction_torque() {
        let g = FamilyGains {
            transparent: TransparentGains {
                interaction_p: 2.0,
                ..TransparentGains::default()
            },
            ..FamilyGains::default()
        };
        let mut c =
            DiagnosticController::new(DiagnosticFamily::Seha, g, TorqueControllerParams::default())
                .unwrap();
        let (_, state, terms) = c.update(
            DiagnosticCommand::Transparent,
            &JointFeedback::default(),
            1.5,
        );
        assert_eq!(terms.torque_reference_nm, -3.0);
        assert_eq!(state.reference, -3.0, "the spring-torque loop gets T_r");
    }

    #[test]
    fn tracking_adds_feedforward_interaction_and_pd() {
        let g = FamilyGains {
            tracking: TrackingGains {
                feedforward: Compensation {
                    inertia_kg_m2: 0.2,
                    ..Compensation::default()
                },
                interaction_feedforward: 1.0,
                p: 100.0,
                d: 0.0,
                ..TrackingGains::default()
            },
            ..FamilyGains::default()
        };
        let mut c =
            DiagnosticController::new(DiagnosticFamily::Mb, g, TorqueControllerParams::default())
                .unwrap();
        let p = |q: f64, a: f64| TrajectoryPoint {
            position_rad: q,
            velocity_rad_s: 0.0,
            acceleration_rad_s2: a,
            jerk_rad_s3: 0.0,
        };
        let (_, _, t) = c.update(
            DiagnosticCommand::Track {
                now: p(0.01, 0.0),
                ahead: p(0.0, 10.0),
            },
            &JointFeedback::default(),
            0.5,
        );
        assert!((t.torque_reference_nm - (0.2 * 10.0 + 0.5 + 100.0 * 0.01)).abs() < 1e-12);
        assert!(t.tracking);
    }
}
