//! The runner of the plant node around [`PlantCore`]: the state topics, `/clock` in lockstep,
//! `valve_command` and the latched `estop` in, the lifecycle services, `~/reset`, the realtime tick
//! (a thread sleeping to absolute deadlines, [`crate::tick`]) and the lockstep re-publish (counted
//! from the last publish, [`RepublishTimer`]).

use super::local::{LoopInput, LoopOutput, PublishFailed};
use super::{ns, Connect, LocalBus, NodeLoop, RunnerError, Shell};
use crate::convert::{self, JointNames};
use crate::lifecycle;
use crate::shutdown::StopSignal;
use crate::spec::values_as;
use crate::stamps::time_from_ns;
use crate::tick::{TickHandoff, TickSchedule, TickTaker};
use crate::{topics, TimeMode};
use limbact_cores::pacing::RepublishTimer;
use limbact_cores::plant::{CommandEffect, PlantConfig, PlantCore, PlantSample};
use limbact_hydraulics::PlantParams;
use limbact_msgs::lifecycle_msgs::TransitionEvent;
use limbact_msgs::limbact_interfaces::{ArmState, HydraulicState, InteractionTorque, ValveCommand};
use limbact_msgs::rosgraph_msgs::Clock;
use limbact_msgs::sensor_msgs::{FluidPressure, JointState};
use limbact_msgs::std_msgs::Bool;
use limbact_msgs::std_msgs::Header;
use limbact_ros::qos::TopicQos;
use limbact_ros::spec::ParamSpecSet;
use limbact_safety::GuardParams;
use ros2_client::Publisher;
use std::sync::Arc;
use std::time::{Duration, Instant};

/// How often a loop with nothing to do still wakes up (its diagnostics and lifecycle requests).
const IDLE: Duration = Duration::from_secs(1);

struct Outputs {
    joints: LoopOutput<JointState>,
    chamber_a: LoopOutput<FluidPressure>,
    chamber_b: LoopOutput<FluidPressure>,
    supply: LoopOutput<FluidPressure>,
    hydraulic: LoopOutput<HydraulicState>,
    /// `load: arm` only: the cuff sensor and the arm's truth (nothing is published without an arm)
    interaction: LoopOutput<InteractionTorque>,
    arm: LoopOutput<ArmState>,
    /// lockstep only; in a container written on DDS only while a reader outside is known, and
    /// handed to the hosted nodes' clocks in-process (issue 25)
    clock: Option<LoopOutput<Clock>>,
    hosted: bool,
    names: JointNames,
}

impl Outputs {
    fn new(shell: &mut Shell, bus: &LocalBus) -> Result<Self, RunnerError> {
        let qos = shell.time_mode.stream_publisher_qos();
        let names = shell.joint_names()?;
        Ok(Self {
            joints: bus.publisher(&mut shell.node, NAME, topics::JOINT_STATES, qos)?,
            chamber_a: bus.publisher(&mut shell.node, NAME, topics::CHAMBER_A_PRESSURE, qos)?,
            chamber_b: bus.publisher(&mut shell.node, NAME, topics::CHAMBER_B_PRESSURE, qos)?,
            supply: bus.publisher(&mut shell.node, NAME, topics::SUPPLY_PRESSURE, qos)?,
            hydraulic: bus.publisher(&mut shell.node, NAME, topics::HYDRAULIC_STATE, qos)?,
            interaction: bus.publisher(&mut shell.node, NAME, topics::INTERACTION_TORQUE, qos)?,
            arm: bus.publisher(&mut shell.node, NAME, topics::ARM_STATE, qos)?,
            clock: match shell.time_mode {
                TimeMode::Lockstep => {
                    Some(bus.publisher(&mut shell.node, NAME, topics::CLOCK, TopicQos::Clock)?)
                }
                TimeMode::Realtime => None,
            },
            hosted: bus.is_shared(),
            names,
        })
    }

    /// `/clock`, then the controllers' inputs (each sample goes out to every subscriber in turn, so
    /// what the loop waits for must not queue behind what only observers read), `joint_states` last
    /// of them: in realtime it tells the controllers that the period's pressures are in.
    fn publish(&self, s: &PlantSample) -> Result<(), PublishFailed> {
        let stamp = time_from_ns(s.stamp_ns);
        let m = &s.measured;
        let v = s.pressure_variance_pa2;
        if let Some(c) = &self.clock {
            if self.hosted {
                limbact_ros::clock::set_in_process(stamp);
            }
            c.publish(Clock { clock: stamp })?;
        }
        let a = convert::fluid_pressure(m.chamber_pressure_a_pa, v, "chamber_a", stamp);
        self.chamber_a.publish(a)?;
        let b = convert::fluid_pressure(m.chamber_pressure_b_pa, v, "chamber_b", stamp);
        self.chamber_b.publish(b)?;
        if let Some(arm) = &s.arm {
            let m = InteractionTorque {
                header: Header::new(stamp, ""),
                torque_nm: arm.interaction_measured_nm,
            };
            self.interaction.publish(m)?;
        }
        let js = convert::joint_state(
            m,
            s.actuator_torque_nm,
            s.load_torque_nm,
            &self.names,
            stamp,
        );
        self.joints.publish(js)?;
        let h = convert::hydraulic_state(&s.truth, stamp);
        self.hydraulic.publish(h)?;
        if let Some(arm) = &s.arm {
            let t = &arm.truth;
            let m = ArmState {
                header: Header::new(stamp, ""),
                position_rad: s.truth.q_load_rad,
                equilibrium_rad: t.equilibrium_rad,
                equilibrium_velocity_rad_s: t.equilibrium_velocity_rad_s,
                intrinsic_torque_nm: t.intrinsic_torque_nm,
                reflex_torque_nm: t.reflex_torque_nm,
                interaction_torque_nm: t.interaction_torque_nm,
            };
            self.arm.publish(m)?;
        }
        let supply = convert::fluid_pressure(m.supply_pressure_pa, 0.0, "supply", stamp);
        self.supply.publish(supply)
    }
}

/// The plant node's loop state beyond the core: publishers, lifecycle services, timers.
struct Plant {
    core: PlantCore,
    out: Outputs,
    events: Publisher<TransitionEvent>,
    shared: lifecycle::SharedState,
    republish: RepublishTimer,
}

impl Plant {
    /// Publishes the current sample (counted, never fatal: a stuck `ros2 topic echo` must not stop
    /// the simulation) and restarts the re-publish wait.
    fn publish_current(&mut self) {
        if let Err(e) = self.out.publish(self.core.current()) {
            self.core.publish_failed(e.to_string());
        }
        self.republish.published(Instant::now());
    }

    /// Transitions and log lines of the core onto `~/transition_event`, the shared state, `/rosout`.
    fn flush(&mut self, shell: &Shell) {
        for t in self.core.take_transitions() {
            let event = lifecycle::event(t.stamp_ns, t.id, t.label, t.from, t.to);
            if let Err(e) = self.events.publish(event) {
                shell
                    .logger
                    .warn(&format!("cannot publish transition_event: {e:?}"));
            }
        }
        self.shared.set(self.core.lifecycle_state());
        shell.log(self.core.take_logs());
    }

    fn command(&mut self, wall_ns: u64, cmd: ValveCommand) -> Result<(), RunnerError> {
        // the stamp is checked by the core
        let effect = self.core.command(wall_ns, ns(&cmd.header.stamp), cmd.u_v);
        if cmd.header.frame_id == topics::CONTROLLED_STOP_FRAME_ID {
            if let Ok(stamp) = ns(&cmd.header.stamp) {
                self.core.controlled_stop(stamp);
            }
        }
        if effect == CommandEffect::Advance {
            self.advance(wall_ns)?;
        }
        Ok(())
    }

    /// SIGINT/SIGTERM: the safe state (the guard disarmed: 0 V from now on), the lifecycle
    /// `shutdown` transition on `~/transition_event`, the last state published, the reason logged.
    fn shut_down(&mut self, shell: &Shell, wall_ns: u64, signal: StopSignal) {
        shell.logger.info(&format!(
            "shutting down on {signal}: safe state (0 V), lifecycle shutdown"
        ));
        let from = self.core.lifecycle_state();
        if let Some((id, label, goal)) = lifecycle::shutdown_from(from) {
            self.core.change_state(wall_ns, id, label, goal);
        }
        self.publish_current();
        self.flush(shell);
    }

    fn advance(&mut self, wall_ns: u64) -> Result<(), RunnerError> {
        self.core.advance(wall_ns)?;
        self.publish_current();
        Ok(())
    }

    /// A tick standing for `elapsed` periods (0: nothing pending).
    fn tick(&mut self, wall_ns: u64, elapsed: u64) -> Result<(), RunnerError> {
        if elapsed > 0 {
            self.core.tick(wall_ns, elapsed)?;
            self.publish_current();
        }
        Ok(())
    }

    fn reset(&mut self, shell: &Shell, wall_ns: u64, request: crate::reset::ResetRequest) {
        let result = match values_as(&shell.params.values(), &PlantParams::default()) {
            Ok(params) => self.core.reset(params, wall_ns).map_err(|e| e.to_string()),
            Err(e) => Err(format!("reset refused: {e}")),
        };
        // the fresh state at the next period's stamp (or, refused, the current one again)
        self.publish_current();
        match result {
            Ok(what) => request.done(true, what),
            Err(why) => request.done(false, why),
        }
    }

    fn wake(&mut self, wall_ns: u64, wake: Wake) -> Result<(), RunnerError> {
        match wake {
            Wake::Command(Ok(cmd)) => self.command(wall_ns, cmd)?,
            Wake::Command(Err(e)) => self.core.undecodable(format!("valve_command: {e:?}")),
            Wake::Estop(Ok((b, _))) => self.core.set_estop(b.data, wall_ns),
            Wake::Estop(Err(e)) => self.core.undecodable(format!("estop: {e:?}")),
            Wake::Republish => self.publish_current(),
            Wake::Tick(elapsed) => self.tick(wall_ns, elapsed)?,
            Wake::Idle | Wake::Stop(_) => {}
        }
        Ok(())
    }

    /// Lifecycle requests and resets that arrived meanwhile.
    fn requests(
        &mut self,
        shell: &Shell,
        wall_ns: u64,
        lifecycle_requests: &std::sync::mpsc::Receiver<lifecycle::ChangeRequest>,
    ) {
        while let Ok(request) = lifecycle_requests.try_recv() {
            let ok =
                self.core
                    .change_state(wall_ns, request.transition_id, request.label, request.goal);
            request.done(ok);
        }
        while let Ok(request) = shell.resets.try_recv() {
            self.reset(shell, wall_ns, request);
        }
    }

    fn changes(&mut self, shell: &Shell) {
        while let Ok(change) = shell.changes.try_recv() {
            match change.values.deserialize_group::<GuardParams>("safety") {
                Ok(g) => self.core.set_guard_params(g),
                Err(e) => shell.logger.error(&format!(
                    "accepted safety parameters could not be applied: {e}"
                )),
            }
            if let Ok(s) = change.values.f64("lockstep_republish_s") {
                self.republish.set_interval(Duration::from_secs_f64(s));
            }
            shell.logger.info(&format!(
                "parameters changed: {} (safety limits at once; plant parameters at the next reset)",
                change.changed.join(", ")
            ));
        }
    }
}

/// What woke the plant's loop.
enum Wake {
    Command(Result<ValveCommand, ros2_client::ReadError>),
    Estop(Result<(Bool, ros2_client::MessageInfo), ros2_client::ReadError>),
    Republish,
    /// a realtime tick standing for this many periods
    Tick(u64),
    Idle,
    /// SIGINT/SIGTERM
    Stop(StopSignal),
}

/// The node kind (default node name) of the plant.
const NAME: &str = "plant_sim";

/// Runs the plant node alone in its process until it fails.
pub fn run_plant(spec: Result<ParamSpecSet, impl std::fmt::Display>) -> Result<(), RunnerError> {
    super::run_alone(Shell::start(NAME, spec)?, prepare_plant)
}

/// The plant node's publishers (on `bus` too); the [`Connect`] makes its subscriptions and loop.
pub fn prepare_plant(mut shell: Shell, bus: &LocalBus) -> Result<Connect, RunnerError> {
    let p = &shell.params;
    let cfg = PlantConfig {
        plant: values_as(&p.values(), &PlantParams::default())?,
        guard: p.values().deserialize_group::<GuardParams>("safety")?,
        period_s: p.f64("period_s")?,
        pacing: shell.pacing(),
        autostart: p.bool("autostart")?,
    };
    let republish_s = p.f64("lockstep_republish_s")?;
    let out = Outputs::new(&mut shell, bus)?;
    let description = crate::description::publish(&mut shell.node, &cfg.plant, &cfg.guard)
        .map_err(|e| RunnerError::Setup {
            what: "robot_description",
            reason: e.to_string(),
        })?;
    Ok(Box::new(move |bus: &LocalBus| {
        let node_loop = connect(shell, bus, cfg, republish_s, out)?;
        // the latched description's publisher lives as long as the node
        Ok(Box::pin(async move {
            let _description = description;
            node_loop.await
        }) as NodeLoop)
    }))
}

fn connect(
    mut shell: Shell,
    bus: &LocalBus,
    cfg: PlantConfig,
    republish_s: f64,
    out: Outputs,
) -> Result<NodeLoop, RunnerError> {
    // lockstep must not lose a command: reliable with history; realtime wants the newest only
    let qos = shell.time_mode.control_input_qos();
    let commands: LoopInput<ValveCommand> =
        bus.subscription(&mut shell.node, topics::VALVE_COMMAND, qos)?;
    let estop = shell
        .node
        .subscription::<Bool>(topics::ESTOP, TopicQos::Latched)?;
    let (lifecycle_server, shared, lifecycle_requests) = lifecycle::serve(&mut shell.node)
        .map_err(|e| RunnerError::Setup {
            what: "lifecycle services",
            reason: e.to_string(),
        })?;
    let events = shell
        .node
        .publisher("~/transition_event", TopicQos::Events)?;
    let period = Duration::from_secs_f64(cfg.period_s);
    let realtime = shell.time_mode == TimeMode::Realtime;
    let core = PlantCore::new(cfg, shell.now_ns()?)?;
    shell.logger.info(&format!(
        "{} running, {:?}, {:?} mechanics, load {:?}, period {} s",
        shell.node.fully_qualified_name(),
        shell.time_mode,
        core.plant().params().mechanics,
        core.plant().params().load,
        core.period_s()
    ));
    let republish = RepublishTimer::new(Duration::from_secs_f64(republish_s), Instant::now());
    let mut plant = Plant {
        core,
        out,
        events,
        shared,
        republish,
    };
    plant.flush(&shell);
    plant.publish_current();
    Ok(Box::pin(async move {
        let _lifecycle_server = lifecycle_server;
        // realtime ticks come from a thread sleeping to absolute deadlines: tokio's timer has a
        // 1 ms granularity, far too coarse for a 1 kHz loop (it bunched ticks)
        let mut ticks = if realtime {
            Some(Ticker::spawn(period)?)
        } else {
            None
        };
        let mut last_diagnostics = Instant::now();
        // the two timers are armed once and moved only when they fire (issue 25: no timer armed
        // per wait): the re-publish deadline moves later with every publish, so a timer that fires
        // before the current deadline is set to it and the loop waits again
        let republish = tokio::time::sleep_until(plant.republish.deadline().into());
        let idle = tokio::time::sleep(IDLE);
        tokio::pin!(republish, idle);
        loop {
            let deadline = tokio::time::Instant::from_std(plant.republish.deadline());
            if deadline < republish.deadline() {
                republish.as_mut().reset(deadline);
            }
            let wake = tokio::select! {
                biased;
                r = commands.take() => Wake::Command(r),
                elapsed = Ticker::next(ticks.as_mut()) => Wake::Tick(elapsed),
                r = estop.async_take() => Wake::Estop(r),
                signal = shell.stop.requested() => Wake::Stop(signal),
                _ = &mut republish, if !realtime => {
                    let now = tokio::time::Instant::now();
                    if now >= deadline {
                        // set to the next deadline at the top of the loop, after the publish
                        republish.as_mut().reset(now + IDLE * 3600);
                        Wake::Republish
                    } else {
                        republish.as_mut().reset(deadline);
                        continue;
                    }
                }
                _ = &mut idle => {
                    idle.as_mut().reset(tokio::time::Instant::now() + IDLE);
                    Wake::Idle
                }
            };
            let wall_ns = shell.now_ns()?;
            if let Wake::Stop(signal) = wake {
                plant.shut_down(&shell, wall_ns, signal);
                // the writes go out from DDS's own thread: keep the participant a moment
                tokio::time::sleep(crate::shutdown::LINGER).await;
                return Ok(());
            }
            plant.wake(wall_ns, wake)?;
            plant.changes(&shell);
            plant.requests(&shell, wall_ns, &lifecycle_requests);
            plant.flush(&shell);
            if last_diagnostics.elapsed() >= Duration::from_secs(1) {
                last_diagnostics = Instant::now();
                shell.report(plant.core.report());
            }
        }
    }))
}

/// A steady 1/period tick: a thread sleeping to absolute deadlines ([`TickSchedule`]); a late
/// wake-up fires once for every period that elapsed, and the hand-off to the node loop holds at
/// most one pending tick ([`TickHandoff`]: a busy loop never replays a queued burst).
struct Ticker {
    handoff: Arc<TickHandoff>,
    notify: Arc<tokio::sync::Notify>,
    taker: TickTaker,
}

impl Ticker {
    fn spawn(period: Duration) -> Result<Self, RunnerError> {
        let handoff = Arc::new(TickHandoff::default());
        let notify = Arc::new(tokio::sync::Notify::new());
        let (h, n) = (handoff.clone(), notify.clone());
        let origin = Instant::now();
        let ns = move || origin.elapsed().as_nanos() as u64;
        std::thread::Builder::new()
            .name("plant_sim-tick".into())
            .spawn(move || {
                let mut schedule = TickSchedule::new(ns(), period.as_nanos() as u64);
                loop {
                    let now = ns();
                    let next = schedule.next_deadline_ns();
                    if next > now {
                        std::thread::sleep(Duration::from_nanos(next - now));
                    }
                    let elapsed = schedule.woke(ns());
                    if elapsed > 0 {
                        h.fire(elapsed);
                        n.notify_one();
                    }
                    if Arc::strong_count(&h) == 1 {
                        return; // the node loop is gone
                    }
                }
            })
            .map_err(|e| RunnerError::Setup {
                what: "the tick thread",
                reason: e.to_string(),
            })?;
        Ok(Self {
            handoff,
            notify,
            taker: TickTaker::default(),
        })
    }

    /// The periods elapsed since the last tick taken (0 after a spurious wake-up); never, without
    /// a ticker (lockstep).
    async fn next(t: Option<&mut Ticker>) -> u64 {
        match t {
            Some(t) => {
                t.notify.notified().await;
                t.taker.take(&t.handoff)
            }
            None => std::future::pending().await,
        }
    }
}
