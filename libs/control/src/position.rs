//! Position control of q_load: the paper's structures and the cascades that make them work.
//!
//! - `seha_pi`: the paper's PI on q_load through the SEHA (Fig. 6), output straight to the valve.
//!   The valve acts as a velocity source, which leaves the spring/load mode undamped: kept as the
//!   paper's baseline.
//! - `seha_cascade`: PID on q_load → torque reference → SEHA torque PI.
//! - `mb_cascade`: PID on q_load → torque reference → MB torque loop (Fig. 7). Over the linearised
//!   MB plant the load is a double integrator, so the paper's PI gets a D term on the measurement
//!   (velocity feedback); with `d = 0` it is exactly the paper's PI.
//! - `mb_trajectory` (beyond the paper): smooth set-point trajectory, inverse rigid-body model
//!   feed-forward and a PID on the tracking error → MB torque loop with ΔṖ_r feed-forward
//!   ([`crate::mb_trajectory`]).

use crate::feedback::{JointFeedback, LoopState};
use crate::friction::FrictionCompensation;
use crate::mb_trajectory::{MbTrajectoryLoop, MbTrajectoryParams};
use crate::pid::{GainError, Pid, PidGains};
use limbact_param_doc::ParamDoc;
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, ParamDoc)]
#[serde(rename_all = "snake_case")]
pub enum PositionMode {
    SehaPi,
    SehaCascade,
    MbCascade,
    /// beyond the paper: trajectory + inverse-model feed-forward + PID on the tracking error
    MbTrajectory,
}

/// `params/position_controller.yaml`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ParamDoc)]
#[serde(deny_unknown_fields, default)]
#[param(live)]
pub struct PositionControllerParams {
    /// seha_pi (the paper's PI to the valve), seha_cascade, mb_cascade (into the torque
    /// controller) or mb_trajectory (beyond the paper, docs/); a switch resets the integrator
    pub mode: PositionMode,
    /// controller period T
    #[param(unit = "s", read_only)]
    pub period_s: f64,
    /// direct SEHA PI (Fig. 6): valve command from the position error
    #[param(
        leaf("p", unit = "V/rad", min = 0.0, max = 1000.0),
        leaf("i", unit = "V/(rad·s)", min = 0.0, max = 10000.0),
        leaf("d", unit = "V·s/rad", min = 0.0, max = 100.0),
        leaf("u_clamp_max", unit = "V", min = -10.0, max = 10.0),
        leaf("u_clamp_min", unit = "V", min = -10.0, max = 10.0)
    )]
    pub seha_pi: PidGains,
    /// PID giving the torque reference of the SEHA torque PI
    #[param(
        leaf("p", unit = "N·m/rad", min = 0.0, max = 10000.0),
        leaf("i", unit = "N·m/(rad·s)", min = 0.0, max = 100000.0),
        leaf("d", unit = "N·m·s/rad", min = 0.0, max = 1000.0),
        leaf("u_clamp_max", unit = "N·m", min = -500.0, max = 500.0),
        leaf("u_clamp_min", unit = "N·m", min = -500.0, max = 500.0)
    )]
    pub seha_cascade: PidGains,
    /// PI (+ D on the measurement) giving the torque reference of the MB torque loop (Fig. 7)
    #[param(
        leaf("p", unit = "N·m/rad", min = 0.0, max = 10000.0),
        leaf("i", unit = "N·m/(rad·s)", min = 0.0, max = 100000.0),
        leaf("d", unit = "N·m·s/rad", min = 0.0, max = 1000.0),
        leaf("u_clamp_max", unit = "N·m", min = -500.0, max = 500.0),
        leaf("u_clamp_min", unit = "N·m", min = -500.0, max = 500.0)
    )]
    pub mb_cascade: PidGains,
    /// friction compensation of mb_cascade: T̂_f·tanh(e/e_f) added to the PID's torque reference
    /// (issue 23; torque_nm 0 is the paper's cascade, params/position_controller_paper_mb.yaml)
    pub mb_cascade_friction: FrictionCompensation,
    /// beyond the paper: minimum-jerk trajectory with inverse-model feed-forward into mb_feedforward
    pub mb_trajectory: MbTrajectoryParams,
}

impl Default for PositionControllerParams {
    fn default() -> Self {
        Self {
            mode: PositionMode::MbCascade,
            period_s: 1.0e-3,
            seha_pi: PidGains {
                p: 6.0,
                i: 1.0,
                u_clamp_max: 10.0,
                u_clamp_min: -10.0,
                ..PidGains::default()
            },
            seha_cascade: PidGains {
                p: 200.0,
                i: 0.0,
                d: 5.0,
                u_clamp_max: 60.0,
                u_clamp_min: -60.0,
                ..PidGains::default()
            },
            // issue 23: tuned on every step size at once with the friction compensation on
            // (docs/tuning.md); the paper's set is params/position_controller_paper_mb.yaml
            mb_cascade: PidGains {
                p: 600.0,
                i: 500.0,
                d: 25.0,
                u_clamp_max: 60.0,
                u_clamp_min: -60.0,
                ..PidGains::default()
            },
            mb_cascade_friction: FrictionCompensation {
                torque_nm: 3.0,
                error_band_rad: 5.0e-3,
            },
            mb_trajectory: MbTrajectoryParams::default(),
        }
    }
}

impl PositionControllerParams {
    /// These parameters with the paper's MB cascade (Fig. 7 as tuned once on the 200 mrad step
    /// before issue 23: p 200 N·m/rad, i 500 N·m/(rad·s), d 10 N·m·s/rad, no friction compensation),
    /// the set `params/position_controller_paper_mb.yaml` holds; everything else unchanged.
    pub fn with_paper_mb_cascade(mut self) -> Self {
        self.mb_cascade.p = 200.0;
        self.mb_cascade.i = 500.0;
        self.mb_cascade.d = 10.0;
        self.mb_cascade_friction.torque_nm = 0.0;
        self
    }

    pub fn validate(&self) -> Result<(), GainError> {
        if !(self.period_s.is_finite() && self.period_s > 0.0) {
            return Err(GainError {
                field: "period_s".into(),
                reason: format!("must be finite and > 0, got {}", self.period_s),
            });
        }
        self.seha_pi.validate("seha_pi")?;
        self.seha_cascade.validate("seha_cascade")?;
        self.mb_cascade.validate("mb_cascade")?;
        self.mb_cascade_friction.validate("mb_cascade_friction")?;
        self.mb_trajectory.validate("mb_trajectory")
    }
}

/// What the position loop sends on.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PositionCommand {
    /// straight to the valve (seha_pi), V
    Valve { u_v: f64 },
    /// to the torque loop (cascades); the rate is the backward difference of the reference
    Torque { torque_nm: f64, rate_nm_s: f64 },
}

#[derive(Debug, Clone)]
pub struct PositionController {
    params: PositionControllerParams,
    pid: Pid,
    previous_torque_nm: Option<f64>,
    trajectory: MbTrajectoryLoop,
    /// the last command of [`Self::update`], for a bumpless mode switch
    last_command: Option<PositionCommand>,
}

impl PositionController {
    pub fn new(params: PositionControllerParams) -> Result<Self, GainError> {
        params.validate()?;
        let pid = Pid::new(Self::gains_of(&params).clone(), params.period_s)?;
        Ok(Self {
            trajectory: MbTrajectoryLoop::new(params.mb_trajectory.clone(), params.period_s)?,
            params,
            pid,
            previous_torque_nm: None,
            last_command: None,
        })
    }

    fn gains_of(p: &PositionControllerParams) -> &PidGains {
        match p.mode {
            PositionMode::SehaPi => &p.seha_pi,
            PositionMode::SehaCascade => &p.seha_cascade,
            PositionMode::MbCascade => &p.mb_cascade,
            PositionMode::MbTrajectory => &p.mb_trajectory.pid,
        }
    }

    pub fn params(&self) -> &PositionControllerParams {
        &self.params
    }

    pub fn mode(&self) -> PositionMode {
        self.params.mode
    }

    /// Gains take effect at the next sample. A mode change clears the loops and is bumpless where
    /// the output stays the same quantity (between the torque cascades and `mb_trajectory`, N·m):
    /// the new loop's integrator is preset so that its first output equals the old loop's last
    /// ([`Self::preset_output`]). Between `seha_pi` (valve V) and a cascade (N·m) there is no common
    /// output to keep, and the new loop starts from a cleared integrator.
    pub fn set_params(&mut self, params: PositionControllerParams) -> Result<(), GainError> {
        params.validate()?;
        if params.period_s != self.params.period_s {
            return Err(GainError {
                field: "period_s".into(),
                reason: "is read-only once the controller runs".into(),
            });
        }
        let mode_changed = params.mode != self.params.mode;
        // validated above, so neither can refuse (and leave a partial update behind)
        self.pid.set_gains(Self::gains_of(&params).clone())?;
        self.trajectory.set_params(params.mb_trajectory.clone())?;
        self.params = params;
        if mode_changed {
            let last = self.last_command;
            self.reset();
            if let Some(c) = last {
                self.preset_output(c);
            }
        }
        Ok(())
    }

    /// Clears every loop (no bumpless preset survives a reset).
    pub fn reset(&mut self) {
        self.pid.reset();
        self.previous_torque_nm = None;
        self.trajectory.reset();
        self.last_command = None;
    }

    /// Anti-windup across the cascade: the torque loop reports that it could not deliver the last
    /// torque reference, saturated towards `direction` (> 0: it could not give more positive torque,
    /// e.g. the valve at +u_max or the MB inverse at its flow limit; < 0 the other way; 0: not
    /// saturated). In the cascade modes the position PID then takes back its last integrator step
    /// if that step pushed further in `direction` ([`Pid::hold_integrator_against`], conditional
    /// integration), so the i term (i = 500 in `mb_cascade`) does not wind up behind an inner loop
    /// that cannot follow. Call it after [`Self::update`] with the torque loop's answer to that
    /// update's command; in `seha_pi` (no inner loop) it does nothing.
    pub fn hold_against_inner_saturation(&mut self, direction: f64) {
        if direction == 0.0 || !direction.is_finite() {
            return;
        }
        match self.params.mode {
            PositionMode::SehaPi => {}
            PositionMode::SehaCascade | PositionMode::MbCascade => {
                self.pid.hold_integrator_against(direction)
            }
            PositionMode::MbTrajectory => self.trajectory.hold_integrator_against(direction),
        }
    }

    /// Bumpless transfer: the next output of the active loop is `command`, if it is the kind of
    /// command that loop gives (valve V for `seha_pi`, N·m otherwise); otherwise nothing changes.
    pub fn preset_output(&mut self, command: PositionCommand) {
        match (self.params.mode, command) {
            (PositionMode::SehaPi, PositionCommand::Valve { u_v }) => self.pid.preset_output(u_v),
            (PositionMode::MbTrajectory, PositionCommand::Torque { torque_nm, .. }) => {
                self.trajectory.preset_output(torque_nm)
            }
            (
                PositionMode::SehaCascade | PositionMode::MbCascade,
                PositionCommand::Torque { torque_nm, .. },
            ) => self.pid.preset_output(torque_nm),
            _ => {}
        }
    }

    pub fn update(
        &mut self,
        position_reference_rad: f64,
        fb: &JointFeedback,
    ) -> (PositionCommand, LoopState) {
        let (command, state) = self.update_active(position_reference_rad, fb);
        self.last_command = Some(command);
        (command, state)
    }

    fn update_active(
        &mut self,
        position_reference_rad: f64,
        fb: &JointFeedback,
    ) -> (PositionCommand, LoopState) {
        if self.params.mode == PositionMode::MbTrajectory {
            let out = self.trajectory.update(position_reference_rad, fb);
            return (
                PositionCommand::Torque {
                    torque_nm: out.torque_nm,
                    rate_nm_s: out.rate_nm_s,
                },
                out.state,
            );
        }
        // the friction compensation enters as the PID's feed-forward, inside its clamps
        let friction_nm = if self.params.mode == PositionMode::MbCascade {
            self.params
                .mb_cascade_friction
                .torque_for_error(position_reference_rad - fb.q_load_rad)
        } else {
            0.0
        };
        let terms = self
            .pid
            .update(position_reference_rad, fb.q_load_rad, friction_nm);
        let state = LoopState::from_terms(position_reference_rad, fb.q_load_rad, &terms);
        let command = match self.params.mode {
            PositionMode::SehaPi => PositionCommand::Valve { u_v: terms.output },
            PositionMode::SehaCascade | PositionMode::MbCascade | PositionMode::MbTrajectory => {
                let rate = self
                    .previous_torque_nm
                    .map_or(0.0, |prev| (terms.output - prev) / self.params.period_s);
                self.previous_torque_nm = Some(terms.output);
                PositionCommand::Torque {
                    torque_nm: terms.output,
                    rate_nm_s: rate,
                }
            }
        };
        (command, state)
    }
}
