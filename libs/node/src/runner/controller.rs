//! The runner of the two controller nodes around [`ControllerCore`]: the subscriptions into the
//! core's inbox, its answers onto the command topic and `~/state`, the latched `estop`, parameter
//! changes (at the next sample), `~/reset` and `/diagnostics`.

use super::local::{LoopInput, LoopOutput};
use super::{ns, Connect, LocalBus, NodeLoop, RunnerError, Shell};
use crate::convert::{self, JointNames};
use crate::spec::values_as;
use crate::stamps::time_from_ns;
use crate::topics;
use limbact_control::{
    JointFeedback, LoopState, PositionCommand, PositionControllerParams, TorqueControllerParams,
};
use limbact_cores::controller::{
    Answer, ControllerCore, Law, PositionInput, PositionLaw, TorqueInput, TorqueLaw,
};
use limbact_cores::{InvalidStamp, StampNs};
use limbact_msgs::builtin_interfaces::Time;
use limbact_msgs::limbact_interfaces::{
    PositionControllerState, PositionReference, TorqueControllerState, TorqueReference,
    ValveCommand,
};
use limbact_msgs::sensor_msgs::{FluidPressure, JointState};
use limbact_msgs::std_msgs::{Bool, Header};
use limbact_msgs::RosMessage;
use limbact_ros::params::ParamChange;
use limbact_ros::qos::TopicQos;
use limbact_ros::spec::{ParamSpecSet, ParamValues};
use limbact_safety::GateParams;
use std::convert::Infallible;
use std::future::Future;
use std::time::{Duration, Instant};

/// What arrived on a controller's subscriptions.
#[derive(Debug, Clone)]
pub enum Event<I> {
    /// an input with its stamp (refused and counted by the core if the stamp is not a time)
    Input(Result<StampNs, InvalidStamp>, I),
    /// unreadable or refused (wrong shape, non-finite): counted
    Refused(String),
    Estop(bool),
}

pub(super) type Taken<M> = Result<M, ros2_client::ReadError>;

/// A sample that could not be published (counted on `/diagnostics`, never fatal).
#[derive(Debug, thiserror::Error)]
#[error("publishing {topic}: {detail}")]
pub struct PublishFailed {
    pub topic: &'static str,
    pub detail: String,
}

/// The DDS side of a control law: its topics and how its messages map to the core's inputs.
pub trait ControllerIo: Law + Sized {
    const NAME: &'static str;
    /// what `~/reset` answers
    const RESET_DONE: &'static str;
    type Subscriptions;
    type Publishers;
    /// `~/state`
    type State: RosMessage;
    /// the law's parameters from the node's (validated) parameter values
    fn params_from(values: &ParamValues) -> Result<Self::Params, RunnerError>;
    fn build(params: Self::Params) -> Result<Self, RunnerError>;
    /// The loop inputs (after every hosted node has advertised, so `bus` knows what is in-process).
    fn subscribe(shell: &mut Shell, bus: &LocalBus) -> Result<Self::Subscriptions, RunnerError>;
    fn advertise(shell: &mut Shell, bus: &LocalBus) -> Result<Self::Publishers, RunnerError>;
    /// The next message of any subscription, as the core's input.
    fn next<'a>(
        subs: &'a Self::Subscriptions,
        names: &'a JointNames,
    ) -> impl Future<Output = Event<Self::Input>> + 'a;
    fn publish(
        p: &Self::Publishers,
        header: Header,
        out: Self::Output,
    ) -> Result<(), PublishFailed>;
    /// `~/state` of the loop state `s` in the units of the law's mode (decision 0011).
    fn state(&self, s: &LoopState, stamp: Time) -> Self::State;
}

/// The gate's parameters (group `safety.`).
fn gate_from(values: &ParamValues) -> Result<GateParams, RunnerError> {
    Ok(values.deserialize_group::<GateParams>("safety")?)
}

/// A message as the core's input: its stamp (checked by the core) and its value (`input`; an error
/// that says what was wrong is counted as a refused message).
pub(super) fn stamped<M, I, E: std::fmt::Display>(
    r: Taken<M>,
    what: &str,
    stamp: impl Fn(&M) -> Time,
    input: impl FnOnce(M) -> Result<I, E>,
) -> Event<I> {
    let m = match r {
        Ok(m) => m,
        Err(e) => return Event::Refused(format!("{what}: {e:?}")),
    };
    let t = ns(&stamp(&m));
    match input(m) {
        Ok(i) => Event::Input(t, i),
        Err(e) => Event::Refused(format!("{what}: {e}")),
    }
}

fn estop_event<I>(r: Result<(Bool, ros2_client::MessageInfo), ros2_client::ReadError>) -> Event<I> {
    match r {
        Ok((b, _)) => Event::Estop(b.data),
        Err(e) => Event::Refused(format!("estop: {e:?}")),
    }
}

/// A controller node: its core and the DDS side around it.
struct Controller<L: ControllerIo> {
    core: ControllerCore<L>,
    outputs: L::Publishers,
    state: LoopOutput<L::State>,
}

impl<L: ControllerIo> Controller<L> {
    fn event(&mut self, event: Event<L::Input>) {
        match event {
            Event::Input(t, input) => {
                if let Some(a) = self.core.input_stamped(t, input) {
                    self.answer(a);
                }
            }
            Event::Refused(what) => self.core.refuse(what),
            Event::Estop(pressed) => self.core.set_estop(pressed),
        }
    }

    /// The command first (the loop waits for it), the loop state after (only observers read it).
    fn answer(&mut self, a: Answer<L::Output>) {
        let stamp = time_from_ns(a.stamp_ns);
        if let Err(e) = L::publish(&self.outputs, Header::new(stamp, ""), a.output) {
            self.core.publish_failed(e.to_string());
        }
        if let Some(s) = a.state {
            let msg = self.core.law().state(&s, stamp);
            if let Err(e) = self.state.publish(msg) {
                self.core.publish_failed(e.to_string());
            }
        }
    }

    /// Parameter changes and resets that arrived before a message act on it.
    fn requests(&mut self, shell: &Shell) {
        while let Ok(change) = shell.changes.try_recv() {
            self.change(shell, &change);
        }
        while let Ok(request) = shell.resets.try_recv() {
            self.core.reset();
            request.done(true, L::RESET_DONE);
        }
    }

    fn change(&mut self, shell: &Shell, change: &ParamChange) {
        let applied = L::params_from(&change.values).and_then(|p| {
            let gate = gate_from(&change.values)?;
            Ok(self.core.set_params(p, gate)?)
        });
        match applied {
            Ok(()) => shell.logger.info(&format!(
                "parameters changed: {} (mode {})",
                change.changed.join(", "),
                self.core.mode_name()
            )),
            Err(e) => shell
                .logger
                .error(&format!("accepted parameters could not be applied: {e}")),
        }
    }
}

/// Runs a controller node alone in its process until it fails.
pub fn run_controller<L: ControllerIo + 'static>(
    spec: Result<ParamSpecSet, impl std::fmt::Display>,
) -> Result<(), RunnerError> {
    super::run_alone(Shell::start(L::NAME, spec)?, prepare_controller::<L>)
}

/// A controller node's publishers (on `bus` too); the [`Connect`] makes its subscriptions and loop.
pub fn prepare_controller<L: ControllerIo + 'static>(
    mut shell: Shell,
    bus: &LocalBus,
) -> Result<Connect, RunnerError> {
    let values = shell.params.values();
    let law = L::build(L::params_from(&values)?)?;
    let core = ControllerCore::new(law, gate_from(&values)?, shell.pacing());
    let outputs = L::advertise(&mut shell, bus)?;
    let qos = shell.time_mode.stream_publisher_qos();
    let state = bus.publisher(&mut shell.node, L::NAME, topics::CONTROLLER_STATE, qos)?;
    let c = Controller::<L> {
        core,
        outputs,
        state,
    };
    Ok(Box::new(move |bus: &LocalBus| connect(shell, bus, c)))
}

fn connect<L: ControllerIo + 'static>(
    mut shell: Shell,
    bus: &LocalBus,
    mut c: Controller<L>,
) -> Result<NodeLoop, RunnerError> {
    let names = shell.joint_names()?;
    let subs = L::subscribe(&mut shell, bus)?;
    let estop = shell
        .node
        .subscription::<Bool>(topics::ESTOP, TopicQos::Latched)?;
    shell.logger.info(&format!(
        "{} running, {:?}, mode {}",
        shell.node.fully_qualified_name(),
        shell.time_mode,
        c.core.mode_name()
    ));
    Ok(Box::pin(async move {
        let mut last_diagnostics = Instant::now();
        loop {
            let event = tokio::select! {
                e = L::next(&subs, &names) => Some(e),
                r = estop.async_take() => Some(estop_event(r)),
                _ = tokio::time::sleep(Duration::from_millis(200)) => None,
            };
            c.requests(&shell);
            if let Some(e) = event {
                c.event(e);
            }
            shell.log(c.core.take_logs());
            if last_diagnostics.elapsed() >= Duration::from_secs(1) {
                last_diagnostics = Instant::now();
                shell.report(c.core.report());
            }
        }
    }))
}

fn pressure(
    r: Taken<FluidPressure>,
    what: &'static str,
    slot: fn(f64) -> TorqueInput,
) -> Event<TorqueInput> {
    stamped(
        r,
        what,
        |m| m.header.stamp,
        |m| convert::pressure_pa(&m, what).map(slot),
    )
}

pub(super) fn joints<I>(
    r: Taken<JointState>,
    names: &JointNames,
    slot: fn(JointFeedback) -> I,
) -> Event<I> {
    stamped(
        r,
        "joint_states",
        |m| m.header.stamp,
        |m| convert::joint_feedback(&m, names).map(slot),
    )
}

fn torque_reference(r: Taken<TorqueReference>) -> Event<TorqueInput> {
    stamped(
        r,
        "torque_reference",
        |m| m.header.stamp,
        |m| {
            Ok::<_, Infallible>(TorqueInput::Reference {
                torque_nm: m.torque_nm,
                rate_nm_s: m.torque_rate_nm_s,
            })
        },
    )
}

fn position_reference(r: Taken<PositionReference>) -> Event<PositionInput> {
    stamped(
        r,
        "position_reference",
        |m| m.header.stamp,
        |m| {
            Ok::<_, Infallible>(PositionInput::Reference {
                position_rad: m.position_rad,
            })
        },
    )
}

pub struct TorqueSubscriptions {
    joints: LoopInput<JointState>,
    pressure_a: LoopInput<FluidPressure>,
    pressure_b: LoopInput<FluidPressure>,
    reference: LoopInput<TorqueReference>,
}

impl ControllerIo for TorqueLaw {
    const NAME: &'static str = "torque_controller";
    const RESET_DONE: &'static str =
        "integrators and filters cleared; waiting for a fresh reference near the measured torque";
    type Subscriptions = TorqueSubscriptions;
    type Publishers = LoopOutput<ValveCommand>;
    type State = TorqueControllerState;

    fn params_from(v: &ParamValues) -> Result<TorqueControllerParams, RunnerError> {
        Ok(values_as(v, &TorqueControllerParams::default())?)
    }
    fn build(p: TorqueControllerParams) -> Result<Self, RunnerError> {
        Ok(TorqueLaw::new(p)?)
    }
    fn subscribe(shell: &mut Shell, bus: &LocalBus) -> Result<TorqueSubscriptions, RunnerError> {
        let qos = shell.time_mode.control_input_qos();
        Ok(TorqueSubscriptions {
            joints: bus.subscription(&mut shell.node, topics::JOINT_STATES, qos)?,
            pressure_a: bus.subscription(&mut shell.node, topics::CHAMBER_A_PRESSURE, qos)?,
            pressure_b: bus.subscription(&mut shell.node, topics::CHAMBER_B_PRESSURE, qos)?,
            reference: bus.subscription(&mut shell.node, topics::TORQUE_REFERENCE, qos)?,
        })
    }
    fn advertise(
        shell: &mut Shell,
        bus: &LocalBus,
    ) -> Result<LoopOutput<ValveCommand>, RunnerError> {
        let qos = shell.time_mode.stream_publisher_qos();
        bus.publisher(&mut shell.node, Self::NAME, topics::VALVE_COMMAND, qos)
    }
    async fn next(s: &TorqueSubscriptions, names: &JointNames) -> Event<TorqueInput> {
        const A: &str = "chamber_a/pressure";
        const B: &str = "chamber_b/pressure";
        tokio::select! {
            r = s.joints.take() => joints(r, names, TorqueInput::Joints),
            r = s.pressure_a.take() => pressure(r, A, TorqueInput::PressureA),
            r = s.pressure_b.take() => pressure(r, B, TorqueInput::PressureB),
            r = s.reference.take() => torque_reference(r),
        }
    }
    fn publish(
        p: &LoopOutput<ValveCommand>,
        header: Header,
        u_v: f64,
    ) -> Result<(), PublishFailed> {
        p.publish(ValveCommand { header, u_v })
    }
    fn state(&self, s: &LoopState, stamp: Time) -> TorqueControllerState {
        convert::torque_controller_state(&self.0, s, stamp)
    }
}

/// The torque loop's answer (`torque_controller/state`) for the anti-windup across the cascade.
fn inner_answer(r: Taken<TorqueControllerState>) -> Event<PositionInput> {
    stamped(
        r,
        "torque_controller/state",
        |m| m.header.stamp,
        |m| {
            Ok::<_, Infallible>(PositionInput::InnerAnswer {
                saturation_direction: m.saturation_direction,
            })
        },
    )
}

pub struct PositionSubscriptions {
    joints: LoopInput<JointState>,
    reference: LoopInput<PositionReference>,
    /// the torque loop's answers: its saturation holds the position integrator (decision 0013)
    inner: LoopInput<TorqueControllerState>,
}

pub struct PositionPublishers {
    valve: LoopOutput<ValveCommand>,
    torque: LoopOutput<TorqueReference>,
}

impl ControllerIo for PositionLaw {
    const NAME: &'static str = "position_controller";
    const RESET_DONE: &'static str = "integrator and filters cleared";
    type Subscriptions = PositionSubscriptions;
    type Publishers = PositionPublishers;
    type State = PositionControllerState;

    fn params_from(v: &ParamValues) -> Result<PositionControllerParams, RunnerError> {
        Ok(values_as(v, &PositionControllerParams::default())?)
    }
    fn build(p: PositionControllerParams) -> Result<Self, RunnerError> {
        Ok(PositionLaw::new(p)?)
    }
    fn subscribe(shell: &mut Shell, bus: &LocalBus) -> Result<PositionSubscriptions, RunnerError> {
        let qos = shell.time_mode.control_input_qos();
        Ok(PositionSubscriptions {
            joints: bus.subscription(&mut shell.node, topics::JOINT_STATES, qos)?,
            reference: bus.subscription(&mut shell.node, topics::POSITION_REFERENCE, qos)?,
            inner: bus.subscription(&mut shell.node, topics::TORQUE_CONTROLLER_STATE, qos)?,
        })
    }
    fn advertise(shell: &mut Shell, bus: &LocalBus) -> Result<PositionPublishers, RunnerError> {
        let qos = shell.time_mode.stream_publisher_qos();
        Ok(PositionPublishers {
            torque: bus.publisher(&mut shell.node, Self::NAME, topics::TORQUE_REFERENCE, qos)?,
            valve: bus.publisher(&mut shell.node, Self::NAME, topics::VALVE_COMMAND, qos)?,
        })
    }
    async fn next(s: &PositionSubscriptions, names: &JointNames) -> Event<PositionInput> {
        tokio::select! {
            r = s.joints.take() => joints(r, names, PositionInput::Joints),
            r = s.reference.take() => position_reference(r),
            r = s.inner.take() => inner_answer(r),
        }
    }
    fn publish(
        p: &PositionPublishers,
        header: Header,
        out: PositionCommand,
    ) -> Result<(), PublishFailed> {
        match out {
            PositionCommand::Valve { u_v } => p.valve.publish(ValveCommand { header, u_v }),
            PositionCommand::Torque {
                torque_nm,
                rate_nm_s,
            } => p.torque.publish(TorqueReference {
                header,
                torque_nm,
                torque_rate_nm_s: rate_nm_s,
            }),
        }
    }
    fn state(&self, s: &LoopState, stamp: Time) -> PositionControllerState {
        convert::position_controller_state(&self.0, s, stamp)
    }
}
