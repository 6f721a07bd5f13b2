//! What the controllers read and what they report.

use crate::pid::PidTerms;

/// Sensor values as the plant (or the hardware driver) publishes them, SI units.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct JointFeedback {
    pub q_act_rad: f64,
    pub qd_act_rad_s: f64,
    pub q_load_rad: f64,
    pub qd_load_rad_s: f64,
    pub chamber_pressure_a_pa: f64,
    pub chamber_pressure_b_pa: f64,
    /// k·(q_act − q_load) from the encoders (SEHA); 0 for rigid mechanics
    pub torque_spring_nm: f64,
}

/// One loop's state at one sample, for recording (mirrors `control_msgs/JointControllerState`).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LoopState {
    pub reference: f64,
    pub feedback: f64,
    pub error: f64,
    pub p_term: f64,
    pub i_term: f64,
    pub d_term: f64,
    pub feedforward: f64,
    /// what the loop sends on (valve command V, or torque reference N·m)
    pub output: f64,
    pub saturated: bool,
    /// Which way the loop is saturated: +1 when it could not deliver more positive output (for a
    /// torque loop: more positive torque; its valve command or its ΔṖ demand at the upper limit, or
    /// the MB inverse flow-limited), −1 the other way, 0 when not saturated. Read by the outer loop
    /// for anti-windup across the cascade (decision 0013).
    pub saturation_direction: f64,
}

impl LoopState {
    pub fn from_terms(reference: f64, feedback: f64, t: &PidTerms) -> Self {
        Self {
            reference,
            feedback,
            error: t.error,
            p_term: t.p_term,
            i_term: t.i_term,
            d_term: t.d_term,
            feedforward: t.feedforward,
            output: t.output,
            saturated: t.saturated,
            saturation_direction: t.saturation_direction(),
        }
    }
}
