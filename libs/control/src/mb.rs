//! The model-based (MB) torque controller of the paper (eqs. 17–19), written consistently.
//!
//! # Derivation (eq. 17 with the missing ½)
//! Eqs. 8–9 give, with V_A, V_B the compressed volumes of each side (chamber + dead volume + hose):
//!
//! ```text
//! Ṗ_A = β/V_A·( Q_A − V_r·q̇ − K_L·ΔP)
//! Ṗ_B = β/V_B·(−Q_B + V_r·q̇ + K_L·ΔP)
//! ```
//!
//! For a symmetric valve Q_A ≈ Q_B; writing both as their mean Q = (Q_A + Q_B)/2,
//!
//! ```text
//! ΔṖ = Ṗ_A − Ṗ_B = β·(1/V_A + 1/V_B)·(Q − V_r·q̇ − K_L·ΔP)
//!    = β·V_total/(V_A·V_B) · ½·(Q_A + Q_B − 2·V_r·q̇ − 2·K_L·ΔP)          (eq. 17, corrected)
//! ```
//!
//! with V_total = V_A + V_B. The paper prints eq. 17 without the ½. Solved for the flow the valve must
//! deliver:
//!
//! ```text
//! Q_A + Q_B = 2·V_A·V_B/(β·V_total)·ΔṖ + 2·V_r·q̇ + 2·K_L·ΔP
//! ```
//!
//! # Inverting the valve (eqs. 18–19, consistent form)
//! With the port conductances of eqs. 3–6 and w_i the root of each port's pressure drop
//! (w_1 = √(P_S − P_A), w_2 = √(P_A − P_T), w_3 = √(P_B − P_T), w_4 = √(P_S − P_B)), eqs. 1–2 give
//!
//! ```text
//! Q_A + Q_B = K_c·[ (x + d_1)·w_1 − (d_2 − x)·w_2 + (x + d_3)·w_3 − (d_4 − x)·w_4 ]
//!           = K_c·[ x·Σ o_i·w_i + Σ (−1)^(i+1)·o_i·d_i·w_i ]
//! ```
//!
//! where o_i ∈ {0, 1} says whether port i is open. The open set is taken at the previous spool
//! position x(kT) (eqs. 18–19 evaluate K_v,i at x(kT)); solving for the new spool position:
//!
//! ```text
//! x(kT+T) = [ (Q_A + Q_B)/K_c + Σ (−1)^i·o_i·d_i·w_i ] / Σ o_i·w_i ,   u = x/K_ux  (clamped to ±u_max)
//! ```
//!
//! which is eq. 18 with the flows and positions kept apart. ΔṖ comes from a PI on the pressure
//! difference error (Fig. 4, eq. 19). When Σ o_i·w_i is close to zero (all open ports without pressure
//! drop: the valve cannot deliver flow in that direction), the spool is sent to the stroke limit in the
//! direction of the required flow and the loop reports saturation.

use crate::feedback::{JointFeedback, LoopState};
use crate::pid::{GainError, Pid, PidGains};
use crate::VelocityFilter;
use limbact_param_doc::ParamDoc;
use serde::{Deserialize, Serialize};

/// The controller's own model of the plant: deliberately separate from the plant's parameters so
/// that model mismatch can be studied.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ParamDoc)]
#[serde(deny_unknown_fields, default)]
pub struct MbModel {
    /// model V_r, displaced volume per radian
    #[param(unit = "m³/rad")]
    pub displacement_m3_per_rad: f64,
    /// model β_eff, effective bulk modulus
    #[param(unit = "Pa")]
    pub bulk_modulus_pa: f64,
    /// model S, half stroke
    #[param(unit = "rad")]
    pub half_stroke_rad: f64,
    /// model dead volume per chamber
    #[param(unit = "m³")]
    pub dead_volume_m3: f64,
    /// model volume of one hose (it is compressed with its chamber)
    #[param(unit = "m³")]
    pub hose_volume_m3: f64,
    /// model K_c = h·C_d·√(2/ρ) (eq. 7)
    #[param(unit = "m²/(s·√Pa)")]
    pub orifice_coefficient: f64,
    /// model d_1..d_4, underlaps of P→A, A→T, B→T, P→B
    #[param(unit = "m")]
    pub underlap_m: [f64; 4],
    /// model K_L, internal leakage coefficient
    #[param(unit = "m³/(s·Pa)")]
    pub leakage_m3_per_s_pa: f64,
    /// model P_S, supply pressure (gauge)
    #[param(unit = "Pa")]
    pub supply_pressure_pa: f64,
    /// model P_T, tank pressure (gauge)
    #[param(unit = "Pa")]
    pub tank_pressure_pa: f64,
    /// model K_ux, spool position per volt
    #[param(unit = "m/V")]
    pub valve_gain_m_per_v: f64,
    /// model u_max, largest valve command
    #[param(unit = "V")]
    pub u_max_v: f64,
}

impl Default for MbModel {
    /// The reference plant of plant-model.md ([`limbact_hydraulics::PlantParams::default`]).
    fn default() -> Self {
        Self::from_plant(&limbact_hydraulics::PlantParams::default())
    }
}

impl MbModel {
    /// The model that matches a plant exactly (no mismatch): every value taken from the plant's
    /// parameters, the hose volume compressed with its chamber.
    pub fn from_plant(p: &limbact_hydraulics::PlantParams) -> Self {
        Self {
            displacement_m3_per_rad: p.actuator.displacement_m3_per_rad,
            bulk_modulus_pa: p.fluid.bulk_modulus_pa,
            half_stroke_rad: p.actuator.half_stroke_rad,
            dead_volume_m3: p.actuator.dead_volume_m3,
            // π·d²/4·L, rounded as params/torque_controller.yaml (and docs/parameters.md) quote it
            hose_volume_m3: std::f64::consts::PI * (p.hose.bore_m * p.hose.bore_m) / 4.0
                * p.hose.length_m,
            orifice_coefficient: p.orifice_coefficient(),
            underlap_m: p.valve.underlap_m,
            leakage_m3_per_s_pa: p.actuator.leakage_m3_per_s_pa,
            supply_pressure_pa: p.supply_pressure_pa,
            tank_pressure_pa: p.tank_pressure_pa,
            valve_gain_m_per_v: p.valve.gain_m_per_v,
            u_max_v: p.valve.u_max_v,
        }
    }
}

/// Result of inverting the valve for a required flow.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ValveInverse {
    /// spool position asked for, m (within the stroke)
    pub spool_position_m: f64,
    /// the flow could not be delivered (stroke limit, or no pressure drop across the open ports);
    /// the sign says in which direction
    pub saturation: f64,
}

impl MbModel {
    pub fn validate(&self, group: &str) -> Result<(), GainError> {
        let e = |f: &str, r: String| {
            Err(GainError {
                field: format!("{group}.{f}"),
                reason: r,
            })
        };
        for (n, v) in [
            ("displacement_m3_per_rad", self.displacement_m3_per_rad),
            ("bulk_modulus_pa", self.bulk_modulus_pa),
            ("half_stroke_rad", self.half_stroke_rad),
            ("orifice_coefficient", self.orifice_coefficient),
            ("valve_gain_m_per_v", self.valve_gain_m_per_v),
            ("u_max_v", self.u_max_v),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return e(n, format!("must be finite and > 0, got {v}"));
            }
        }
        for (n, v) in [
            ("dead_volume_m3", self.dead_volume_m3),
            ("hose_volume_m3", self.hose_volume_m3),
            ("leakage_m3_per_s_pa", self.leakage_m3_per_s_pa),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return e(n, format!("must be finite and ≥ 0, got {v}"));
            }
        }
        if self.dead_volume_m3 + self.hose_volume_m3 <= 0.0 {
            return e(
                "dead_volume_m3",
                "dead volume plus hose volume must be > 0".into(),
            );
        }
        if !(self.supply_pressure_pa.is_finite()
            && self.tank_pressure_pa.is_finite()
            && self.supply_pressure_pa > self.tank_pressure_pa)
        {
            return e(
                "supply_pressure_pa",
                format!(
                    "must be finite and exceed tank_pressure_pa, got {} / {}",
                    self.supply_pressure_pa, self.tank_pressure_pa
                ),
            );
        }
        let stroke = self.valve_gain_m_per_v * self.u_max_v;
        for (i, d) in self.underlap_m.iter().enumerate() {
            if !d.is_finite() || *d <= -stroke {
                return e(
                    &format!("underlap_m[{i}]"),
                    format!("must be finite and > −stroke ({stroke} m), got {d}"),
                );
            }
        }
        Ok(())
    }

    /// Compressed volumes (V_A, V_B) at vane angle q: chamber + dead volume + hose.
    pub fn side_volumes_m3(&self, q_act_rad: f64) -> (f64, f64) {
        let s = self.half_stroke_rad;
        let q = q_act_rad.clamp(-s, s);
        let fixed = self.dead_volume_m3 + self.hose_volume_m3;
        (
            self.displacement_m3_per_rad * (s + q) + fixed,
            self.displacement_m3_per_rad * (s - q) + fixed,
        )
    }

    /// Q_A + Q_B needed for a pressure-difference rate (eq. 17 corrected, solved for the flows).
    pub fn required_flow_sum_m3_s(
        &self,
        delta_p_rate_pa_s: f64,
        delta_p_pa: f64,
        q_act_rad: f64,
        qd_act_rad_s: f64,
    ) -> f64 {
        let (va, vb) = self.side_volumes_m3(q_act_rad);
        2.0 * va * vb / (self.bulk_modulus_pa * (va + vb)) * delta_p_rate_pa_s
            + 2.0 * self.displacement_m3_per_rad * qd_act_rad_s
            + 2.0 * self.leakage_m3_per_s_pa * delta_p_pa
    }

    /// ΔṖ for which [`Self::required_flow_sum_m3_s`] asks `flow_sum` (its inverse).
    pub fn delta_p_rate_for_flow_sum(
        &self,
        flow_sum_m3_s: f64,
        delta_p_pa: f64,
        q_act_rad: f64,
        qd_act_rad_s: f64,
    ) -> f64 {
        let (va, vb) = self.side_volumes_m3(q_act_rad);
        (flow_sum_m3_s
            - 2.0 * self.displacement_m3_per_rad * qd_act_rad_s
            - 2.0 * self.leakage_m3_per_s_pa * delta_p_pa)
            * self.bulk_modulus_pa
            * (va + vb)
            / (2.0 * va * vb)
    }

    /// Σ o_i·w_i and Σ (−1)^i·o_i·d_i·w_i of the module doc, with the open ports judged at
    /// `spool_m`.
    fn port_weights(&self, p_a_pa: f64, p_b_pa: f64, spool_m: f64) -> (f64, f64) {
        let (ps, pt) = (self.supply_pressure_pa, self.tank_pressure_pa);
        let root = |dp: f64| dp.max(0.0).sqrt();
        let w = [
            root(ps - p_a_pa),
            root(p_a_pa - pt),
            root(p_b_pa - pt),
            root(ps - p_b_pa),
        ];
        let d = self.underlap_m;
        let x0 = spool_m;
        let open = [x0 >= -d[0], x0 <= d[1], x0 >= -d[2], x0 <= d[3]];
        let mut weight_sum = 0.0;
        let mut underlap_term = 0.0;
        for i in 0..4 {
            if open[i] {
                weight_sum += w[i];
                // (−1)^i with i = 1..4: −d_1·w_1 + d_2·w_2 − d_3·w_3 + d_4·w_4
                let sign = if i % 2 == 0 { -1.0 } else { 1.0 };
                underlap_term += sign * d[i] * w[i];
            }
        }
        (weight_sum, underlap_term)
    }

    /// Q_A + Q_B the valve delivers at spool position `spool_m` by the law the inverse uses (the
    /// forward of [`Self::spool_for_flow_sum`] with the open ports judged at `spool_m`); `None`
    /// where the inverse reports a flow-saturated valve.
    pub fn flow_sum_for_spool(&self, spool_m: f64, p_a_pa: f64, p_b_pa: f64) -> Option<f64> {
        let (weight_sum, underlap_term) = self.port_weights(p_a_pa, p_b_pa, spool_m);
        (weight_sum >= 1.0)
            .then_some(self.orifice_coefficient * (spool_m * weight_sum - underlap_term))
    }

    /// Spool position that delivers `flow_sum` = Q_A + Q_B at chamber pressures `p_a`, `p_b`, with the
    /// open ports judged at `previous_spool_m` (eqs. 18–19, consistent form; see the module doc).
    pub fn spool_for_flow_sum(
        &self,
        flow_sum_m3_s: f64,
        p_a_pa: f64,
        p_b_pa: f64,
        previous_spool_m: f64,
    ) -> ValveInverse {
        let (weight_sum, underlap_term) = self.port_weights(p_a_pa, p_b_pa, previous_spool_m);
        let stroke = self.valve_gain_m_per_v * self.u_max_v;
        // no usable pressure drop across the open ports (≤ 1 Pa^½ summed): flow-saturated valve
        if weight_sum < 1.0 {
            let dir = if flow_sum_m3_s >= 0.0 { 1.0 } else { -1.0 };
            return ValveInverse {
                spool_position_m: dir * stroke,
                saturation: dir,
            };
        }
        let x = (flow_sum_m3_s / self.orifice_coefficient + underlap_term) / weight_sum;
        if x > stroke {
            ValveInverse {
                spool_position_m: stroke,
                saturation: 1.0,
            }
        } else if x < -stroke {
            ValveInverse {
                spool_position_m: -stroke,
                saturation: -1.0,
            }
        } else {
            ValveInverse {
                spool_position_m: x,
                saturation: 0.0,
            }
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ParamDoc)]
#[serde(deny_unknown_fields, default)]
pub struct MbParams {
    /// PI of Fig. 4 on the pressure difference ΔP, giving the ΔṖ demand
    #[param(
        leaf("p", unit = "1/s", min = 0.0, max = 10000.0),
        leaf("i", unit = "1/s²", min = 0.0, max = 1000000.0),
        leaf("d", min = 0.0, max = 1.0),
        leaf("u_clamp_max", unit = "Pa/s"),
        leaf("u_clamp_min", unit = "Pa/s")
    )]
    pub pressure_pi: PidGains,
    /// weight of the reference rate ΔṖ_r added to the PI's ΔṖ demand (0 = the paper, 1 = all of it)
    #[param(min = 0.0, max = 1.0)]
    pub reference_rate_feedforward: f64,
    /// time constant of the first-order filter on the velocity in the 2·V_r·q̇ term
    #[param(unit = "s")]
    pub velocity_filter_time_constant_s: f64,
    /// the controller's own plant model (eqs. 17–19)
    pub model: MbModel,
}

impl Default for MbParams {
    fn default() -> Self {
        Self {
            pressure_pi: PidGains {
                p: 40.0,
                i: 300.0,
                u_clamp_max: 2.0e9,
                u_clamp_min: -2.0e9,
                ..PidGains::default()
            },
            reference_rate_feedforward: 0.0,
            velocity_filter_time_constant_s: 5.0e-3,
            model: MbModel::default(),
        }
    }
}

impl MbParams {
    pub fn validate(&self, group: &str) -> Result<(), GainError> {
        self.pressure_pi.validate(&format!("{group}.pressure_pi"))?;
        self.model.validate(&format!("{group}.model"))?;
        let ff = self.reference_rate_feedforward;
        if !(ff.is_finite() && (0.0..=2.0).contains(&ff)) {
            return Err(GainError {
                field: format!("{group}.reference_rate_feedforward"),
                reason: format!("must be in [0, 2], got {ff}"),
            });
        }
        let tau = self.velocity_filter_time_constant_s;
        if !(tau.is_finite() && tau >= 0.0) {
            return Err(GainError {
                field: format!("{group}.velocity_filter_time_constant_s"),
                reason: format!("must be finite and ≥ 0, got {tau}"),
            });
        }
        Ok(())
    }
}

/// The MB torque loop: ΔP_r = T_r/V_r, PI → ΔṖ demand, inverse model → valve command.
#[derive(Debug, Clone)]
pub struct MbTorqueController {
    params: MbParams,
    pi: Pid,
    velocity: VelocityFilter,
    previous_spool_m: f64,
    /// bumpless transfer: the valve command the next update must give, V
    output_preset_v: Option<f64>,
}

impl MbTorqueController {
    pub fn new(params: MbParams, period_s: f64) -> Result<Self, GainError> {
        Ok(Self {
            pi: Pid::new(params.pressure_pi.clone(), period_s)?,
            velocity: VelocityFilter::new(params.velocity_filter_time_constant_s, period_s),
            previous_spool_m: 0.0,
            output_preset_v: None,
            params,
        })
    }

    pub fn params(&self) -> &MbParams {
        &self.params
    }

    /// Invalid PI gains are refused and change nothing.
    pub fn set_params(&mut self, params: MbParams) -> Result<(), GainError> {
        self.pi.set_gains(params.pressure_pi.clone())?;
        self.velocity
            .set_time_constant(params.velocity_filter_time_constant_s);
        self.params = params;
        Ok(())
    }

    pub fn reset(&mut self) {
        self.pi.reset();
        self.velocity.reset();
        self.previous_spool_m = 0.0;
        self.output_preset_v = None;
    }

    /// Bumpless transfer: the next [`Self::update`] presets the PI's integrator so that the valve
    /// command equals `u_v` (the ΔṖ demand that the inverse model turns into this spool position at
    /// the state of that sample). Cleared by [`Self::reset`].
    pub fn preset_output(&mut self, u_v: f64) {
        self.output_preset_v = u_v.is_finite().then_some(u_v);
    }

    /// One sample. `torque_reference_rate_nm_s` is only used with `reference_rate_feedforward > 0`.
    /// Returns the valve command (V) and the loop state in pressure units (Pa, Pa/s).
    pub fn update(
        &mut self,
        torque_reference_nm: f64,
        torque_reference_rate_nm_s: f64,
        fb: &JointFeedback,
    ) -> (f64, LoopState) {
        let m = &self.params.model;
        let vr = m.displacement_m3_per_rad;
        let dp_ref = torque_reference_nm / vr;
        let dp = fb.chamber_pressure_a_pa - fb.chamber_pressure_b_pa;
        let ff = self.params.reference_rate_feedforward * torque_reference_rate_nm_s / vr;
        let qd = self.velocity.update(fb.qd_act_rad_s);
        if let Some(u) = self.output_preset_v.take() {
            let spool = u.clamp(-m.u_max_v, m.u_max_v) * m.valve_gain_m_per_v;
            let (pa, pb) = (fb.chamber_pressure_a_pa, fb.chamber_pressure_b_pa);
            if let Some(flow) = m.flow_sum_for_spool(spool, pa, pb) {
                self.previous_spool_m = spool;
                self.pi
                    .preset_output(m.delta_p_rate_for_flow_sum(flow, dp, fb.q_act_rad, qd));
            }
        }
        let terms = self.pi.update(dp_ref, dp, ff);
        let flow = m.required_flow_sum_m3_s(terms.output, dp, fb.q_act_rad, qd);
        let inverse = m.spool_for_flow_sum(
            flow,
            fb.chamber_pressure_a_pa,
            fb.chamber_pressure_b_pa,
            self.previous_spool_m,
        );
        if inverse.saturation != 0.0 {
            self.pi.hold_integrator_against(inverse.saturation);
        }
        self.previous_spool_m = inverse.spool_position_m;
        let u = (inverse.spool_position_m / m.valve_gain_m_per_v).clamp(-m.u_max_v, m.u_max_v);
        let mut state = LoopState::from_terms(dp_ref, dp, &terms);
        state.output = u;
        state.saturated = terms.saturated || inverse.saturation != 0.0;
        // a flow-limited valve decides the direction (ΔṖ > 0, i.e. more torque, needs Q_A + Q_B > 0);
        // otherwise the clamp of the ΔṖ demand
        if inverse.saturation != 0.0 {
            state.saturation_direction = inverse.saturation;
        }
        (u, state)
    }
}
