//! The torque controller: SEHA PI on the spring deflection, or the MB controller.

use crate::feedback::{JointFeedback, LoopState};
use crate::mb::{MbParams, MbTorqueController};
use crate::mb_feedforward::{MbFeedforwardController, MbFeedforwardParams};
use crate::pid::{GainError, Pid, PidGains};
use limbact_param_doc::ParamDoc;
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, ParamDoc)]
#[serde(rename_all = "snake_case")]
pub enum TorqueMode {
    /// PI on the spring torque k·(q_act − q_load) of the SEHA (Fig. 3)
    SehaPi,
    /// model-based, eq. 19 (rigid actuator)
    Mb,
    /// beyond the paper: the MB loop with its own gains (group `mb_feedforward`), the reference rate
    /// ΔṖ_r fed forward through the inverse model
    MbFeedforward,
}

/// `params/torque_controller.yaml`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ParamDoc)]
#[serde(deny_unknown_fields, default)]
#[param(live)]
pub struct TorqueControllerParams {
    /// seha_pi (PI on the spring torque, Fig. 3), mb (model-based, eq. 19) or mb_feedforward
    /// (beyond the paper, docs/beyond-the-paper.md); a switch resets the integrators
    pub mode: TorqueMode,
    /// controller period T
    #[param(unit = "s", read_only)]
    pub period_s: f64,
    /// SEHA torque PI on the spring torque error (Fig. 3)
    #[param(
        leaf("p", unit = "V/(N·m)", min = 0.0, max = 10.0),
        leaf("i", unit = "V/(N·m·s)", min = 0.0, max = 1000.0),
        leaf("d", unit = "V·s/(N·m)", min = 0.0, max = 1.0),
        leaf("u_clamp_max", unit = "V", min = -10.0, max = 10.0),
        leaf("u_clamp_min", unit = "V", min = -10.0, max = 10.0)
    )]
    pub seha_pi: PidGains,
    /// MB: the model-based controller of eqs. 17–19
    pub mb: MbParams,
    /// beyond the paper (mode `mb_feedforward`): the MB loop with the reference rate ΔṖ_r fed forward
    pub mb_feedforward: MbFeedforwardParams,
}

impl Default for TorqueControllerParams {
    fn default() -> Self {
        Self {
            mode: TorqueMode::Mb,
            period_s: 1.0e-3,
            seha_pi: PidGains {
                p: 0.5,
                i: 5.0,
                u_clamp_max: 10.0,
                u_clamp_min: -10.0,
                ..PidGains::default()
            },
            mb: MbParams::default(),
            mb_feedforward: MbFeedforwardParams::default(),
        }
    }
}

impl TorqueControllerParams {
    pub fn validate(&self) -> Result<(), GainError> {
        if !(self.period_s.is_finite() && self.period_s > 0.0) {
            return Err(GainError {
                field: "period_s".into(),
                reason: format!("must be finite and > 0, got {}", self.period_s),
            });
        }
        self.seha_pi.validate("seha_pi")?;
        self.mb.validate("mb")?;
        self.mb_feedforward.validate("mb_feedforward")
    }
}

#[derive(Debug, Clone)]
pub struct TorqueController {
    params: TorqueControllerParams,
    seha: Pid,
    mb: MbTorqueController,
    mb_feedforward: MbFeedforwardController,
    /// the last valve command of [`Self::update`], for a bumpless mode switch
    last_output_v: Option<f64>,
}

impl TorqueController {
    pub fn new(params: TorqueControllerParams) -> Result<Self, GainError> {
        params.validate()?;
        Ok(Self {
            seha: Pid::new(params.seha_pi.clone(), params.period_s)?,
            mb: MbTorqueController::new(params.mb.clone(), params.period_s)?,
            mb_feedforward: MbFeedforwardController::new(
                params.mb_feedforward.clone(),
                params.period_s,
            )?,
            last_output_v: None,
            params,
        })
    }

    pub fn params(&self) -> &TorqueControllerParams {
        &self.params
    }

    pub fn mode(&self) -> TorqueMode {
        self.params.mode
    }

    /// New gains take effect at the next sample. A mode change is bumpless: every loop is cleared
    /// and the new loop's integrator is preset at its first sample so that its valve command equals
    /// the old loop's last one ([`Self::preset_output`]); the error is then integrated from there.
    /// The period is fixed at construction.
    pub fn set_params(&mut self, params: TorqueControllerParams) -> Result<(), GainError> {
        params.validate()?;
        if params.period_s != self.params.period_s {
            return Err(GainError {
                field: "period_s".into(),
                reason: "is read-only once the controller runs".into(),
            });
        }
        let mode_changed = params.mode != self.params.mode;
        // validated above, so none of these can refuse (and leave a partial update behind)
        self.seha.set_gains(params.seha_pi.clone())?;
        self.mb.set_params(params.mb.clone())?;
        self.mb_feedforward
            .set_params(params.mb_feedforward.clone())?;
        self.params = params;
        if mode_changed {
            let last = self.last_output_v;
            self.reset();
            if let Some(u) = last {
                self.preset_output(u);
            }
        }
        Ok(())
    }

    /// Clears every loop (no bumpless preset survives a reset).
    pub fn reset(&mut self) {
        self.seha.reset();
        self.mb.reset();
        self.mb_feedforward.reset();
        self.last_output_v = None;
    }

    /// Bumpless transfer: the active loop's next output is `u_v` (its integrator absorbs the
    /// difference). [`Self::set_params`] calls it on a mode change.
    pub fn preset_output(&mut self, u_v: f64) {
        match self.params.mode {
            TorqueMode::SehaPi => self.seha.preset_output(u_v),
            TorqueMode::Mb => self.mb.preset_output(u_v),
            TorqueMode::MbFeedforward => self.mb_feedforward.preset_output(u_v),
        }
    }

    /// One sample: the valve command (V) and the loop state. The SEHA loop reports N·m, the MB loop
    /// pressure difference (Pa) and its ΔṖ demand terms (Pa/s).
    pub fn update(
        &mut self,
        torque_reference_nm: f64,
        torque_reference_rate_nm_s: f64,
        fb: &JointFeedback,
    ) -> (f64, LoopState) {
        let (u, state) = self.update_active(torque_reference_nm, torque_reference_rate_nm_s, fb);
        self.last_output_v = Some(u);
        (u, state)
    }

    fn update_active(
        &mut self,
        torque_reference_nm: f64,
        torque_reference_rate_nm_s: f64,
        fb: &JointFeedback,
    ) -> (f64, LoopState) {
        match self.params.mode {
            TorqueMode::SehaPi => {
                let t = self
                    .seha
                    .update(torque_reference_nm, fb.torque_spring_nm, 0.0);
                (
                    t.output,
                    LoopState::from_terms(torque_reference_nm, fb.torque_spring_nm, &t),
                )
            }
            TorqueMode::Mb => self
                .mb
                .update(torque_reference_nm, torque_reference_rate_nm_s, fb),
            TorqueMode::MbFeedforward => {
                self.mb_feedforward
                    .update(torque_reference_nm, torque_reference_rate_nm_s, fb)
            }
        }
    }
}
