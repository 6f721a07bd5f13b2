//! `plant_sim`: the simulated hydraulic elbow as a ROS 2 node.
//!
//! ```text
//! plant_sim --ros-args --params-file params/plant_sim.yaml [-r __ns:=/elbow] [-p time_mode:=realtime]
//! ```
//!
//! Publishes `joint_states`, `chamber_a/pressure`, `chamber_b/pressure`, `supply/pressure`,
//! `hydraulic_state` (true internal state, for recording) and, in lockstep, `/clock`; takes
//! `valve_command`; serves `~/reset`. In lockstep it advances one period only when the
//! `valve_command` stamped with the current period has arrived (re-publishing the current state while
//! it waits, so a late subscriber or a lost sample cannot stall the graph); in realtime it ticks at
//! 1/period on the wall clock, applies the latest command and reports the state-to-command latency and
//! missed periods on `/diagnostics`.
//!
//! Safety (docs/decisions/0007-safe-state.md): every command goes through the actuator guard of
//! `limbact_safety` (stamp age against the plant's clock, limits, latched faults, e-stop). The node is
//! a managed (lifecycle) node: `active` = armed; any other state, a latched fault or the latched
//! `estop` topic (std_msgs/Bool, transient local) applies the safe state u = 0 V. `~/reset` returns the
//! plant to its initial state, clears a latched fault (once the e-stop is released) and, with
//! `autostart`, re-arms; commands stamped before the re-arm are never applied.

use limbact_hydraulics::{Mechanics, Plant, PlantParams};
use limbact_msgs::builtin_interfaces::Time;
use limbact_msgs::lifecycle_msgs::TransitionEvent;
use limbact_msgs::limbact_interfaces::{HydraulicState, ValveCommand};
use limbact_msgs::rosgraph_msgs::Clock;
use limbact_msgs::sensor_msgs::{FluidPressure, JointState};
use limbact_msgs::std_msgs::Bool;
use limbact_node::convert::{self, JointNames};
use limbact_node::lifecycle;
use limbact_node::spec::{spec_for, values_as, FieldMeta};
use limbact_node::stamps::{ns_from_time, period_ns, stamp_of_period};
use limbact_node::tick::{MissedPeriods, TickHandoff, TickSchedule, TickTaker};
use limbact_node::{time_mode_spec, topics, TimeMode};
use limbact_ros::diagnostics::{Level, Status};
use limbact_ros::qos::TopicQos;
use limbact_ros::spec::{ParamSpec, ParamSpecSet};
use limbact_ros::RosNode;
use limbact_safety::{ActuatorGuard, GuardInputs, GuardParams};
use ros2_client::Publisher;
use std::process::ExitCode;
use std::sync::Arc;
use std::time::{Duration, Instant};

fn spec() -> Result<ParamSpecSet, String> {
    let mut extra =
        limbact_node::spec::group_specs("safety", &GuardParams::default(), &FieldMeta::default())?;
    extra.push(ParamSpec::bool("autostart", true).read_only().describe("configure and activate (arm) at start and re-arm on ~/reset; false: wait for `ros2 lifecycle set … activate`"));
    let set = spec_for(
        &PlantParams::default(),
        vec![
            time_mode_spec(),
            limbact_node::realtime::thread_priority_spec(),
            ParamSpec::double("period_s", 1.0e-3).unit("s").range(1.0e-4, 0.1).read_only().describe("controller period T: one state sample per period"),
            ParamSpec::string("joint_prefix", "elbow_").read_only().describe("joint names in joint_states are <prefix>actuator and <prefix>load"),
            ParamSpec::double("lockstep_republish_s", 0.05)
                .unit("s")
                .range(0.001, 10.0)
                .live()
                .describe("lockstep: while waiting for the current period's command, re-publish the state this often"),
        ]
        .into_iter()
        .chain(extra)
        .collect(),
        |p: &PlantParams| p.validate().map_err(|e| e.to_string()),
    )?;
    Ok(set.rule("safety limits consistent", |v| {
        v.deserialize_group::<GuardParams>("safety")?.validate()
    }))
}

fn main() -> ExitCode {
    match run() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("plant_sim: {e}");
            ExitCode::FAILURE
        }
    }
}

struct Outputs {
    joints: Publisher<JointState>,
    chamber_a: Publisher<FluidPressure>,
    chamber_b: Publisher<FluidPressure>,
    supply: Publisher<FluidPressure>,
    hydraulic: Publisher<HydraulicState>,
    clock: Option<Publisher<Clock>>,
}

/// One period's sample, measured once and re-published as often as needed.
struct Sample {
    stamp: Time,
    joints: JointState,
    chamber_a: FluidPressure,
    chamber_b: FluidPressure,
    supply: FluidPressure,
    hydraulic: HydraulicState,
}

fn sample(plant: &mut Plant, names: &JointNames, stamp: Time) -> Sample {
    let m = plant.measure();
    let truth = plant.outputs();
    let vr = plant.params().actuator.displacement_m3_per_rad;
    let actuator_torque = vr * (m.chamber_pressure_a_pa - m.chamber_pressure_b_pa);
    let load_torque = match plant.params().mechanics {
        Mechanics::Seha => m.torque_spring_nm,
        Mechanics::Rigid => actuator_torque,
    };
    let res = plant.params().sensors.pressure_resolution_pa;
    let variance = res * res / 12.0; // quantisation noise of the pressure sensors
    Sample {
        stamp,
        joints: convert::joint_state(&m, actuator_torque, load_torque, names, stamp),
        chamber_a: convert::fluid_pressure(m.chamber_pressure_a_pa, variance, "chamber_a", stamp),
        chamber_b: convert::fluid_pressure(m.chamber_pressure_b_pa, variance, "chamber_b", stamp),
        supply: convert::fluid_pressure(m.supply_pressure_pa, 0.0, "supply", stamp),
        hydraulic: convert::hydraulic_state(&truth, stamp),
    }
}

impl Outputs {
    /// Pressures first and `joint_states` last: a controller that acts on `joint_states` then has the
    /// pressures of the same period.
    fn publish(&self, s: &Sample) -> Result<(), String> {
        if let Some(c) = &self.clock {
            publish(c, Clock { clock: s.stamp }, "/clock")?;
        }
        // the controllers' inputs first (each sample goes out to every subscriber in turn, so what
        // the loop waits for must not queue behind what only observers read), and joint_states
        // last of them: in realtime it tells the controllers that the period's pressures are in
        publish(&self.chamber_a, s.chamber_a.clone(), "chamber_a/pressure")?;
        publish(&self.chamber_b, s.chamber_b.clone(), "chamber_b/pressure")?;
        publish(&self.joints, s.joints.clone(), "joint_states")?;
        publish(&self.hydraulic, s.hydraulic.clone(), "hydraulic_state")?;
        publish(&self.supply, s.supply.clone(), "supply/pressure")
    }
}

fn publish<M: limbact_msgs::RosMessage>(p: &Publisher<M>, m: M, what: &str) -> Result<(), String> {
    p.publish(m)
        .map_err(|e| format!("publishing {what}: {e:?}"))
}

/// Counters for `/diagnostics`.
#[derive(Default)]
struct Stats {
    periods: u64,
    /// messages that could not be read (bad encoding, invalid stamp)
    undecodable: u64,
    missed: MissedPeriods,
    /// state samples a (slow or stuck) subscriber made us fail to publish: counted, never fatal
    publish_errors: u64,
    latencies_us: Vec<f64>,
    last_error: String,
    /// lowest circuit pressure since the last `/diagnostics` (plant-model.md: below tank must show)
    min_pressure_pa: Option<f64>,
    /// periods whose lowest pressure was below tank, since the start
    cavitation_periods: u64,
}

impl Stats {
    /// The lowest pressure and cavitation of each simulated period.
    fn note_pressures(&mut self, h: &HydraulicState) {
        self.min_pressure_pa = Some(
            self.min_pressure_pa
                .map_or(h.min_pressure_pa, |p| p.min(h.min_pressure_pa)),
        );
        self.cavitation_periods += h.cavitation as u64;
    }

    /// A failed publish must not stop the plant (a stuck `ros2 topic echo` would otherwise kill the
    /// simulation): count it and keep the last error for `/diagnostics`.
    fn published(&mut self, result: Result<(), String>) {
        if let Err(e) = result {
            self.publish_errors += 1;
            self.last_error = e;
        }
    }
}

fn percentile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    sorted[((sorted.len() - 1) as f64 * q).round() as usize]
}

/// A steady 1/period tick: a thread sleeping to absolute deadlines ([`TickSchedule`]); a late
/// wake-up fires once for every period that elapsed, and the hand-off to the node loop holds at most
/// one pending tick ([`TickHandoff`]: a busy loop never replays a queued burst).
fn spawn_ticker(period: Duration) -> Result<(Arc<TickHandoff>, Arc<tokio::sync::Notify>), String> {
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
        .map_err(|e| format!("cannot start the tick thread: {e}"))?;
    Ok((handoff, notify))
}

/// Realtime: an advance at `now_ns` that comes more than 1.5 periods after the previous one means
/// the plant itself did not run (its loop or its timer was stalled, as a VM does to every process
/// at once): the time past the scheduled tick is excused from the command age, since no state was
/// published that a controller could have answered (decision 0010, "own stalls").
fn excuse_own_stall(
    guard: &mut ActuatorGuard,
    last_advance_ns: &mut Option<u64>,
    now_ns: u64,
    period_ns: u64,
) {
    if let Some(prev) = last_advance_ns.replace(now_ns) {
        let scheduled = prev + period_ns;
        if now_ns > scheduled + period_ns / 2 {
            guard.own_stall(scheduled, now_ns);
        }
    }
}

/// The guard's view of the measured state of a period.
fn guard_inputs(s: &Sample) -> GuardInputs {
    let j = &s.joints;
    GuardInputs {
        torque_nm: j.effort[0],
        q_act_rad: j.position[0],
        q_load_rad: j.position[1],
        qd_act_rad_s: j.velocity[0],
        qd_load_rad_s: j.velocity[1],
        chamber_pressure_a_pa: s.chamber_a.fluid_pressure,
        chamber_pressure_b_pa: s.chamber_b.fluid_pressure,
    }
}

/// The lifecycle state plus the publisher of its transitions.
struct Lifecycle {
    shared: lifecycle::SharedState,
    events: Publisher<TransitionEvent>,
    logger: limbact_ros::rosout::Logger,
}

impl Lifecycle {
    fn take(&self, now_ns: u64, transition_id: u8, label: &str, to: u8) {
        let from = self.shared.get();
        self.shared.set(to);
        if let Err(e) =
            self.events
                .publish(lifecycle::event(now_ns, transition_id, label, from, to))
        {
            self.logger
                .warn(&format!("cannot publish transition_event: {e:?}"));
        }
        self.logger.info(&format!(
            "lifecycle: {label}: {} → {}",
            lifecycle::state_label(from),
            lifecycle::state_label(to)
        ));
    }

    /// configure (if needed) and activate: arms the guard.
    fn arm(&self, guard: &mut ActuatorGuard, now_ns: u64) -> Result<(), String> {
        use limbact_msgs::lifecycle_msgs::Transition as T;
        if self.shared.get() == lifecycle::FINALIZED {
            return Err("finalized".into());
        }
        if self.shared.get() == lifecycle::UNCONFIGURED {
            self.take(
                now_ns,
                T::TRANSITION_CONFIGURE,
                "configure",
                lifecycle::INACTIVE,
            );
        }
        if self.shared.get() == lifecycle::INACTIVE {
            guard.activate(now_ns)?;
            self.take(
                now_ns,
                T::TRANSITION_ACTIVATE,
                "activate",
                lifecycle::ACTIVE,
            );
        }
        Ok(())
    }

    /// The guard latched a fault: an active node drops to inactive.
    fn follow_guard(&self, guard: &ActuatorGuard, now_ns: u64) {
        if self.shared.get() == lifecycle::ACTIVE && !guard.is_active() {
            if let Some(f) = guard.latched() {
                self.logger.error(&format!("safe state: {f}"));
            }
            self.take(
                now_ns,
                limbact_msgs::lifecycle_msgs::Transition::TRANSITION_DEACTIVATE,
                "deactivate",
                lifecycle::INACTIVE,
            );
        }
    }
}

fn run() -> Result<(), String> {
    let (mut node, own) =
        RosNode::from_command_line("plant_sim", "/", spec()?).map_err(|e| e.to_string())?;
    if let Some(a) = own.first() {
        return Err(format!(
            "unknown argument '{a}' (plant_sim takes only ROS arguments after --ros-args)"
        ));
    }
    let params = node.params().clone();
    let time_mode: TimeMode = params.str("time_mode")?.parse()?;
    let scheduling =
        limbact_node::realtime::schedule_node(time_mode, params.i64("thread_priority")?, |m| {
            node.logger().warn(m)
        });
    let period_s = params.f64("period_s")?;
    let period = period_ns(period_s)?;
    let names = JointNames::with_prefix(&params.str("joint_prefix")?);
    let autostart = params.bool("autostart")?;
    let mut plant = Plant::new(values_as(&params.values(), &PlantParams::default())?)
        .map_err(|e| e.to_string())?;
    let mut guard = ActuatorGuard::new(params.values().deserialize_group::<GuardParams>("safety")?);

    let e = |e: limbact_ros::NodeError| e.to_string();
    let stream_qos = time_mode.stream_publisher_qos();
    let outputs = Outputs {
        joints: node
            .publisher(topics::JOINT_STATES, stream_qos)
            .map_err(e)?,
        chamber_a: node
            .publisher(topics::CHAMBER_A_PRESSURE, stream_qos)
            .map_err(e)?,
        chamber_b: node
            .publisher(topics::CHAMBER_B_PRESSURE, stream_qos)
            .map_err(e)?,
        supply: node
            .publisher(topics::SUPPLY_PRESSURE, stream_qos)
            .map_err(e)?,
        hydraulic: node
            .publisher(topics::HYDRAULIC_STATE, stream_qos)
            .map_err(e)?,
        clock: match time_mode {
            TimeMode::Lockstep => Some(node.clock_publisher().map_err(e)?),
            TimeMode::Realtime => None,
        },
    };
    // lockstep must not lose a command: reliable with history; realtime wants the newest only
    let command_qos = time_mode.control_input_qos();
    let commands = node
        .subscription::<ValveCommand>(topics::VALVE_COMMAND, command_qos)
        .map_err(e)?;
    let estop = node
        .subscription::<Bool>(topics::ESTOP, TopicQos::Latched)
        .map_err(e)?;
    let (_reset_server, resets) = limbact_node::reset::serve_reset(&mut node)?;
    let (_lifecycle_server, shared_state, lifecycle_requests) = lifecycle::serve(&mut node)?;
    let life = Lifecycle {
        shared: shared_state,
        events: node
            .publisher("~/transition_event", TopicQos::Events)
            .map_err(e)?,
        logger: node.logger().clone(),
    };
    let changes = params.subscribe();
    let diagnostics = node.diagnostics().map_err(e)?;
    let logger = node.logger().clone();
    logger.info(&format!(
        "{} running, {:?}, {:?} mechanics, load {:?}, period {period_s} s",
        node.fully_qualified_name(),
        time_mode,
        plant.params().mechanics,
        plant.params().load
    ));

    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_time()
        .build()
        .map_err(|e| format!("tokio runtime: {e}"))?;
    runtime.block_on(async move {
        let mut stats = Stats::default();
        let mut period_index: u64 = 0;
        let mut last_diagnostics = Instant::now();
        // realtime ticks come from a thread sleeping to absolute deadlines: tokio's timer has a 1 ms
        // granularity, far too coarse for a 1 kHz loop (it bunched ticks: a third of them < 0.5 ms apart)
        let ticks = match time_mode {
            TimeMode::Realtime => Some(spawn_ticker(Duration::from_nanos(period))?),
            TimeMode::Lockstep => None,
        };
        let mut taker = TickTaker::default();
        // periods the next advance stands for: 1, or more when the timer woke up late
        let mut advance_periods: u64 = 1;
        let node_clock = node.clock().clone();
        // the plant's clock: the period's stamp in lockstep, the wall clock in realtime
        let now_ns = |k: u64| match time_mode {
            TimeMode::Lockstep => k * period,
            TimeMode::Realtime => ns_from_time(&node_clock.now()).unwrap_or(0),
        };
        let stamp_of = |k: u64| match time_mode {
            TimeMode::Lockstep => stamp_of_period(k, period),
            TimeMode::Realtime => node_clock.now(),
        };
        if autostart {
            life.arm(&mut guard, now_ns(0))?;
        }
        let mut current = sample(&mut plant, &names, stamp_of(0));
        let mut published_at = Instant::now();
        stats.published(outputs.publish(&current));
        let mut answered = false;
        let mut last_command_age_s = f64::NAN;
        // wall clock (ns) of the last advance in realtime: a later one that comes more than a period
        // late is the plant's own stall
        let mut last_advance_ns: Option<u64> = None;
        loop {
            let republish = Duration::from_secs_f64(params.f64("lockstep_republish_s").unwrap_or(0.05));
            let mut advance = false;
            tokio::select! {
                taken = commands.async_take() => {
                    let (cmd, _info) = match taken {
                        Ok(c) => c,
                        Err(err) => { stats.last_error = format!("valve_command: {err:?}"); stats.undecodable += 1; continue; }
                    };
                    let stamp_ns = ns_from_time(&cmd.header.stamp);
                    let now = match time_mode { TimeMode::Lockstep => ns_from_time(&current.stamp).unwrap_or(0), TimeMode::Realtime => now_ns(period_index) };
                    match stamp_ns {
                        Some(s) => if let Err(reason) = guard.offer(now, s, cmd.u_v) {
                            stats.last_error = format!("valve_command {} V stamped {:?} dropped: {reason:?}", cmd.u_v, cmd.header.stamp);
                        },
                        None => { stats.undecodable += 1; stats.last_error = format!("valve_command with an invalid stamp {:?}", cmd.header.stamp); }
                    }
                    if time_mode == TimeMode::Realtime && cmd.header.stamp != current.stamp {
                        if let Some(s) = stamp_ns { stats.missed.on_command_for_past(s); }
                    }
                    if cmd.header.stamp == current.stamp {
                        match time_mode {
                            // the command for this period arrived (valid or not): the guard decides what is applied
                            TimeMode::Lockstep => advance = true,
                            TimeMode::Realtime => if !answered {
                                stats.latencies_us.push(published_at.elapsed().as_secs_f64() * 1e6);
                                answered = true;
                            },
                        }
                    }
                }
                msg = estop.async_take() => match msg {
                    Ok((b, _)) => {
                        guard.set_estop(b.data);
                        if b.data { logger.error("e-stop pressed: safe state latched"); } else { logger.info("e-stop released: reset to clear the latch"); }
                        life.follow_guard(&guard, now_ns(period_index));
                    }
                    Err(err) => { stats.undecodable += 1; stats.last_error = format!("estop: {err:?}"); }
                },
                _ = tokio::time::sleep(republish), if time_mode == TimeMode::Lockstep => {
                    stats.published(outputs.publish(&current));
                }
                () = async { match ticks.as_ref() { Some((_, n)) => n.notified().await, None => std::future::pending().await } } => {
                    let elapsed = ticks.as_ref().map_or(0, |(h, _)| taker.take(h));
                    if elapsed > 0 {
                        stats.missed.on_tick(ns_from_time(&current.stamp).unwrap_or(0), answered || period_index == 0, elapsed);
                        advance_periods = elapsed;
                        advance = true;
                    }
                }
            }
            if advance {
                let now = match time_mode { TimeMode::Lockstep => ns_from_time(&current.stamp).unwrap_or(0), TimeMode::Realtime => now_ns(period_index) };
                if time_mode == TimeMode::Realtime {
                    excuse_own_stall(&mut guard, &mut last_advance_ns, now, period);
                }
                let applied = guard.applied(now, &guard_inputs(&current));
                last_command_age_s = applied.command_age_s.unwrap_or(f64::NAN);
                life.follow_guard(&guard, now);
                // the simulated time follows the wall clock: every elapsed period is simulated (the
                // command held), none is replayed later
                for _ in 0..advance_periods {
                    plant.advance(applied.u_v, period_s).map_err(|e| e.to_string())?;
                }
                period_index += advance_periods;
                stats.periods += advance_periods;
                advance_periods = 1;
                current = sample(&mut plant, &names, stamp_of(period_index));
                stats.note_pressures(&current.hydraulic);
                published_at = Instant::now();
                answered = false;
                stats.published(outputs.publish(&current));
            }

            while let Ok(change) = changes.try_recv() {
                match change.values.deserialize_group::<GuardParams>("safety") {
                    Ok(g) => guard.set_params(g),
                    Err(err) => logger.error(&format!("accepted safety parameters could not be applied: {err}")),
                }
                logger.info(&format!("parameters changed: {} (safety limits at once; plant parameters at the next reset)", change.changed.join(", ")));
            }
            while let Ok(request) = lifecycle_requests.try_recv() {
                let now = now_ns(period_index);
                let ok = match request.goal {
                    lifecycle::ACTIVE => match guard.activate(now) {
                        Ok(()) => true,
                        Err(reason) => { logger.warn(&format!("activate refused: {reason}")); false }
                    },
                    _ => { guard.deactivate(); true }
                };
                if ok {
                    life.take(now, request.transition_id, request.label, request.goal);
                }
                request.done(ok);
            }
            while let Ok(request) = resets.try_recv() {
                let fresh = values_as::<PlantParams>(&params.values(), &PlantParams::default()).map_err(|e| e.to_string()).and_then(|p| Plant::new(p).map_err(|e| e.to_string()));
                match (fresh, guard.reset()) {
                    (Ok(fresh), Ok(())) => {
                        plant = fresh;
                        // the guard is disarmed by the reset: an active node says so
                        if life.shared.get() == lifecycle::ACTIVE {
                            life.take(now_ns(period_index), limbact_msgs::lifecycle_msgs::Transition::TRANSITION_DEACTIVATE, "deactivate", lifecycle::INACTIVE);
                        }
                        // the fresh state gets the next period's stamp, never one already published:
                        // a copy of the old state still in flight cannot pass for the fresh one
                        period_index += 1;
                        let armed = if autostart { life.arm(&mut guard, now_ns(period_index)) } else { Ok(()) };
                        current = sample(&mut plant, &names, stamp_of(period_index));
                        stats.published(outputs.publish(&current));
                        let what = format!("reset: {:?} mechanics, load {:?}, {}", plant.params().mechanics, plant.params().load, lifecycle::state_label(life.shared.get()));
                        logger.info(&what);
                        match armed {
                            Ok(()) => request.done(true, what),
                            Err(reason) => request.done(false, format!("{what}; not re-armed: {reason}")),
                        }
                    }
                    (Err(err), _) => request.done(false, format!("reset refused: {err}")),
                    (_, Err(reason)) => request.done(false, format!("reset refused: {reason}")),
                }
            }
            if last_diagnostics.elapsed() >= Duration::from_secs(1) {
                last_diagnostics = Instant::now();
                let mut lat = std::mem::take(&mut stats.latencies_us);
                lat.sort_by(f64::total_cmp);
                let c = guard.counters();
                let (level, message) = match (guard.latched(), life.shared.get()) {
                    (Some(f), _) => (Level::Error, format!("safe state latched: {f}")),
                    (None, lifecycle::ACTIVE) if stats.missed.missed() > 0 => (Level::Warn, format!("armed, {} missed periods", stats.missed.missed())),
                    (None, lifecycle::ACTIVE) if stats.cavitation_periods > 0 => (Level::Warn, format!("armed, pressure below tank (cavitation, not modelled) in {} periods", stats.cavitation_periods)),
                    (None, lifecycle::ACTIVE) => (Level::Ok, "armed".to_string()),
                    (None, s) => (Level::Warn, format!("{} (safe state)", lifecycle::state_label(s))),
                };
                let status = Status::new(level, "actuator", message)
                    .value("lifecycle_state", lifecycle::state_label(life.shared.get()))
                    .value("last_fault", guard.latched().map(|f| f.to_string()).unwrap_or_default())
                    .value("command_age_s", last_command_age_s)
                    .value("periods", stats.periods)
                    .value("sim_time_s", ns_from_time(&current.stamp).map_or(f64::NAN, |ns| ns as f64 * 1e-9))
                    .value("missed_periods", stats.missed.missed())
                    .value("missed_late_command", stats.missed.late)
                    .value("missed_no_command", stats.missed.no_command)
                    .value("skipped_ticks", stats.missed.skipped_ticks)
                    .value("dropped_commands", c.dropped() + stats.undecodable)
                    .value("dropped_not_finite", c.dropped_not_finite)
                    .value("dropped_out_of_range", c.dropped_out_of_range)
                    .value("dropped_stale", c.dropped_stale)
                    .value("own_stalls_excused", c.own_stalls)
                    .value("dropped_future", c.dropped_future)
                    .value("limit_hits", c.limit_hits())
                    .value("torque_limit_hits", c.torque_limit_hits)
                    .value("position_limit_hits", c.position_limit_hits)
                    .value("pressure_limit_hits", c.pressure_limit_hits)
                    .value("faults", c.faults)
                    .value("loop_overruns", stats.missed.missed())
                    .value("publish_errors", stats.publish_errors)
                    .value("latency_p50_us", format!("{:.1}", percentile(&lat, 0.5)))
                    .value("latency_p99_us", format!("{:.1}", percentile(&lat, 0.99)))
                    .value("latency_max_us", format!("{:.1}", lat.last().copied().unwrap_or(f64::NAN)))
                    .value("min_pressure_pa", stats.min_pressure_pa.take().unwrap_or(f64::NAN))
                    .value("cavitation_periods", stats.cavitation_periods)
                    .value("last_error", &stats.last_error)
                    .value("scheduling", scheduling.describe());
                if let Err(e) = diagnostics.publish([status]) {
                    logger.warn(&format!("cannot publish /diagnostics: {e}"));
                }
            }
        }
    })
}
