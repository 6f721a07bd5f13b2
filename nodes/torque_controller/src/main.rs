//! `torque_controller`: the SEHA torque PI or the model-based controller (eqs. 17–19) as a ROS 2 node.
//!
//! ```text
//! torque_controller --ros-args --params-file params/torque_controller.yaml [-r __ns:=/elbow] [-p mode:=seha_pi]
//! ```
//!
//! Takes `joint_states`, `chamber_a/pressure`, `chamber_b/pressure` and `torque_reference`; publishes
//! `valve_command` stamped with the state it answers, and its loop state on `~/state`
//! (`limbact_interfaces/TorqueControllerState`). Gains and the MB model are live parameters (`ros2 param set`
//! takes effect at the next sample; a mode switch resets the integrators). In lockstep it acts on a
//! period only when every input carries that period's stamp; in realtime on each `joint_states` with
//! the latest reference.

use limbact_control::{JointFeedback, TorqueController, TorqueControllerParams};
use limbact_msgs::builtin_interfaces::Time;
use limbact_msgs::limbact_interfaces::{TorqueControllerState, TorqueReference, ValveCommand};
use limbact_msgs::sensor_msgs::{FluidPressure, JointState};
use limbact_msgs::std_msgs::Bool;
use limbact_msgs::std_msgs::Header;
use limbact_node::convert::{self, JointNames};
use limbact_node::inbox::Inbox;
use limbact_node::spec::{spec_for, values_as, FieldMeta};
use limbact_node::stamps::ns_from_time;
use limbact_node::{time_mode_spec, topics, TimeMode};
use limbact_ros::diagnostics::{Level, Status};
use limbact_ros::qos::TopicQos;
use limbact_ros::spec::{ParamSpec, ParamSpecSet};
use limbact_ros::RosNode;
use limbact_safety::{GateDecision, GateParams, GateState, HoldBehaviour, ReferenceGate};
use std::process::ExitCode;
use std::time::{Duration, Instant};

fn gate_defaults() -> GateParams {
    GateParams {
        rearm_window: 5.0,
        ..GateParams::default()
    }
}

fn spec() -> Result<ParamSpecSet, String> {
    let set = spec_for(
        &TorqueControllerParams::default(),
        vec![
            time_mode_spec(),
            limbact_node::realtime::thread_priority_spec(),
            ParamSpec::string("joint_prefix", "elbow_")
                .read_only()
                .describe("expected joint names: <prefix>actuator, <prefix>load"),
        ]
        .into_iter()
        .chain(limbact_node::spec::group_specs(
            "safety",
            &gate_defaults(),
            &FieldMeta::default().leaf("rearm_window", FieldMeta::default().with_unit("N·m")),
        )?)
        .collect(),
        |p: &TorqueControllerParams| p.validate().map_err(|e| e.to_string()),
    )?;
    Ok(set.rule("safety parameters consistent", |v| {
        v.deserialize_group::<GateParams>("safety")?
            .validate()
            .map_err(|e| e.to_string())
    }))
}

fn main() -> ExitCode {
    match run() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("torque_controller: {e}");
            ExitCode::FAILURE
        }
    }
}

/// Inbox slots.
const JOINTS: usize = 0;
const PRESSURE_A: usize = 1;
const PRESSURE_B: usize = 2;
const REFERENCE: usize = 3;

#[derive(Debug, Clone)]
enum Input {
    Joints(JointFeedback),
    Pressure(f64),
    Reference { torque_nm: f64, rate_nm_s: f64 },
}

/// The mode's parameter spelling (its serde name).
/// The mode's parameter spelling (a constant table, not a serialisation per call).
fn mode_name(c: &TorqueController) -> &'static str {
    convert::torque_mode_name(c.mode())
}

fn run() -> Result<(), String> {
    let (mut node, own) =
        RosNode::from_command_line("torque_controller", "/", spec()?).map_err(|e| e.to_string())?;
    if let Some(a) = own.first() {
        return Err(format!(
            "unknown argument '{a}' (torque_controller takes only ROS arguments after --ros-args)"
        ));
    }
    let params = node.params().clone();
    let time_mode: TimeMode = params.str("time_mode")?.parse()?;
    let scheduling =
        limbact_node::realtime::schedule_node(time_mode, params.i64("thread_priority")?, |m| {
            node.logger().warn(m)
        });
    let names = JointNames::with_prefix(&params.str("joint_prefix")?);
    let mut controller = TorqueController::new(values_as(
        &params.values(),
        &TorqueControllerParams::default(),
    )?)
    .map_err(|e| e.to_string())?;

    let input_qos = time_mode.control_input_qos();
    let stream_qos = time_mode.stream_publisher_qos();
    let e = |e: limbact_ros::NodeError| e.to_string();
    let joints = node
        .subscription::<JointState>(topics::JOINT_STATES, input_qos)
        .map_err(e)?;
    let pressure_a = node
        .subscription::<FluidPressure>(topics::CHAMBER_A_PRESSURE, input_qos)
        .map_err(e)?;
    let pressure_b = node
        .subscription::<FluidPressure>(topics::CHAMBER_B_PRESSURE, input_qos)
        .map_err(e)?;
    let references = node
        .subscription::<TorqueReference>(topics::TORQUE_REFERENCE, input_qos)
        .map_err(e)?;
    let estop = node
        .subscription::<Bool>(topics::ESTOP, TopicQos::Latched)
        .map_err(e)?;
    let mut gate = ReferenceGate::new(
        params.values().deserialize_group::<GateParams>("safety")?,
        HoldBehaviour::RampToZero,
    );
    let command = node
        .publisher::<ValveCommand>(topics::VALVE_COMMAND, stream_qos)
        .map_err(e)?;
    let state = node
        .publisher::<TorqueControllerState>(topics::CONTROLLER_STATE, stream_qos)
        .map_err(e)?;
    let (_reset_server, resets) = limbact_node::reset::serve_reset(&mut node)?;
    let changes = params.subscribe();
    let diagnostics = node.diagnostics().map_err(e)?;
    let logger = node.logger().clone();
    logger.info(&format!(
        "{} running, {:?}, mode {}",
        node.fully_qualified_name(),
        time_mode,
        mode_name(&controller)
    ));

    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_time()
        .build()
        .map_err(|e| format!("tokio runtime: {e}"))?;
    runtime.block_on(async move {
        let mut inbox: Inbox<Input> = Inbox::new(4);
        let mut last_answer: Option<(Time, ValveCommand)> = None;
        let mut dropped: u64 = 0;
        let mut samples: u64 = 0;
        let mut last_error = String::new();
        let mut hold_reason = String::from("not armed yet");
        let mut last_diagnostics = Instant::now();
        loop {
            let mut fresh_joints = false;
            tokio::select! {
                r = joints.async_take() => match r.map_err(|e| format!("{e:?}")).and_then(|(m, _)| convert::joint_feedback(&m, &names).map_err(String::from).map(|fb| (m.header.stamp, fb))) {
                    Ok((stamp, fb)) => { inbox.put(JOINTS, stamp, Input::Joints(fb)); fresh_joints = true; }
                    Err(err) => { dropped += 1; last_error = format!("joint_states: {err}"); }
                },
                r = pressure_a.async_take() => match r.map_err(|e| format!("{e:?}")).and_then(|(m, _)| convert::pressure_pa(&m, "chamber_a/pressure").map_err(String::from).map(|p| (m.header.stamp, p))) {
                    Ok((stamp, p)) => inbox.put(PRESSURE_A, stamp, Input::Pressure(p)),
                    Err(err) => { dropped += 1; last_error = err; }
                },
                r = pressure_b.async_take() => match r.map_err(|e| format!("{e:?}")).and_then(|(m, _)| convert::pressure_pa(&m, "chamber_b/pressure").map_err(String::from).map(|p| (m.header.stamp, p))) {
                    Ok((stamp, p)) => inbox.put(PRESSURE_B, stamp, Input::Pressure(p)),
                    Err(err) => { dropped += 1; last_error = err; }
                },
                r = references.async_take() => match r {
                    Ok((m, _)) if m.torque_nm.is_finite() && m.torque_rate_nm_s.is_finite() => inbox.put(REFERENCE, m.header.stamp, Input::Reference { torque_nm: m.torque_nm, rate_nm_s: m.torque_rate_nm_s }),
                    Ok((m, _)) => { dropped += 1; last_error = format!("torque_reference {} N·m / {} N·m/s dropped", m.torque_nm, m.torque_rate_nm_s); }
                    Err(err) => { dropped += 1; last_error = format!("torque_reference: {err:?}"); }
                },
                r = estop.async_take() => match r {
                    Ok((b, _)) => {
                        gate.set_estop(b.data);
                        if b.data { controller.reset(); logger.error("e-stop pressed: safe output until released, reset and a fresh reference"); }
                    }
                    Err(err) => { dropped += 1; last_error = format!("estop: {err:?}"); }
                },
                _ = tokio::time::sleep(Duration::from_millis(200)) => {}
            }

            // parameter changes and resets that arrived before this message act on it
            while let Ok(change) = changes.try_recv() {
                match change.values.deserialize_group::<GateParams>("safety") {
                    Ok(g) => gate.set_params(g),
                    Err(err) => logger.error(&format!("accepted safety parameters could not be applied: {err}")),
                }
                match values_as::<TorqueControllerParams>(&change.values, &TorqueControllerParams::default()).map_err(|e| e.to_string()).and_then(|p| controller.set_params(p).map_err(|e| e.to_string())) {
                    Ok(()) => logger.info(&format!("parameters changed: {} (mode {})", change.changed.join(", "), mode_name(&controller))),
                    Err(err) => logger.error(&format!("accepted parameters could not be applied: {err}")),
                }
            }
            while let Ok(request) = resets.try_recv() {
                controller.reset();
                let now = inbox.get(JOINTS).and_then(|(t, _)| ns_from_time(t)).unwrap_or(0);
                gate.reset(now);
                inbox.clear();
                last_answer = None;
                request.done(true, "integrators and filters cleared; waiting for a fresh reference near the measured torque");
            }
            // which period to act on
            let ready = match time_mode {
                TimeMode::Lockstep => inbox.common_stamp(),
                // from the first reference after start or reset on, every state is answered, with
                // its hold or safe output when the reference is late (decision 0010)
                TimeMode::Realtime => if fresh_joints && inbox.complete() { inbox.get(JOINTS).map(|(t, _)| *t) } else { None },
            };
            if let Some(stamp) = ready {
                match &last_answer {
                    // the plant re-published a period already answered: answer the same again
                    Some((t, cmd)) if *t == stamp => {
                        if let Err(err) = command.publish(cmd.clone()) { last_error = format!("valve_command: {err:?}"); }
                    }
                    _ => {
                        let (Some((_, Input::Joints(mut fb))), Some((_, Input::Pressure(pa))), Some((_, Input::Pressure(pb)))) =
                            (inbox.get(JOINTS).cloned(), inbox.get(PRESSURE_A).cloned(), inbox.get(PRESSURE_B).cloned())
                        else {
                            continue;
                        };
                        let reference = match inbox.get(REFERENCE) {
                            Some((t, Input::Reference { torque_nm, rate_nm_s })) => Some((*t, *torque_nm, *rate_nm_s)),
                            _ => None,
                        };
                        let (torque_nm, rate_nm_s) = reference.map_or((0.0, 0.0), |(_, r, d)| (r, d));
                        fb.chamber_pressure_a_pa = pa;
                        fb.chamber_pressure_b_pa = pb;
                        let decision = match (ns_from_time(&stamp), reference.map(|(t, _, _)| ns_from_time(&t))) {
                            (Some(state_ns), None) => gate.decide(state_ns, None, fb.torque_spring_nm),
                            (Some(state_ns), Some(Some(reference_ns))) => gate.decide(state_ns, Some((reference_ns, torque_nm)), fb.torque_spring_nm),
                            _ => GateDecision::Safe(format!("invalid stamp {stamp:?} / {:?}", reference.map(|r| r.0))),
                        };
                        let (u, loop_state) = match decision {
                            GateDecision::Follow => controller.update(torque_nm, rate_nm_s, &fb),
                            // Stop 2: keep controlling, to the held (ramping) reference
                            GateDecision::Hold { reference, rate, reason } => {
                                hold_reason = reason;
                                controller.update(reference, rate, &fb)
                            }
                            GateDecision::Safe(reason) => {
                                // the safe output: 0 V, integrators cleared
                                controller.reset();
                                hold_reason = reason;
                                (0.0, convert::torque_hold_loop_state(&controller, torque_nm, &fb))
                            }
                        };
                        let cmd = ValveCommand { header: Header::new(stamp, ""), u_v: u };
                        if let Err(err) = command.publish(cmd.clone()) { last_error = format!("valve_command: {err:?}"); }
                        if let Err(err) = state.publish(convert::torque_controller_state(&controller, &loop_state, stamp)) { last_error = format!("state: {err:?}"); }
                        last_answer = Some((stamp, cmd));
                        samples += 1;
                    }
                }
            }

            if last_diagnostics.elapsed() >= Duration::from_secs(1) {
                last_diagnostics = Instant::now();
                let (level, message) = if !gate.armed() {
                    (Level::Warn, format!("safe output: {hold_reason}"))
                } else if let GateState::Holding { .. } = gate.state() {
                    (Level::Warn, format!("controlled hold (Stop 2), torque reference ramping to zero: {hold_reason}"))
                } else if dropped > 0 {
                    (Level::Warn, format!("mode {}, {dropped} dropped messages", mode_name(&controller)))
                } else {
                    (Level::Ok, format!("mode {}, following", mode_name(&controller)))
                };
                let status = Status::new(level, "loop", message)
                    .value("armed", gate.armed())
                    .value("holding", matches!(gate.state(), GateState::Holding { .. }))
                    .value("holds", gate.holds())
                    .value("last_fault", &hold_reason)
                    .value("samples", samples)
                    .value("dropped_messages", dropped)
                    .value("last_error", &last_error)
                    .value("scheduling", scheduling.describe());
                if let Err(err) = diagnostics.publish([status]) {
                    logger.warn(&format!("cannot publish /diagnostics: {err}"));
                }
            }
        }
    })
}
