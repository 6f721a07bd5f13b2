//! CSV of every signal of a run: one row per controller period, SI units, header names with units.

use crate::closed_loop::{judged_output, RunRecord};
use std::io::Write;

pub const CSV_COLUMNS: &[&str] = &[
    "t_s",
    "reference",
    "reference_rate",
    "output",
    "torque_reference_nm",
    "u_v",
    "spool_position_m",
    "valve_flow_a_m3_s",
    "valve_flow_b_m3_s",
    "port_pressure_a_pa",
    "port_pressure_b_pa",
    "chamber_pressure_a_pa",
    "chamber_pressure_b_pa",
    "q_act_rad",
    "qd_act_rad_s",
    "q_load_rad",
    "qd_load_rad_s",
    "torque_act_nm",
    "torque_spring_nm",
    "min_pressure_pa",
    "meas_q_act_rad",
    "meas_q_load_rad",
    "meas_chamber_pressure_a_pa",
    "meas_chamber_pressure_b_pa",
    "meas_torque_spring_nm",
    "torque_loop_error",
    "torque_loop_p",
    "torque_loop_i",
    "torque_loop_ff",
    "torque_loop_saturated",
    "position_loop_error",
    "position_loop_p",
    "position_loop_i",
    "position_loop_d",
    "position_loop_saturated",
];

/// Writes the run as CSV (`reference`/`output` are in N·m for torque runs and rad for steps).
pub fn write_csv(run: &RunRecord, out: &mut impl Write) -> std::io::Result<()> {
    writeln!(out, "{}", CSV_COLUMNS.join(","))?;
    for s in &run.samples {
        let t = &s.truth;
        let m = &s.measured;
        let tl = &s.torque_loop;
        let pl = s.position_loop.unwrap_or_default();
        let row: [f64; 35] = [
            s.time_s,
            s.reference,
            s.reference_rate,
            judged_output(&run.spec, s),
            s.torque_reference_nm,
            s.u_v,
            t.spool_position_m,
            t.valve_flow_a_m3_s,
            t.valve_flow_b_m3_s,
            t.port_pressure_a_pa,
            t.port_pressure_b_pa,
            t.chamber_pressure_a_pa,
            t.chamber_pressure_b_pa,
            t.q_act_rad,
            t.qd_act_rad_s,
            t.q_load_rad,
            t.qd_load_rad_s,
            t.torque_act_nm,
            t.torque_spring_nm,
            t.min_pressure_pa,
            m.q_act_rad,
            m.q_load_rad,
            m.chamber_pressure_a_pa,
            m.chamber_pressure_b_pa,
            m.torque_spring_nm,
            tl.error,
            tl.p_term,
            tl.i_term,
            tl.feedforward,
            tl.saturated as u8 as f64,
            pl.error,
            pl.p_term,
            pl.i_term,
            pl.d_term,
            pl.saturated as u8 as f64,
        ];
        let cells: Vec<String> = row.iter().map(|v| format!("{v}")).collect();
        writeln!(out, "{}", cells.join(","))?;
    }
    Ok(())
}
