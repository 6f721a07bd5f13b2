//! One recorded run of the node graph: every topic, one message per controller period (the first
//! copy of each stamp; re-publications of a period are not new samples), its checks, CSV and bag.

use crate::bag::TopicMessages;
use limbact_control::LoopState;
use limbact_experiments::{judged_output, ExperimentSpec, Sample};
use limbact_hydraulics::{Measurement, PlantOutputs};
use limbact_msgs::limbact_interfaces::{
    HydraulicState, PositionControllerState, PositionReference, TorqueControllerState,
    TorqueReference, ValveCommand,
};
use limbact_msgs::rosgraph_msgs::Clock;
use limbact_msgs::sensor_msgs::{FluidPressure, JointState};
use limbact_msgs::RosMessage;
use serde::Serialize;
use std::collections::BTreeMap;
use std::io::Write;

/// Messages of one topic by stamp (ns).
#[derive(Debug, Clone)]
pub struct Topic<M> {
    /// resolved ROS name, e.g. `/elbow/joint_states`
    pub name: String,
    pub by_stamp: BTreeMap<u64, M>,
}

impl<M: RosMessage + Serialize> Topic<M> {
    pub fn new(name: impl Into<String>) -> Self {
        Self {
            name: name.into(),
            by_stamp: BTreeMap::new(),
        }
    }
    /// Keeps the first message of each stamp; returns whether it was new.
    pub fn insert(&mut self, stamp_ns: u64, m: M) -> bool {
        if self.by_stamp.contains_key(&stamp_ns) {
            return false;
        }
        self.by_stamp.insert(stamp_ns, m);
        true
    }
    fn count_in(&self, stamps: &[u64]) -> usize {
        stamps
            .iter()
            .filter(|s| self.by_stamp.contains_key(s))
            .count()
    }
    fn messages(&self, stamps: &[u64]) -> Result<TopicMessages, String> {
        let mut messages = Vec::new();
        for s in stamps {
            if let Some(m) = self.by_stamp.get(s) {
                let bytes =
                    limbact_msgs::cdr::to_bytes(m).map_err(|e| format!("{}: {e}", self.name))?;
                messages.push((*s, bytes));
            }
        }
        Ok(TopicMessages {
            topic: self.name.clone(),
            ros_type: M::ROS_TYPE.to_string(),
            messages,
        })
    }
}

/// Everything recorded for one run.
#[derive(Debug, Clone)]
pub struct RunRecording {
    pub spec: ExperimentSpec,
    /// stamp (ns) of each controller period of the run, in order: k·T from the first in lockstep,
    /// the plant's `joint_states` stamps in realtime
    pub stamps: Vec<u64>,
    pub joint_states: Topic<JointState>,
    pub chamber_a: Topic<FluidPressure>,
    pub chamber_b: Topic<FluidPressure>,
    pub supply: Topic<FluidPressure>,
    pub hydraulic: Topic<HydraulicState>,
    pub valve: Topic<ValveCommand>,
    pub torque_reference: Topic<TorqueReference>,
    pub position_reference: Topic<PositionReference>,
    pub torque_state: Topic<TorqueControllerState>,
    pub position_state: Topic<PositionControllerState>,
    pub clock: Topic<Clock>,
}

/// Per-topic message counts of a run, for the log and the report.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct TopicCount {
    pub topic: String,
    pub count: usize,
}

impl RunRecording {
    /// An empty recording; `ns` is the graph's namespace (`/elbow`).
    pub fn new(spec: ExperimentSpec, ns: &str, stamps: Vec<u64>) -> Self {
        let ns = ns.trim_end_matches('/');
        let n = |t: &str| format!("{ns}/{t}");
        Self {
            spec,
            stamps,
            joint_states: Topic::new(n("joint_states")),
            chamber_a: Topic::new(n("chamber_a/pressure")),
            chamber_b: Topic::new(n("chamber_b/pressure")),
            supply: Topic::new(n("supply/pressure")),
            hydraulic: Topic::new(n("hydraulic_state")),
            valve: Topic::new(n("valve_command")),
            torque_reference: Topic::new(n("torque_reference")),
            position_reference: Topic::new(n("position_reference")),
            torque_state: Topic::new(n("torque_controller/state")),
            position_state: Topic::new(n("position_controller/state")),
            clock: Topic::new("/clock"),
        }
    }

    /// Stamps of the run's periods.
    pub fn stamps(&self) -> Vec<u64> {
        self.stamps.clone()
    }

    /// Number of controller periods.
    pub fn periods(&self) -> usize {
        self.stamps.len()
    }

    /// Message counts per topic over the run's periods.
    pub fn counts(&self) -> Vec<TopicCount> {
        let s = self.stamps();
        let c = |name: &str, n: usize| TopicCount {
            topic: name.to_string(),
            count: n,
        };
        vec![
            c(&self.joint_states.name, self.joint_states.count_in(&s)),
            c(&self.chamber_a.name, self.chamber_a.count_in(&s)),
            c(&self.chamber_b.name, self.chamber_b.count_in(&s)),
            c(&self.supply.name, self.supply.count_in(&s)),
            c(&self.hydraulic.name, self.hydraulic.count_in(&s)),
            c(&self.valve.name, self.valve.count_in(&s)),
            c(
                &self.torque_reference.name,
                self.torque_reference.count_in(&s),
            ),
            c(
                &self.position_reference.name,
                self.position_reference.count_in(&s),
            ),
            c(&self.torque_state.name, self.torque_state.count_in(&s)),
            c(&self.position_state.name, self.position_state.count_in(&s)),
            c(&self.clock.name, self.clock.count_in(&s)),
        ]
    }

    /// True when every period has what the metrics and the CSV need (plant state, command, reference).
    pub fn has_core_samples(&self) -> bool {
        let s = self.stamps();
        let n = s.len();
        let reference = match self.spec.loop_kind {
            limbact_experiments::LoopKind::Torque => self.torque_reference.count_in(&s),
            limbact_experiments::LoopKind::Position => self.position_reference.count_in(&s),
        };
        [
            self.joint_states.count_in(&s),
            self.hydraulic.count_in(&s),
            self.valve.count_in(&s),
            reference,
        ]
        .iter()
        .all(|c| *c == n)
    }

    /// Refuses a run that lost samples: every reliable topic that carried a message in this run must
    /// carry exactly one per controller period; plant state, valve command and reference are always
    /// required. `/clock` is best effort by ROS convention (rclcpp's ClockQoS), so a reliable reader
    /// cannot match it and a lost sample is possible: its count is recorded but not required.
    pub fn check_complete(&self) -> Result<(), String> {
        let n = self.periods();
        let mut problems = Vec::new();
        if !self.has_core_samples() {
            problems.push(
                "plant state, valve command or reference missing for some periods".to_string(),
            );
        }
        for c in self.counts() {
            if c.topic == self.clock.name {
                continue;
            }
            if c.count != 0 && c.count != n {
                problems.push(format!("{}: {} of {n} periods", c.topic, c.count));
            }
        }
        if problems.is_empty() {
            Ok(())
        } else {
            Err(format!(
                "{}: samples lost: {}",
                self.spec.id,
                problems.join("; ")
            ))
        }
    }

    /// The library's view of each period (for `judged_output` and the metrics). Fields the graph
    /// does not publish (true joint angles) are the encoder readings.
    pub fn samples(&self) -> Vec<Sample> {
        self.stamped_samples().into_iter().map(|(_, s)| s).collect()
    }

    /// [`Self::samples`] with the stamp of each period; periods missing a core topic are skipped.
    pub fn stamped_samples(&self) -> Vec<(u64, Sample)> {
        let first = self.stamps.first().copied().unwrap_or(0);
        self.stamps
            .iter()
            .filter_map(|s| {
                let js = self.joint_states.by_stamp.get(s)?;
                let h = self.hydraulic.by_stamp.get(s)?;
                let u = self.valve.by_stamp.get(s)?;
                let pos = |i: usize| js.position.get(i).copied().unwrap_or(f64::NAN);
                let vel = |i: usize| js.velocity.get(i).copied().unwrap_or(f64::NAN);
                let (reference, rate, torque_ref) = match self.spec.loop_kind {
                    limbact_experiments::LoopKind::Torque => {
                        let r = self.torque_reference.by_stamp.get(s)?;
                        (r.torque_nm, r.torque_rate_nm_s, r.torque_nm)
                    }
                    limbact_experiments::LoopKind::Position => {
                        let r = self.position_reference.by_stamp.get(s)?;
                        (
                            r.position_rad,
                            r.velocity_rad_s,
                            self.torque_reference
                                .by_stamp
                                .get(s)
                                .map_or(0.0, |t| t.torque_nm),
                        )
                    }
                };
                let time_s = (s - first) as f64 * 1e-9;
                let measured = Measurement {
                    time_s,
                    q_act_rad: pos(0),
                    q_load_rad: pos(1),
                    qd_act_rad_s: vel(0),
                    qd_load_rad_s: vel(1),
                    chamber_pressure_a_pa: self
                        .chamber_a
                        .by_stamp
                        .get(s)
                        .map_or(f64::NAN, |p| p.fluid_pressure),
                    chamber_pressure_b_pa: self
                        .chamber_b
                        .by_stamp
                        .get(s)
                        .map_or(f64::NAN, |p| p.fluid_pressure),
                    supply_pressure_pa: self
                        .supply
                        .by_stamp
                        .get(s)
                        .map_or(f64::NAN, |p| p.fluid_pressure),
                    torque_spring_nm: js.effort.get(1).copied().unwrap_or(f64::NAN),
                };
                let truth = PlantOutputs {
                    time_s,
                    u_v: h.valve_command_v,
                    spool_position_m: h.spool_position_m,
                    spool_velocity_m_s: h.spool_velocity_m_s,
                    // the message counts both port flows into their hose; the valve law (and
                    // the CSV, like limbact-sim's) counts Q_B out of line B (eq. 2)
                    valve_flow_a_m3_s: h.valve_port_flow_a_m3_s,
                    valve_flow_b_m3_s: -h.valve_port_flow_b_m3_s,
                    port_pressure_a_pa: h.valve_port_pressure_a_pa,
                    port_pressure_b_pa: h.valve_port_pressure_b_pa,
                    chamber_pressure_a_pa: h.chamber_pressure_a_pa,
                    chamber_pressure_b_pa: h.chamber_pressure_b_pa,
                    supply_pressure_pa: h.supply_pressure_pa,
                    q_act_rad: pos(0),
                    qd_act_rad_s: vel(0),
                    q_load_rad: pos(1),
                    qd_load_rad_s: vel(1),
                    torque_act_nm: h.actuator_torque_nm,
                    torque_spring_nm: h.spring_torque_nm,
                    min_pressure_pa: h.min_pressure_pa,
                    cavitation: h.cavitation,
                    ..Default::default()
                };
                Some((
                    *s,
                    Sample {
                        time_s,
                        reference,
                        reference_rate: rate,
                        torque_reference_nm: torque_ref,
                        u_v: u.u_v,
                        measured,
                        truth,
                        torque_loop: self
                            .torque_state
                            .by_stamp
                            .get(s)
                            .map(torque_loop_state)
                            .unwrap_or_default(),
                        position_loop: self.position_state.by_stamp.get(s).map(position_loop_state),
                    },
                ))
            })
            .collect()
    }

    /// (time from the run's start s, reference, judged output) per period.
    pub fn signals(&self) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        let samples = self.samples();
        (
            samples.iter().map(|s| s.time_s).collect(),
            samples.iter().map(|s| s.reference).collect(),
            samples
                .iter()
                .map(|s| judged_output(&self.spec, s))
                .collect(),
        )
    }

    /// Every topic as CDR bytes for the bag.
    pub fn topic_messages(&self) -> Result<Vec<TopicMessages>, String> {
        let s = self.stamps();
        Ok(vec![
            self.clock.messages(&s)?,
            self.joint_states.messages(&s)?,
            self.chamber_a.messages(&s)?,
            self.chamber_b.messages(&s)?,
            self.supply.messages(&s)?,
            self.hydraulic.messages(&s)?,
            self.torque_reference.messages(&s)?,
            self.position_reference.messages(&s)?,
            self.position_state.messages(&s)?,
            self.torque_state.messages(&s)?,
            self.valve.messages(&s)?,
        ])
    }

    /// One row per controller period; SI units in the column names.
    pub fn write_csv(&self, out: &mut impl Write) -> std::io::Result<()> {
        writeln!(out, "{}", CSV_COLUMNS.join(","))?;
        for (stamp, s) in self.stamped_samples() {
            let s = &s;
            let judged = judged_output(&self.spec, s);
            let tl = &s.torque_loop;
            let pl = s.position_loop.unwrap_or_default();
            let js = self.joint_states.by_stamp.get(&stamp);
            let effort = |i: usize| {
                js.and_then(|j| j.effort.get(i).copied())
                    .unwrap_or(f64::NAN)
            };
            let row = [
                s.time_s,
                s.reference,
                s.reference_rate,
                judged,
                s.torque_reference_nm,
                s.u_v,
                s.measured.q_act_rad,
                s.measured.q_load_rad,
                s.measured.qd_act_rad_s,
                s.measured.qd_load_rad_s,
                effort(0),
                effort(1),
                s.measured.chamber_pressure_a_pa,
                s.measured.chamber_pressure_b_pa,
                s.measured.supply_pressure_pa,
                s.truth.spool_position_m,
                s.truth.valve_flow_a_m3_s,
                s.truth.valve_flow_b_m3_s,
                s.truth.port_pressure_a_pa,
                s.truth.port_pressure_b_pa,
                s.truth.chamber_pressure_a_pa,
                s.truth.chamber_pressure_b_pa,
                s.truth.torque_act_nm,
                s.truth.torque_spring_nm,
                tl.error,
                tl.p_term,
                tl.i_term,
                tl.feedforward,
                tl.output,
                tl.saturated as u8 as f64,
                pl.error,
                pl.p_term,
                pl.i_term,
                pl.d_term,
                pl.output,
                pl.saturated as u8 as f64,
            ];
            let cells: Vec<String> = row.iter().map(|v| format!("{v}")).collect();
            writeln!(out, "{stamp},{}", cells.join(","))?;
        }
        Ok(())
    }
}

/// The loop state behind a `torque_controller/state` message, in the units of the mode (N·m and
/// V for `seha_pi`, Pa and Pa/s for the MB modes), as the in-process loop records it.
fn torque_loop_state(c: &TorqueControllerState) -> LoopState {
    let mb = c.mode != "seha_pi";
    let pick = |mb_value: f64, seha_value: f64| if mb { mb_value } else { seha_value };
    LoopState {
        reference: pick(c.pressure_difference_reference_pa, c.torque_reference_nm),
        feedback: pick(c.pressure_difference_feedback_pa, c.torque_feedback_nm),
        error: pick(c.pressure_difference_error_pa, c.torque_error_nm),
        p_term: pick(c.p_term_pa_s, c.p_term_v),
        i_term: pick(c.i_term_pa_s, c.i_term_v),
        d_term: 0.0,
        feedforward: pick(c.feedforward_pa_s, 0.0),
        output: c.valve_command_v,
        saturated: c.saturated,
        saturation_direction: c.saturation_direction,
    }
}

/// The loop state behind a `position_controller/state` message (terms and output in V for
/// `seha_pi`, N·m in the cascade modes).
fn position_loop_state(c: &PositionControllerState) -> LoopState {
    let valve = c.mode == "seha_pi";
    let pick = |valve_value: f64, torque_value: f64| if valve { valve_value } else { torque_value };
    LoopState {
        reference: c.position_reference_rad,
        feedback: c.position_feedback_rad,
        error: c.position_error_rad,
        p_term: pick(c.p_term_v, c.p_term_nm),
        i_term: pick(c.i_term_v, c.i_term_nm),
        d_term: pick(c.d_term_v, c.d_term_nm),
        feedforward: pick(0.0, c.feedforward_nm),
        output: pick(c.valve_command_v, c.torque_reference_nm),
        saturated: c.saturated,
        // not on the position stream: no loop outside reads the outer loop's direction (and the
        // CSV records only `saturated`)
        ..LoopState::default()
    }
}

/// CSV header: `stamp_ns` (the messages' header stamp), then SI signals. `reference` and `output`
/// are N·m in torque runs and rad in position runs; `output` is the judged signal of
/// experiments.md (spring torque for SEHA, V_r·ΔP for MB, q_load for steps).
/// `valve_flow_a_m3_s` / `valve_flow_b_m3_s` are the valve law's Q_A (into line A) and Q_B (out of
/// line B) at the valve's ports, as in `limbact-sim`'s CSV; `hydraulic_state` counts both into their
/// hose (`valve_port_flow_b_m3_s` = −Q_B).
pub const CSV_COLUMNS: &[&str] = &[
    "stamp_ns",
    "t_s",
    "reference",
    "reference_rate",
    "output",
    "torque_reference_nm",
    "u_v",
    "meas_q_act_rad",
    "meas_q_load_rad",
    "meas_qd_act_rad_s",
    "meas_qd_load_rad_s",
    "meas_effort_actuator_nm",
    "meas_effort_load_nm",
    "meas_chamber_pressure_a_pa",
    "meas_chamber_pressure_b_pa",
    "meas_supply_pressure_pa",
    "spool_position_m",
    "valve_flow_a_m3_s",
    "valve_flow_b_m3_s",
    "port_pressure_a_pa",
    "port_pressure_b_pa",
    "chamber_pressure_a_pa",
    "chamber_pressure_b_pa",
    "torque_act_nm",
    "torque_spring_nm",
    "torque_loop_error",
    "torque_loop_p",
    "torque_loop_i",
    "torque_loop_ff",
    "torque_loop_output",
    "torque_loop_saturated",
    "position_loop_error",
    "position_loop_p",
    "position_loop_i",
    "position_loop_d",
    "position_loop_output",
    "position_loop_saturated",
];

#[cfg(test)]
mod tests {
    use super::*;
    use limbact_experiments::MatrixConfig;
    use limbact_msgs::builtin_interfaces::Time;
    use limbact_msgs::std_msgs::Header;

    fn header(ns: u64) -> Header {
        Header::new(
            Time {
                sec: (ns / 1_000_000_000) as i32,
                nanosec: (ns % 1_000_000_000) as u32,
            },
            "",
        )
    }

    #[test]
    fn a_lost_sample_is_named_and_the_csv_has_one_row_per_period() {
        let spec = MatrixConfig::default().find("T-MB-5").unwrap();
        let stamps = vec![5_000_000, 6_000_000, 7_000_000];
        let mut rec = RunRecording::new(spec, "/elbow", stamps.clone());
        for s in &stamps {
            let js = JointState {
                header: header(*s),
                name: vec!["a".into(), "l".into()],
                position: vec![0.0, 0.001],
                velocity: vec![0.0, 0.0],
                effort: vec![1.0, 1.0],
            };
            assert!(rec.joint_states.insert(*s, js.clone()));
            assert!(
                !rec.joint_states.insert(*s, js),
                "a re-published period is not a new sample"
            );
            rec.hydraulic.insert(
                *s,
                HydraulicState {
                    header: header(*s),
                    actuator_torque_nm: 2.0,
                    ..Default::default()
                },
            );
            rec.torque_reference.insert(
                *s,
                TorqueReference {
                    header: header(*s),
                    torque_nm: 1.0,
                    torque_rate_nm_s: 0.0,
                },
            );
        }
        rec.valve.insert(
            5_000_000,
            ValveCommand {
                header: header(5_000_000),
                u_v: 0.5,
            },
        );
        let err = rec.check_complete().unwrap_err();
        assert!(err.contains("/elbow/valve_command: 1 of 3"), "{err}");
        for s in &stamps[1..] {
            rec.valve.insert(
                *s,
                ValveCommand {
                    header: header(*s),
                    u_v: 0.5,
                },
            );
        }
        rec.check_complete().unwrap();
        let (t, r, y) = rec.signals();
        assert_eq!(t, [0.0, 0.001, 0.002]);
        assert_eq!(r, [1.0; 3]);
        assert_eq!(y, [2.0; 3], "MB judges V_r·ΔP");
        let mut csv = Vec::new();
        rec.write_csv(&mut csv).unwrap();
        let text = String::from_utf8(csv).unwrap();
        assert_eq!(text.lines().count(), 4);
        assert!(text.lines().nth(1).unwrap().starts_with("5000000,0,1,"));
        let topics = rec.topic_messages().unwrap();
        let valve = topics
            .iter()
            .find(|t| t.topic == "/elbow/valve_command")
            .unwrap();
        assert_eq!(valve.ros_type, "limbact_interfaces/msg/ValveCommand");
        assert_eq!(valve.messages.len(), 3);
        assert_eq!(&valve.messages[0].1[..4], &[0, 1, 0, 0]);
    }
}
