//! `mb_feedforward`: the MB torque loop beyond the paper (see `docs/beyond-the-paper.md`).
//!
//! The paper's MB loop (eqs. 17–19, [`crate::mb`]) turns a ΔṖ demand into valve flow through the
//! inverse model but builds the demand from a PI on ΔP only, so every bit of tracking has to come out
//! of the PI, whose gain the first hose mode caps (p ≈ 45 1/s). Here the demand is
//!
//! ```text
//! ΔṖ_demand = ΔṖ_r + p·(ΔP_r(t − τ_r) − ΔP) + i·∫(ΔP_r(t − τ_r) − ΔP) dt,   ΔP_r = T_r/V_r (eq. 11)
//! ```
//!
//! the reference rate ΔṖ_r fed forward through the same inverse (it delivers almost all the flow),
//! and a PI that only corrects what the model misses. The PI may compare ΔP with the reference
//! delayed by τ_r (the hose wave delay), so it does not fight a lag the feed-forward cannot remove.
//! The MB controller itself is the paper's, unchanged; this module only chooses its inputs.

use crate::feedback::{JointFeedback, LoopState};
use crate::mb::{MbModel, MbParams, MbTorqueController};
use crate::pid::{GainError, PidGains};
use limbact_param_doc::ParamDoc;
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;

/// `torque_controller.mb_feedforward`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ParamDoc)]
#[serde(deny_unknown_fields, default)]
pub struct MbFeedforwardParams {
    /// PI on ΔP giving the ΔṖ demand (feed-forward included before the clamps)
    #[param(
        leaf("p", unit = "1/s", min = 0.0, max = 10000.0),
        leaf("i", unit = "1/s²", min = 0.0, max = 1000000.0),
        leaf("d", min = 0.0, max = 1.0),
        leaf("u_clamp_max", unit = "Pa/s", min = -1.0e11, max = 1.0e11),
        leaf("u_clamp_min", unit = "Pa/s", min = -1.0e11, max = 1.0e11)
    )]
    pub pressure_pi: PidGains,
    /// weight of ΔṖ_r in the demand (1 = the full reference rate)
    #[param(min = 0.0, max = 1.0)]
    pub reference_rate_feedforward: f64,
    /// τ_r: the PI compares ΔP with the reference this long ago
    #[param(unit = "s")]
    pub reference_delay_s: f64,
    /// time constant of the first-order filter on the velocity in the 2·V_r·q̇ term
    #[param(unit = "s")]
    pub velocity_filter_time_constant_s: f64,
    /// the controller's own plant model
    pub model: MbModel,
}

impl Default for MbFeedforwardParams {
    fn default() -> Self {
        Self {
            pressure_pi: PidGains {
                p: 40.0,
                i: 0.0,
                u_clamp_max: 2.0e9,
                u_clamp_min: -2.0e9,
                ..PidGains::default()
            },
            reference_rate_feedforward: 1.0,
            reference_delay_s: 0.0,
            velocity_filter_time_constant_s: 5.0e-3,
            model: MbModel::default(),
        }
    }
}

impl MbFeedforwardParams {
    /// The paper's MB parameters this loop runs with.
    pub fn mb_params(&self) -> MbParams {
        MbParams {
            pressure_pi: self.pressure_pi.clone(),
            reference_rate_feedforward: self.reference_rate_feedforward,
            velocity_filter_time_constant_s: self.velocity_filter_time_constant_s,
            model: self.model.clone(),
        }
    }

    pub fn validate(&self, group: &str) -> Result<(), GainError> {
        self.mb_params().validate(group)?;
        let d = self.reference_delay_s;
        if !(d.is_finite() && (0.0..=0.1).contains(&d)) {
            return Err(GainError {
                field: format!("{group}.reference_delay_s"),
                reason: format!("must be in [0, 0.1] s, got {d}"),
            });
        }
        Ok(())
    }
}

#[derive(Debug, Clone)]
pub struct MbFeedforwardController {
    params: MbFeedforwardParams,
    period_s: f64,
    mb: MbTorqueController,
    /// recent torque references, newest last
    references: VecDeque<f64>,
}

impl MbFeedforwardController {
    pub fn new(params: MbFeedforwardParams, period_s: f64) -> Result<Self, GainError> {
        Ok(Self {
            mb: MbTorqueController::new(params.mb_params(), period_s)?,
            params,
            period_s,
            references: VecDeque::new(),
        })
    }

    pub fn set_params(&mut self, params: MbFeedforwardParams) -> Result<(), GainError> {
        self.mb.set_params(params.mb_params())?;
        self.params = params;
        Ok(())
    }

    pub fn reset(&mut self) {
        self.mb.reset();
        self.references.clear();
    }

    /// Bumpless transfer: the next update gives the valve command `u_v`
    /// ([`MbTorqueController::preset_output`]).
    pub fn preset_output(&mut self, u_v: f64) {
        self.mb.preset_output(u_v);
    }

    fn delayed_reference(&self, delay_s: f64) -> f64 {
        let n = self.references.len();
        if n == 0 {
            return 0.0;
        }
        let k = (delay_s / self.period_s).min((n - 1) as f64);
        let i0 = k.floor() as usize;
        let f = k - i0 as f64;
        let a = self.references[n - 1 - i0];
        if f == 0.0 || i0 + 1 >= n {
            a
        } else {
            a + f * (self.references[n - 2 - i0] - a)
        }
    }

    /// One sample: valve command (V) and the loop state in pressure units (Pa, Pa/s).
    pub fn update(
        &mut self,
        torque_reference_nm: f64,
        torque_reference_rate_nm_s: f64,
        fb: &JointFeedback,
    ) -> (f64, LoopState) {
        let keep = (self.params.reference_delay_s / self.period_s).ceil() as usize + 2;
        self.references.push_back(torque_reference_nm);
        while self.references.len() > keep {
            self.references.pop_front();
        }
        let delayed = self.delayed_reference(self.params.reference_delay_s);
        self.mb.update(delayed, torque_reference_rate_nm_s, fb)
    }
}
