//! The runner of the two controller nodes around [`ControllerCore`].

use super::{ns, runtime, RunnerError, Shell};
use crate::convert::{self, JointNames};
use crate::spec::values_as;
use crate::topics;
use limbact_control::{PositionCommand, PositionControllerParams, TorqueControllerParams};
use limbact_cores::controller::{
    Answer, ControllerCore, Law, PositionInput, PositionLaw, TorqueInput, TorqueLaw,
};
use limbact_cores::StampNs;
use limbact_msgs::limbact_interfaces::{
    ControllerState, PositionReference, TorqueReference, ValveCommand,
};
use limbact_msgs::sensor_msgs::{FluidPressure, JointState};
use limbact_msgs::std_msgs::{Bool, Header};
use limbact_ros::qos::TopicQos;
use limbact_ros::spec::ParamValues;
use limbact_safety::GateParams;
use ros2_client::{MessageInfo, Publisher, Subscription};
use std::future::Future;
use std::time::{Duration, Instant};

/// What arrived on a controller's subscriptions.
#[derive(Debug, Clone)]
pub enum Event<I> {
    Input(StampNs, I),
    /// unreadable or refused (invalid stamp, wrong shape, non-finite): counted
    Refused(String),
    Estop(bool),
}

type Taken<M> = Result<(M, MessageInfo), ros2_client::ReadError>;

/// The DDS side of a control law: its topics and how its messages map to the core's inputs.
pub trait ControllerIo: Law + Sized {
    const NAME: &'static str;
    type Subscriptions;
    type Publishers;
    /// the law and its gate from the node's (validated) parameter values
    fn from_values(values: &ParamValues) -> Result<(Self::Params, GateParams), String>;
    fn build(params: Self::Params) -> Result<Self, String>;
    fn subscribe(shell: &mut Shell) -> Result<Self::Subscriptions, RunnerError>;
    fn advertise(shell: &mut Shell) -> Result<Self::Publishers, RunnerError>;
    /// The next message of any subscription, as the core's input.
    fn next<'a>(
        subs: &'a Self::Subscriptions,
        names: &'a JointNames,
    ) -> impl Future<Output = Event<Self::Input>> + 'a;
    fn publish(p: &Self::Publishers, stamp: Header, output: Self::Output) -> Result<(), String>;
}

fn stamped<M, I>(
    r: Taken<M>,
    what: &str,
    stamp: impl Fn(&M) -> limbact_msgs::builtin_interfaces::Time,
    input: impl FnOnce(M) -> Result<I, String>,
) -> Event<I> {
    let m = match r {
        Ok((m, _)) => m,
        Err(e) => return Event::Refused(format!("{what}: {e:?}")),
    };
    let t = match ns(&stamp(&m)) {
        Ok(t) => t,
        Err(e) => return Event::Refused(format!("{what}: {e}")),
    };
    match input(m) {
        Ok(i) => Event::Input(t, i),
        Err(e) => Event::Refused(format!("{what}: {e}")),
    }
}

fn estop_event<I>(r: Taken<Bool>) -> Event<I> {
    match r {
        Ok((b, _)) => Event::Estop(b.data),
        Err(e) => Event::Refused(format!("estop: {e:?}")),
    }
}

/// Runs a controller node until it fails.
pub fn run_controller<L: ControllerIo>(
    spec: Result<limbact_ros::spec::ParamSpecSet, String>,
) -> Result<(), RunnerError> {
    let mut shell = Shell::start(L::NAME, spec.map_err(RunnerError::Spec)?)?;
    let names = shell.joint_names()?;
    let (params, gate) = L::from_values(&shell.params.values()).map_err(RunnerError::Params)?;
    let mut core = ControllerCore::new(
        L::build(params).map_err(RunnerError::Params)?,
        gate,
        shell.pacing(),
    );
    let subs = L::subscribe(&mut shell)?;
    let estop = shell
        .node
        .subscription::<Bool>(topics::ESTOP, TopicQos::Latched)?;
    let outputs = L::advertise(&mut shell)?;
    let state = shell.node.publisher::<ControllerState>(
        topics::CONTROLLER_STATE,
        shell.time_mode.stream_publisher_qos(),
    )?;
    shell.logger.info(&format!(
        "{} running, {:?}, mode {}",
        shell.node.fully_qualified_name(),
        shell.time_mode,
        core.mode_name()
    ));
    runtime()?.block_on(async {
        let mut last_diagnostics = Instant::now();
        loop {
            let event = tokio::select! {
                e = L::next(&subs, &names) => Some(e),
                r = estop.async_take() => Some(estop_event(r)),
                _ = tokio::time::sleep(Duration::from_millis(200)) => None,
            };
            // parameter changes and resets that arrived before this message act on it
            apply_changes::<L>(&shell, &mut core);
            while let Ok(request) = shell.resets.try_recv() {
                core.reset();
                request.done(true, "integrators and filters cleared; waiting for a fresh reference near the measured value");
            }
            match event {
                Some(Event::Input(t, input)) => {
                    if let Some(a) = core.input(t, input) {
                        answer::<L>(&outputs, &state, &mut core, a);
                    }
                }
                Some(Event::Refused(what)) => core.refuse(what),
                Some(Event::Estop(pressed)) => core.set_estop(pressed),
                None => {}
            }
            shell.log(core.take_logs());
            if last_diagnostics.elapsed() >= Duration::from_secs(1) {
                last_diagnostics = Instant::now();
                shell.report(core.report());
            }
        }
    })
}

fn apply_changes<L: ControllerIo>(shell: &Shell, core: &mut ControllerCore<L>) {
    while let Ok(change) = shell.changes.try_recv() {
        let applied = L::from_values(&change.values)
            .and_then(|(p, g)| core.set_params(p, g).map_err(|e| e.to_string()));
        match applied {
            Ok(()) => shell.logger.info(&format!(
                "parameters changed: {} (mode {})",
                change.changed.join(", "),
                core.mode_name()
            )),
            Err(e) => shell
                .logger
                .error(&format!("accepted parameters could not be applied: {e}")),
        }
    }
}

/// The command first (the loop waits for it), the loop state after (only observers read it).
fn answer<L: ControllerIo>(
    outputs: &L::Publishers,
    state: &Publisher<ControllerState>,
    core: &mut ControllerCore<L>,
    a: Answer<L::Output>,
) {
    let stamp = limbact_node_time(a.stamp_ns);
    if let Err(e) = L::publish(outputs, Header::new(stamp, ""), a.output) {
        core.publish_failed(e);
    }
    if let Some(s) = a.state {
        if let Err(e) = state.publish(convert::controller_state(a.mode, &s, stamp)) {
            core.publish_failed(format!("state: {e:?}"));
        }
    }
}

fn limbact_node_time(ns: StampNs) -> limbact_msgs::builtin_interfaces::Time {
    crate::stamps::time_from_ns(ns)
}

fn publish<M: limbact_msgs::RosMessage>(p: &Publisher<M>, m: M, what: &str) -> Result<(), String> {
    p.publish(m).map_err(|e| format!("{what}: {e:?}"))
}

fn pressure(
    r: Taken<FluidPressure>,
    what: &str,
    slot: fn(f64) -> TorqueInput,
) -> Event<TorqueInput> {
    stamped(
        r,
        what,
        |m| m.header.stamp,
        |m| convert::pressure_pa(&m, what).map(slot),
    )
}

fn joints<I>(
    r: Taken<JointState>,
    names: &JointNames,
    slot: fn(limbact_control::JointFeedback) -> I,
) -> Event<I> {
    stamped(
        r,
        "joint_states",
        |m| m.header.stamp,
        |m| convert::joint_feedback(&m, names).map(slot),
    )
}

pub struct TorqueSubscriptions {
    joints: Subscription<JointState>,
    pressure_a: Subscription<FluidPressure>,
    pressure_b: Subscription<FluidPressure>,
    reference: Subscription<TorqueReference>,
}

impl ControllerIo for TorqueLaw {
    const NAME: &'static str = "torque_controller";
    type Subscriptions = TorqueSubscriptions;
    type Publishers = Publisher<ValveCommand>;

    fn from_values(v: &ParamValues) -> Result<(TorqueControllerParams, GateParams), String> {
        let p = values_as(v, &TorqueControllerParams::default())?;
        Ok((p, v.deserialize_group::<GateParams>("safety")?))
    }
    fn build(p: TorqueControllerParams) -> Result<Self, String> {
        TorqueLaw::new(p).map_err(|e| e.to_string())
    }
    fn subscribe(shell: &mut Shell) -> Result<TorqueSubscriptions, RunnerError> {
        let qos = shell.time_mode.control_input_qos();
        let n = &mut shell.node;
        Ok(TorqueSubscriptions {
            joints: n.subscription(topics::JOINT_STATES, qos)?,
            pressure_a: n.subscription(topics::CHAMBER_A_PRESSURE, qos)?,
            pressure_b: n.subscription(topics::CHAMBER_B_PRESSURE, qos)?,
            reference: n.subscription(topics::TORQUE_REFERENCE, qos)?,
        })
    }
    fn advertise(shell: &mut Shell) -> Result<Publisher<ValveCommand>, RunnerError> {
        let qos = shell.time_mode.stream_publisher_qos();
        Ok(shell.node.publisher(topics::VALVE_COMMAND, qos)?)
    }
    async fn next(s: &TorqueSubscriptions, names: &JointNames) -> Event<TorqueInput> {
        tokio::select! {
            r = s.joints.async_take() => joints(r, names, TorqueInput::Joints),
            r = s.pressure_a.async_take() => pressure(r, "chamber_a/pressure", TorqueInput::PressureA),
            r = s.pressure_b.async_take() => pressure(r, "chamber_b/pressure", TorqueInput::PressureB),
            r = s.reference.async_take() => stamped(r, "torque_reference", |m| m.header.stamp, |m| Ok(TorqueInput::Reference { torque_nm: m.torque_nm, rate_nm_s: m.torque_rate_nm_s })),
        }
    }
    fn publish(p: &Publisher<ValveCommand>, header: Header, u_v: f64) -> Result<(), String> {
        publish(p, ValveCommand { header, u_v }, "valve_command")
    }
}

pub struct PositionSubscriptions {
    joints: Subscription<JointState>,
    reference: Subscription<PositionReference>,
}

pub struct PositionPublishers {
    valve: Publisher<ValveCommand>,
    torque: Publisher<TorqueReference>,
}

impl ControllerIo for PositionLaw {
    const NAME: &'static str = "position_controller";
    type Subscriptions = PositionSubscriptions;
    type Publishers = PositionPublishers;

    fn from_values(v: &ParamValues) -> Result<(PositionControllerParams, GateParams), String> {
        let p = values_as(v, &PositionControllerParams::default())?;
        Ok((p, v.deserialize_group::<GateParams>("safety")?))
    }
    fn build(p: PositionControllerParams) -> Result<Self, String> {
        PositionLaw::new(p).map_err(|e| e.to_string())
    }
    fn subscribe(shell: &mut Shell) -> Result<PositionSubscriptions, RunnerError> {
        let qos = shell.time_mode.control_input_qos();
        let n = &mut shell.node;
        Ok(PositionSubscriptions {
            joints: n.subscription(topics::JOINT_STATES, qos)?,
            reference: n.subscription(topics::POSITION_REFERENCE, qos)?,
        })
    }
    fn advertise(shell: &mut Shell) -> Result<PositionPublishers, RunnerError> {
        let qos = shell.time_mode.stream_publisher_qos();
        Ok(PositionPublishers {
            torque: shell.node.publisher(topics::TORQUE_REFERENCE, qos)?,
            valve: shell.node.publisher(topics::VALVE_COMMAND, qos)?,
        })
    }
    async fn next(s: &PositionSubscriptions, names: &JointNames) -> Event<PositionInput> {
        tokio::select! {
            r = s.joints.async_take() => joints(r, names, PositionInput::Joints),
            r = s.reference.async_take() => stamped(r, "position_reference", |m| m.header.stamp, |m| Ok(PositionInput::Reference { position_rad: m.position_rad })),
        }
    }
    fn publish(p: &PositionPublishers, header: Header, out: PositionCommand) -> Result<(), String> {
        match out {
            PositionCommand::Valve { u_v } => {
                publish(&p.valve, ValveCommand { header, u_v }, "valve_command")
            }
            PositionCommand::Torque {
                torque_nm,
                rate_nm_s,
            } => publish(
                &p.torque,
                TorqueReference {
                    header,
                    torque_nm,
                    torque_rate_nm_s: rate_nm_s,
                },
                "torque_reference",
            ),
        }
    }
}
