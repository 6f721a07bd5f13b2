//! What the plant puts out each step: its true state, read by the sensors ([`crate::sensors`]) and
//! recorded; made by [`crate::plant::Plant`].

/// True (not quantised) plant signals at one instant, SI units, pressures gauge.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PlantOutputs {
    pub time_s: f64,
    /// the valve command being applied (after clamping to ±u_max)
    pub u_v: f64,
    pub spool_position_m: f64,
    pub spool_velocity_m_s: f64,
    /// Q_A into line A and Q_B out of line B at the valve's ports (eqs. 1–2, the valve law's
    /// signs); they reach the chambers one hose delay L/c later
    pub valve_flow_a_m3_s: f64,
    pub valve_flow_b_m3_s: f64,
    /// first hose node of each line
    pub port_pressure_a_pa: f64,
    pub port_pressure_b_pa: f64,
    pub chamber_pressure_a_pa: f64,
    pub chamber_pressure_b_pa: f64,
    pub supply_pressure_pa: f64,
    pub q_act_rad: f64,
    pub qd_act_rad_s: f64,
    pub q_load_rad: f64,
    pub qd_load_rad_s: f64,
    /// V_r·(P_A − P_B) (eq. 11)
    pub torque_act_nm: f64,
    /// k·(q_act − q_load) (eq. 14); 0 for rigid mechanics
    pub torque_spring_nm: f64,
    /// lowest pressure anywhere in the hydraulic circuit (below tank pressure means cavitation, which
    /// this model does not represent)
    pub min_pressure_pa: f64,
    /// `min_pressure_pa` is below the tank pressure P_T: the oil there would cavitate or release
    /// air, which this model does not represent, so its pressures are no longer physical
    pub cavitation: bool,
    pub actuator_stuck: bool,
    pub load_stuck: bool,
}
