//! The runner of the two controller nodes around [`ControllerCore`]: the subscriptions into the
//! core's inbox, its answers onto the command topic and `~/state`, the latched `estop`, parameter
//! changes (at the next sample), `~/reset` and `/diagnostics`.

use super::local::{LoopInput, LoopOutput, PublishFailed};
use super::{ns, Connect, LocalBus, NodeLoop, RunnerError, Shell};
use crate::convert::{self, JointNames};
use crate::lifecycle;
use crate::shutdown::StopSignal;
use crate::spec::values_as;
use crate::stamps::time_from_ns;
use crate::topics;
use limbact_control::{
    JointFeedback, LoopState, PositionCommand, PositionControllerParams, TorqueControllerParams,
};
use limbact_cores::controller::{
    Answer, ControllerCore, Law, PositionInput, PositionLaw, TorqueInput, TorqueLaw,
};
use limbact_cores::{InvalidStamp, Report, StampNs};
use limbact_msgs::builtin_interfaces::Time;
use limbact_msgs::lifecycle_msgs::TransitionEvent;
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
use ros2_client::Publisher;
use std::convert::Infallible;
use std::future::Future;
use std::time::{Duration, Instant};

/// How often a loop with nothing to do still wakes up (its logs, diagnostics, lifecycle requests).
const IDLE: Duration = Duration::from_millis(100);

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

/// What a [`Companion`] does with an input before the core sees it.
#[derive(Debug, Clone, PartialEq)]
pub struct Before<I> {
    /// an input of its own for the same stamp, given to the core first (a trajectory's reference)
    pub first: Option<I>,
    /// whether the input goes on to the core (false: a topic reference while a trajectory owns it)
    pub pass: bool,
}

impl<I> Before<I> {
    pub fn pass() -> Self {
        Self {
            first: None,
            pass: true,
        }
    }
}

/// Something beside a controller's law on the loop's thread (the position controller's
/// trajectory side): it sees each input with a valid stamp before the core, may give the core an
/// input of its own first or keep one from it, and is told of answers, e-stops, lifecycle changes
/// and resets.
pub trait Companion<I> {
    fn before(&mut self, stamp_ns: StampNs, input: &I) -> Before<I>;
    /// The core answered the period `stamp_ns`; `armed`: its gate follows references (else the
    /// safe output, for the reason `why`).
    fn answered(&mut self, _stamp_ns: StampNs, _armed: bool, _why: &str) {}
    fn estop(&mut self, _pressed: bool) {}
    /// the node became active (true) or stopped answering (false)
    fn active(&mut self, _active: bool) {}
    /// `~/reset`
    fn reset(&mut self) {}
}

/// The companion's own work (its topics and services), run with the node's loop until it fails.
pub type CompanionTask = std::pin::Pin<Box<dyn Future<Output = Result<(), RunnerError>>>>;

/// Makes a node's companion once its subscriptions exist.
pub type MakeCompanion<I> =
    Box<dyn FnOnce(&mut Shell) -> Result<(Box<dyn Companion<I>>, CompanionTask), RunnerError>>;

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

/// A controller node: its core (once configured) and the DDS side around it. A managed node
/// (REP-2005, decision 0019): configure builds the law from the parameters (refused, with the
/// reason logged, when they do not make one), activate starts answering (disarmed: the safe
/// output until a fresh reference near the measured value), deactivate and shutdown send the last
/// safe output marked as a controlled stop and stop answering, cleanup drops the law. The
/// publishers exist from the start (the container wires its in-process paths before any node
/// configures, decision 0017); they carry nothing while the node is not active.
struct Controller<L: ControllerIo> {
    core: Option<ControllerCore<L>>,
    outputs: L::Publishers,
    state: LoopOutput<L::State>,
    events: Publisher<TransitionEvent>,
    life: u8,
    shared: Option<lifecycle::SharedState>,
    companion: Option<Box<dyn Companion<L::Input>>>,
}

/// The law and core of the node's current parameters: what configure does.
fn build_core<L: ControllerIo>(shell: &Shell) -> Result<ControllerCore<L>, RunnerError> {
    let values = shell.params.values();
    let law = L::build(L::params_from(&values)?)?;
    Ok(ControllerCore::new(
        law,
        gate_from(&values)?,
        shell.pacing(),
    ))
}

impl<L: ControllerIo> Controller<L> {
    fn event(&mut self, event: Event<L::Input>) {
        let active = self.life == lifecycle::ACTIVE;
        let Some(core) = self.core.as_mut() else {
            return;
        };
        match event {
            // only an active node answers; an inactive one drops its inputs
            Event::Input(t, input) if active => {
                let Some(c) = self.companion.as_mut() else {
                    if let Some(a) = core.input_stamped(t, input) {
                        self.answer(a, "");
                    }
                    return;
                };
                let Ok(ts) = t else {
                    core.input_stamped(t, input);
                    return;
                };
                let before = c.before(ts, &input);
                if let Some(first) = before.first {
                    if let Some(a) = core.input(ts, first) {
                        self.answer(a, "");
                    }
                }
                if before.pass {
                    self.input_to_core(ts, input);
                }
            }
            Event::Input(..) => {}
            Event::Refused(what) => core.refuse(what),
            // the gate keeps the e-stop in any state: a later activate still waits for its release
            Event::Estop(pressed) => {
                core.set_estop(pressed);
                if let Some(c) = self.companion.as_mut() {
                    c.estop(pressed);
                }
            }
        }
    }

    /// An input to the core; the companion hears of the answer.
    fn input_to_core(&mut self, ts: StampNs, input: L::Input) {
        let Some(core) = self.core.as_mut() else {
            return;
        };
        let Some(a) = core.input(ts, input) else {
            return;
        };
        let stamp = a.stamp_ns;
        self.answer(a, "");
        if let (Some(core), Some(c)) = (self.core.as_ref(), self.companion.as_mut()) {
            let armed = core.armed();
            let why = if armed {
                String::new()
            } else {
                core.report().message
            };
            c.answered(stamp, armed, &why);
        }
    }

    /// The command first (the loop waits for it), the loop state after (only observers read it).
    fn answer(&mut self, a: Answer<L::Output>, frame_id: &str) {
        let Some(core) = self.core.as_mut() else {
            return;
        };
        let stamp = time_from_ns(a.stamp_ns);
        if let Err(e) = L::publish(&self.outputs, Header::new(stamp, frame_id), a.output) {
            core.publish_failed(e.to_string());
        }
        if let Some(s) = a.state {
            let msg = core.law().state(&s, stamp);
            if let Err(e) = self.state.publish(msg) {
                core.publish_failed(e.to_string());
            }
        }
    }

    /// The last safe output, marked as a controlled stop (decision 0010), then no more answers.
    fn stop_output(&mut self, shell: &Shell) {
        let fallback = shell.now_ns().unwrap_or(0);
        let Some(core) = self.core.as_mut() else {
            return;
        };
        let a = core.stop_answer(fallback);
        shell.logger.info(&format!(
            "last safe output {:?} stamped {:.6} s (controlled stop)",
            a.output,
            a.stamp_ns as f64 * 1e-9
        ));
        self.answer(a, topics::CONTROLLED_STOP_FRAME_ID);
    }

    /// A lifecycle transition towards `goal`; true when taken (REP-2005's primary transitions).
    fn transition(&mut self, shell: &Shell, id: u8, label: &'static str, goal: u8) -> bool {
        let from = self.life;
        let ok = match (from, goal) {
            // a law built at prepare (autostart) is taken as it is
            (lifecycle::UNCONFIGURED, lifecycle::INACTIVE) if self.core.is_some() => true,
            (lifecycle::UNCONFIGURED, lifecycle::INACTIVE) => match build_core::<L>(shell) {
                Ok(core) => {
                    self.core = Some(core);
                    true
                }
                Err(e) => {
                    shell.logger.error(&format!("configure refused: {e}"));
                    false
                }
            },
            (lifecycle::INACTIVE, lifecycle::UNCONFIGURED) => {
                self.core = None;
                true
            }
            (lifecycle::INACTIVE, lifecycle::ACTIVE) => match self.core.as_mut() {
                Some(core) => {
                    // as after a reset: the safe output until a fresh reference near the state
                    core.reset();
                    true
                }
                None => false,
            },
            (lifecycle::ACTIVE, lifecycle::INACTIVE) => {
                self.stop_output(shell);
                true
            }
            (f, lifecycle::FINALIZED) if f != lifecycle::FINALIZED => {
                if f == lifecycle::ACTIVE {
                    self.stop_output(shell);
                }
                true
            }
            _ => false,
        };
        if ok {
            self.life = goal;
            if let Some(s) = &self.shared {
                s.set(goal);
            }
            if let Some(c) = self.companion.as_mut() {
                c.active(goal == lifecycle::ACTIVE);
            }
            let now = shell.now_ns().unwrap_or(0);
            if let Err(e) = self
                .events
                .publish(lifecycle::event(now, id, label, from, goal))
            {
                shell
                    .logger
                    .warn(&format!("cannot publish transition_event: {e:?}"));
            }
            shell.logger.info(&format!(
                "lifecycle: {label}: {} → {}",
                lifecycle::state_label(from),
                lifecycle::state_label(goal)
            ));
        }
        ok
    }

    /// configure and activate, as far as they go (`autostart`).
    fn autostart(&mut self, shell: &Shell) {
        use limbact_msgs::lifecycle_msgs::Transition as T;
        if self.life == lifecycle::UNCONFIGURED {
            self.transition(
                shell,
                T::TRANSITION_CONFIGURE,
                "configure",
                lifecycle::INACTIVE,
            );
        }
        if self.life == lifecycle::INACTIVE {
            self.transition(shell, T::TRANSITION_ACTIVATE, "activate", lifecycle::ACTIVE);
        }
    }

    /// SIGINT/SIGTERM: the last safe output (when active), the `shutdown` transition, the reason.
    fn shut_down(&mut self, shell: &Shell, signal: StopSignal) {
        shell.logger.info(&format!(
            "shutting down on {signal} ({})",
            lifecycle::state_label(self.life)
        ));
        if let Some((id, label, goal)) = lifecycle::shutdown_from(self.life) {
            self.transition(shell, id, label, goal);
        }
    }

    /// Parameter changes, resets and lifecycle requests that arrived before a message act on it.
    fn requests(
        &mut self,
        shell: &Shell,
        lifecycle_requests: &std::sync::mpsc::Receiver<lifecycle::ChangeRequest>,
    ) {
        while let Ok(change) = shell.changes.try_recv() {
            self.change(shell, &change);
        }
        while let Ok(request) = shell.resets.try_recv() {
            match self.core.as_mut() {
                Some(core) => {
                    core.reset();
                    if let Some(c) = self.companion.as_mut() {
                        c.reset();
                    }
                    request.done(true, L::RESET_DONE);
                }
                None => request.done(false, "not configured: nothing to reset"),
            }
        }
        while let Ok(request) = lifecycle_requests.try_recv() {
            let ok = self.transition(shell, request.transition_id, request.label, request.goal);
            request.done(ok);
        }
    }

    fn change(&mut self, shell: &Shell, change: &ParamChange) {
        let Some(core) = self.core.as_mut() else {
            shell.logger.info(&format!(
                "parameters changed: {} (in force from configure)",
                change.changed.join(", ")
            ));
            return;
        };
        let applied = L::params_from(&change.values).and_then(|p| {
            let gate = gate_from(&change.values)?;
            Ok(core.set_params(p, gate)?)
        });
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

    /// `/diagnostics`: the core's status while active, the lifecycle state otherwise.
    fn report(&self, shell: &Shell) {
        let label = lifecycle::state_label(self.life);
        let report = match &self.core {
            Some(core) if self.life == lifecycle::ACTIVE => core.report(),
            _ => Report::new(
                limbact_cores::Level::Warn,
                "loop",
                format!("{label}: not answering"),
            ),
        };
        shell.report(report.value("lifecycle_state", label));
    }
}

/// Runs a controller node alone in its process until it fails or is stopped (SIGINT/SIGTERM).
pub fn run_controller<L: ControllerIo + 'static>(
    spec: Result<ParamSpecSet, impl std::fmt::Display>,
) -> Result<(), RunnerError> {
    super::run_alone(Shell::start(L::NAME, spec)?, prepare_controller::<L>)
}

/// A controller node's publishers (on `bus` too); the [`Connect`] makes its subscriptions and loop.
/// With `autostart` the parameters must make a law now (the node does not start otherwise, as
/// before lifecycle); without, configure judges them later.
pub fn prepare_controller<L: ControllerIo + 'static>(
    shell: Shell,
    bus: &LocalBus,
) -> Result<Connect, RunnerError> {
    prepare_controller_with::<L>(shell, bus, None)
}

/// Runs a controller node with a [`Companion`] alone in its process (see [`run_controller`]).
pub fn run_controller_with<L: ControllerIo + 'static>(
    spec: Result<ParamSpecSet, impl std::fmt::Display>,
    companion: MakeCompanion<L::Input>,
) -> Result<(), RunnerError> {
    super::run_alone(Shell::start(L::NAME, spec)?, move |shell, bus| {
        prepare_controller_with::<L>(shell, bus, Some(companion))
    })
}

/// [`prepare_controller`] with a [`Companion`], made once the node's subscriptions exist.
pub fn prepare_controller_with<L: ControllerIo + 'static>(
    mut shell: Shell,
    bus: &LocalBus,
    companion: Option<MakeCompanion<L::Input>>,
) -> Result<Connect, RunnerError> {
    let autostart = shell.params.bool("autostart")?;
    let core = if autostart {
        Some(build_core::<L>(&shell)?)
    } else {
        None
    };
    let outputs = L::advertise(&mut shell, bus)?;
    let qos = shell.time_mode.stream_publisher_qos();
    let state = bus.publisher(&mut shell.node, L::NAME, topics::CONTROLLER_STATE, qos)?;
    let events = shell
        .node
        .publisher("~/transition_event", TopicQos::Events)?;
    let c = Controller::<L> {
        core,
        outputs,
        state,
        events,
        life: lifecycle::UNCONFIGURED,
        shared: None,
        companion: None,
    };
    Ok(Box::new(move |bus: &LocalBus| {
        connect(shell, bus, c, autostart, companion)
    }))
}

/// What woke a controller's loop.
enum Wake<I> {
    Event(Event<I>),
    Stop(StopSignal),
    Idle,
}

fn connect<L: ControllerIo + 'static>(
    mut shell: Shell,
    bus: &LocalBus,
    mut c: Controller<L>,
    autostart: bool,
    companion: Option<MakeCompanion<L::Input>>,
) -> Result<NodeLoop, RunnerError> {
    let names = shell.joint_names()?;
    let subs = L::subscribe(&mut shell, bus)?;
    let mut task: CompanionTask = match companion {
        Some(make) => {
            let (companion, task) = make(&mut shell)?;
            c.companion = Some(companion);
            task
        }
        None => Box::pin(std::future::pending()),
    };
    let estop = shell
        .node
        .subscription::<Bool>(topics::ESTOP, TopicQos::Latched)?;
    let (lifecycle_server, shared, lifecycle_requests) = lifecycle::serve(&mut shell.node)
        .map_err(|e| RunnerError::Setup {
            what: "lifecycle services",
            reason: e.to_string(),
        })?;
    c.shared = Some(shared);
    if autostart {
        c.autostart(&shell);
    }
    shell.logger.info(&format!(
        "{} running, {:?}, mode {}, {}",
        shell.node.fully_qualified_name(),
        shell.time_mode,
        c.core
            .as_ref()
            .map_or("(not configured)", |core| core.mode_name()),
        lifecycle::state_label(c.life)
    ));
    Ok(Box::pin(async move {
        let _lifecycle_server = lifecycle_server;
        let mut last_diagnostics = Instant::now();
        // armed once, moved only when it fires (issue 25: no timer armed per wait)
        let idle = tokio::time::sleep(IDLE);
        tokio::pin!(idle);
        loop {
            let wake = tokio::select! {
                biased;
                e = L::next(&subs, &names) => Wake::Event(e),
                r = estop.async_take() => Wake::Event(estop_event(r)),
                signal = shell.stop.requested() => Wake::Stop(signal),
                r = &mut task => match r {
                    Ok(()) => {
                        task = Box::pin(std::future::pending());
                        Wake::Idle
                    }
                    Err(e) => return Err(e),
                },
                _ = &mut idle => {
                    idle.as_mut().reset(tokio::time::Instant::now() + IDLE);
                    Wake::Idle
                }
            };
            c.requests(&shell, &lifecycle_requests);
            match wake {
                Wake::Event(e) => c.event(e),
                Wake::Stop(signal) => {
                    c.shut_down(&shell, signal);
                    // the writes go out from DDS's own thread: keep the participant a moment
                    tokio::time::sleep(crate::shutdown::LINGER).await;
                    return Ok(());
                }
                Wake::Idle => {}
            }
            if let Some(core) = c.core.as_mut() {
                shell.log(core.take_logs());
            }
            if last_diagnostics.elapsed() >= Duration::from_secs(1) {
                last_diagnostics = Instant::now();
                c.report(&shell);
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
            biased;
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
            biased;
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
