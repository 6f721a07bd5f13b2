//! `position_controller`: position control of q_load as a ROS 2 node.
//!
//! ```text
//! position_controller --ros-args --params-file params/position_controller.yaml [-r __ns:=/elbow] [-p mode:=seha_pi]
//! ```
//!
//! Takes `joint_states` and `position_reference`; publishes `torque_reference` (cascade modes, into
//! the torque controller) or, for the paper's direct SEHA PI (`mode: seha_pi`), `valve_command`,
//! stamped with the state it answers, and its loop state on `~/state`. Gains are live parameters.
//! Reads `torque_controller/state` for the torque loop's saturation (anti-windup across the
//! cascade, decision 0013).

use limbact_control::{
    InnerLoopReports, JointFeedback, PositionCommand, PositionController, PositionControllerParams,
};
use limbact_msgs::builtin_interfaces::Time;
use limbact_msgs::limbact_interfaces::{
    PositionControllerState, PositionReference, TorqueControllerState, TorqueReference,
    ValveCommand,
};
use limbact_msgs::sensor_msgs::JointState;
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
        rearm_window: 0.02,
        ..GateParams::default()
    }
}

fn spec() -> Result<ParamSpecSet, String> {
    let set = spec_for(
        &PositionControllerParams::default(),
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
            &FieldMeta::default().leaf("rearm_window", FieldMeta::default().with_unit("rad")),
        )?)
        .collect(),
        |p: &PositionControllerParams| p.validate().map_err(|e| e.to_string()),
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
            eprintln!("position_controller: {e}");
            ExitCode::FAILURE
        }
    }
}

const JOINTS: usize = 0;
const REFERENCE: usize = 1;

#[derive(Debug, Clone)]
enum Input {
    Joints(JointFeedback),
    Reference(f64),
}

/// What was sent for a period, re-sent if the plant re-publishes that period.
#[derive(Clone)]
enum Sent {
    Valve(ValveCommand),
    Torque(TorqueReference),
}

/// The mode's parameter spelling (a constant table, not a serialisation per call).
fn mode_name(c: &PositionController) -> &'static str {
    convert::position_mode_name(c.mode())
}

fn run() -> Result<(), String> {
    let (mut node, own) = RosNode::from_command_line("position_controller", "/", spec()?)
        .map_err(|e| e.to_string())?;
    if let Some(a) = own.first() {
        return Err(format!("unknown argument '{a}' (position_controller takes only ROS arguments after --ros-args)"));
    }
    let params = node.params().clone();
    let time_mode: TimeMode = params.str("time_mode")?.parse()?;
    let scheduling =
        limbact_node::realtime::schedule_node(time_mode, params.i64("thread_priority")?, |m| {
            node.logger().warn(m)
        });
    let names = JointNames::with_prefix(&params.str("joint_prefix")?);
    let mut controller = PositionController::new(values_as(
        &params.values(),
        &PositionControllerParams::default(),
    )?)
    .map_err(|e| e.to_string())?;

    let input_qos = time_mode.control_input_qos();
    let stream_qos = time_mode.stream_publisher_qos();
    let e = |e: limbact_ros::NodeError| e.to_string();
    let joints = node
        .subscription::<JointState>(topics::JOINT_STATES, input_qos)
        .map_err(e)?;
    let references = node
        .subscription::<PositionReference>(topics::POSITION_REFERENCE, input_qos)
        .map_err(e)?;
    let torque_out = node
        .publisher::<TorqueReference>(topics::TORQUE_REFERENCE, stream_qos)
        .map_err(e)?;
    let estop = node
        .subscription::<Bool>(topics::ESTOP, TopicQos::Latched)
        .map_err(e)?;
    // the torque loop's answers: its saturation holds the position integrator (decision 0013)
    let inner_states = node
        .subscription::<TorqueControllerState>(topics::TORQUE_CONTROLLER_STATE, input_qos)
        .map_err(e)?;
    let mut gate = ReferenceGate::new(
        params.values().deserialize_group::<GateParams>("safety")?,
        HoldBehaviour::KeepLastReference,
    );
    let valve_out = node
        .publisher::<ValveCommand>(topics::VALVE_COMMAND, stream_qos)
        .map_err(e)?;
    let state = node
        .publisher::<PositionControllerState>(topics::CONTROLLER_STATE, stream_qos)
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
        let mut inbox: Inbox<Input> = Inbox::new(2);
        let mut last_answer: Option<(Time, Sent)> = None;
        let mut inner = InnerLoopReports::new();
        let (mut dropped, mut samples) = (0u64, 0u64);
        let mut last_error = String::new();
        let mut hold_reason = String::from("not armed yet");
        let mut last_diagnostics = Instant::now();
        loop {
            let mut fresh_joints = false;
            tokio::select! {
                r = joints.async_take() => match r.map_err(|e| format!("{e:?}")).and_then(|(m, _)| convert::joint_feedback(&m, &names).map_err(String::from).map(|fb| (m.header.stamp, fb))) {
                    Ok((stamp, fb)) => {
                        if let Some(ns) = ns_from_time(&stamp) {
                            if inner.state_received(ns) { logger.warn("lockstep: the torque loop's answer to the previous period did not come; answering without it"); }
                        }
                        inbox.put(JOINTS, stamp, Input::Joints(fb)); fresh_joints = true;
                    }
                    Err(err) => { dropped += 1; last_error = format!("joint_states: {err}"); }
                },
                r = references.async_take() => match r {
                    Ok((m, _)) if m.position_rad.is_finite() => inbox.put(REFERENCE, m.header.stamp, Input::Reference(m.position_rad)),
                    Ok((m, _)) => { dropped += 1; last_error = format!("position_reference {} rad dropped", m.position_rad); }
                    Err(err) => { dropped += 1; last_error = format!("position_reference: {err:?}"); }
                },
                r = inner_states.async_take() => match r {
                    Ok((m, _)) => match ns_from_time(&m.header.stamp) {
                        Some(ns) => { inner.answer(ns, m.saturation_direction, &mut controller); }
                        None => { dropped += 1; last_error = format!("torque_controller/state: invalid stamp {:?}", m.header.stamp); }
                    },
                    Err(err) => { dropped += 1; last_error = format!("torque_controller/state: {err:?}"); }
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
                match values_as::<PositionControllerParams>(&change.values, &PositionControllerParams::default()).map_err(|e| e.to_string()).and_then(|p| controller.set_params(p).map_err(|e| e.to_string())) {
                    Ok(()) => logger.info(&format!("parameters changed: {} (mode {})", change.changed.join(", "), mode_name(&controller))),
                    Err(err) => logger.error(&format!("accepted parameters could not be applied: {err}")),
                }
            }
            while let Ok(request) = resets.try_recv() {
                controller.reset();
                gate.reset(inbox.get(JOINTS).and_then(|(t, _)| ns_from_time(t)).unwrap_or(0));
                inbox.clear();
                inner.reset();
                last_answer = None;
                request.done(true, "integrator and filters cleared");
            }
            let ready = match time_mode {
                // and, after a torque reference, once the torque loop's answer to it is in (decision 0013)
                TimeMode::Lockstep => inbox.common_stamp().filter(|t| ns_from_time(t).is_none_or(|ns| inner.may_answer(ns))),
                // from the first reference after start or reset on, every state is answered, with
                // its hold or safe output when the reference is late (decision 0010)
                TimeMode::Realtime => if fresh_joints && inbox.complete() { inbox.get(JOINTS).map(|(t, _)| *t) } else { None },
            };
            if let Some(stamp) = ready {
                let mut pending_state = None;
                let sent = match &last_answer {
                    Some((t, sent)) if *t == stamp => Some(sent.clone()),
                    _ => {
                        let Some((_, Input::Joints(fb))) = inbox.get(JOINTS).cloned() else {
                            continue;
                        };
                        let reference = match inbox.get(REFERENCE) {
                            Some((t, Input::Reference(r))) => Some((*t, *r)),
                            _ => None,
                        };
                        let position_rad = reference.map_or(fb.q_load_rad, |(_, r)| r);
                        let decision = match (ns_from_time(&stamp), reference.map(|(t, _)| ns_from_time(&t))) {
                            (Some(state_ns), None) => gate.decide(state_ns, None, fb.q_load_rad),
                            (Some(state_ns), Some(Some(reference_ns))) => gate.decide(state_ns, Some((reference_ns, position_rad)), fb.q_load_rad),
                            _ => GateDecision::Safe(format!("invalid stamp {stamp:?} / {:?}", reference.map(|r| r.0))),
                        };
                        let (cmd, loop_state) = match decision {
                            GateDecision::Follow => controller.update(position_rad, &fb),
                            // Stop 2: keep controlling, to the last valid reference
                            GateDecision::Hold { reference, reason, .. } => {
                                hold_reason = reason;
                                controller.update(reference, &fb)
                            }
                            GateDecision::Safe(reason) => {
                                // the safe output (0 V to the valve, or 0 N·m to the torque loop), integrator cleared
                                controller.reset();
                                hold_reason = reason;
                                let held = limbact_control::LoopState { reference: position_rad, feedback: fb.q_load_rad, error: position_rad - fb.q_load_rad, ..Default::default() };
                                let cmd = match controller.mode() {
                                    limbact_control::PositionMode::SehaPi => PositionCommand::Valve { u_v: 0.0 },
                                    _ => PositionCommand::Torque { torque_nm: 0.0, rate_nm_s: 0.0 },
                                };
                                (cmd, held)
                            }
                        };
                        // published after the command: the loop waits for the command, only observers for the state
                        pending_state = Some(convert::position_controller_state(&controller, &loop_state, stamp));
                        samples += 1;
                        let header = Header::new(stamp, "");
                        let sent = match cmd {
                            PositionCommand::Valve { u_v } => Sent::Valve(ValveCommand { header, u_v }),
                            PositionCommand::Torque { torque_nm, rate_nm_s } => Sent::Torque(TorqueReference { header, torque_nm, torque_rate_nm_s: rate_nm_s }),
                        };
                        if let Some(ns) = ns_from_time(&stamp) {
                            inner.sent(ns, &cmd);
                        }
                        last_answer = Some((stamp, sent.clone()));
                        Some(sent)
                    }
                };
                let result = match sent {
                    Some(Sent::Valve(v)) => valve_out.publish(v).map_err(|e| format!("valve_command: {e:?}")),
                    Some(Sent::Torque(t)) => torque_out.publish(t).map_err(|e| format!("torque_reference: {e:?}")),
                    None => Ok(()),
                };
                if let Err(err) = result {
                    last_error = err;
                }
                if let Some(msg) = pending_state.take() {
                    if let Err(err) = state.publish(msg) {
                        last_error = format!("state: {err:?}");
                    }
                }
            }
            if last_diagnostics.elapsed() >= Duration::from_secs(1) {
                last_diagnostics = Instant::now();
                let (level, message) = if !gate.armed() {
                    (Level::Warn, format!("safe output: {hold_reason}"))
                } else if let GateState::Holding { .. } = gate.state() {
                    (Level::Warn, format!("controlled hold (Stop 2) on the last valid position reference: {hold_reason}"))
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
                    .value("inner_saturation_answers", { let (a, i, m) = inner.counts(); format!("{a} applied, {i} late or unasked, {m} missed") })
                    .value("last_error", &last_error)
                    .value("scheduling", scheduling.describe());
                if let Err(err) = diagnostics.publish([status]) {
                    logger.warn(&format!("cannot publish /diagnostics: {err}"));
                }
            }
        }
    })
}
