//! `joint_driver`: the real elbow over EtherCAT, with `plant_sim`'s ROS contract (realtime only).
//!
//! ```text
//! joint_driver --ros-args --params-file params/joint_driver.yaml -r __ns:=/elbow -p interface:=eth1
//! ```
//!
//! Publishes `joint_states`, `chamber_a/pressure`, `chamber_b/pressure`, `supply/pressure`,
//! `hydraulic_state` (what is measured; NaN for what the bus does not carry) each 1 kHz cycle; takes
//! `valve_command` and the latched `estop`; serves `~/reset` and the lifecycle services; the
//! `safety.*` parameters feed the same `ActuatorGuard` as the simulator. The bus layout is the
//! read-only `bus.*` group (docs/decisions/0009). Lifecycle: configure = open the interface, scan,
//! compare identities, map the PDOs; activate = OP and arm; deactivate, a fault and shutdown =
//! 0 V and enable off first, then leave OP. A wrong working counter, a lost or late frame, or a
//! SubDevice out of OP latches a bus fault (0 V, enable off from the next frame), counted on
//! `/diagnostics`; `~/reset` re-scans and re-arms.

use anyhow::{anyhow, Context as _};
use joint_driver::bus::{self, Bus, BusError, ScanPolicy};
use joint_driver::core::{DriverCore, Reading};
use limbact_ethercat_layout::BusLayout;
use limbact_hydraulics::{Measurement, Mechanics, PlantOutputs};
use limbact_msgs::builtin_interfaces::Time;
use limbact_msgs::lifecycle_msgs::{Transition as T, TransitionEvent};
use limbact_msgs::limbact_interfaces::{HydraulicState, ValveCommand};
use limbact_msgs::sensor_msgs::{FluidPressure, JointState};
use limbact_msgs::std_msgs::Bool;
use limbact_node::convert::{self, JointNames};
use limbact_node::lifecycle;
use limbact_node::shutdown::Stop;
use limbact_node::spec::FieldMeta;
use limbact_node::stamps::ns_from_time;
use limbact_node::topics;
use limbact_node::TimeMode;
use limbact_param_doc::ParamChoice;
use limbact_params::ParamValue;
use limbact_ros::diagnostics::{Level, Status};
use limbact_ros::qos::TopicQos;
use limbact_ros::spec::{ParamSpec, ParamSpecSet, RuleError};
use limbact_ros::RosNode;
use limbact_safety::GuardParams;
use ros2_client::Publisher;
use std::process::ExitCode;
use std::sync::atomic::Ordering;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// Any error of a library (typed or text) as an `anyhow` error that keeps its message.
trait OrMsg<T> {
    fn or_msg(self) -> anyhow::Result<T>;
}

impl<T, E: std::fmt::Display> OrMsg<T> for Result<T, E> {
    fn or_msg(self) -> anyhow::Result<T> {
        self.map_err(|e| anyhow!("{e}"))
    }
}

/// Why configure or activate was refused.
#[derive(Debug, thiserror::Error)]
enum ArmError {
    #[error(transparent)]
    Bus(#[from] BusError),
    #[error("{0}")]
    Guard(String),
}

/// The `bus.*` parameters of the file, declared read-only as they are.
type BusValues = Vec<(String, ParamValue)>;

/// The `--params-file` arguments and the namespace, read before the node starts: the `bus` group's
/// names depend on the rig, so they are declared from the file (read-only). `None` when no file
/// has a bus group and the node only prints its parameters (`--print-params`).
fn bus_from_args(args: &[String]) -> anyhow::Result<Option<(BusLayout, BusValues)>> {
    let mut files = Vec::new();
    let mut ns = "/".to_string();
    let mut it = args.iter();
    let print_only = args.iter().any(|a| a.starts_with("--print-params"));
    while let Some(a) = it.next() {
        if a == "--params-file" {
            let p = it.next().context("--params-file needs a file")?;
            files.push(limbact_params::ParamsFile::load(p).or_msg()?);
        } else if let Some(n) = a.strip_prefix("__ns:=") {
            ns = n.to_string();
        }
    }
    let fq = format!("{}/joint_driver", ns.trim_end_matches('/'));
    let Some(file) = files
        .iter()
        .rev()
        .find(|f| f.for_node(&fq).contains_key("bus"))
    else {
        if print_only {
            return Ok(None);
        }
        return Err(anyhow!(
            "no --params-file has a bus group for {fq} (see params/joint_driver.yaml)"
        ));
    };
    let layout = BusLayout::from_params_file(file, &fq).or_msg()?;
    let typed = file.typed_for_node(&fq).or_msg()?;
    let bus_values = typed
        .into_iter()
        .filter(|(k, _)| k.starts_with("bus."))
        .collect();
    Ok(Some((layout, bus_values)))
}

fn spec(bus_values: &[(String, ParamValue)]) -> anyhow::Result<ParamSpecSet> {
    // the spellings come from the enums (their ParamDoc/serde names), not typed here again
    let realtime = TimeMode::Realtime.serde_name();
    let mechanics = Mechanics::choices();
    let mechanics: Vec<&str> = mechanics.iter().map(String::as_str).collect();
    let mut set = ParamSpecSet::new()
        .param(ParamSpec::string("interface", "eth0").read_only().describe("network interface of the EtherCAT segment (raw socket: CAP_NET_RAW)"))
        .param(ParamSpec::string("time_mode", realtime.clone()).choices(&[realtime.as_str()]).read_only().describe("realtime only: the driver runs on the wall clock (the parameter exists so that a launch file passing time_mode works unchanged)"))
        .param(limbact_node::realtime::thread_priority_spec())
        .param(ParamSpec::double("period_s", 1.0e-3).unit("s").range(2.5e-4, 0.01).read_only().describe("process-data cycle"))
        .param(ParamSpec::double("frame_deadline_s", 0.9e-3).unit("s").range(1e-4, 1.0).read_only().describe("a process-data frame not back within this is a lost frame: bus fault; below period_s, the very next frame carries 0 V and enable off (Stop 0 within 2 cycles, docs/decisions/0009)"))
        .param(ParamSpec::double("frame_timeout_s", 0.1).unit("s").range(1e-3, 5.0).read_only().describe("how long a frame of the scan and configure is waited for before it is sent again (a lost cyclic frame is judged by frame_deadline_s)"))
        .param(ParamSpec::integer("frame_resends", 3).int_range(0, 100).read_only().describe("how many times a frame of the scan and configure is sent again before that scan fails"))
        .param(ParamSpec::integer("scan_attempts", 4).int_range(1, 100).read_only().describe("whole scans (INIT → OP) tried at configure and ~/reset before the bus is refused (a frame lost beyond its resends, a state change late)"))
        .param(ParamSpec::double("configure_timeout_s", 8.0).unit("s").range(0.1, 60.0).read_only().describe("all scan attempts of one configure or ~/reset end within this; leaving OP gets a quarter of it"))
        .param(ParamSpec::double("velocity_filter_hz", 250.0).unit("Hz").range(0.0, 5000.0).read_only().describe("velocities: backward difference of the encoder angles, then a first-order low-pass at this cutoff (0 = none)"))
        .param(ParamSpec::string("joint_prefix", "elbow_").read_only().describe("joint names in joint_states are <prefix>actuator and <prefix>load"))
        .param(ParamSpec::string("mechanics", Mechanics::Seha.serde_name()).choices(&mechanics).read_only().describe("seha: load torque k·(q_act − q_load); rigid: load torque = V_r·(p_A − p_B)"))
        .param(ParamSpec::double("actuator.displacement_m3_per_rad", 1.0e-5).unit("m³/rad").range(1e-9, 1e-2).read_only().describe("V_r, for the actuator torque V_r·(p_A − p_B) (eq. 11)"))
        .param(ParamSpec::double("spring.stiffness_nm_per_rad", 250.0).unit("N·m/rad").range(0.0, 1e6).read_only().describe("k of the SEHA spring (eq. 14)"))
        .param(ParamSpec::bool("autostart", true).read_only().describe("configure and activate at start and re-arm on ~/reset; false: wait for `ros2 lifecycle set … configure/activate`"));
    for s in
        limbact_node::spec::group_specs("safety", &GuardParams::default(), &FieldMeta::default())
            .or_msg()?
    {
        set = set.param(s);
    }
    for (name, value) in bus_values {
        set = set.param(
            ParamSpec::new(name.clone(), value.clone())
                .read_only()
                .describe("bus layout (docs/decisions/0009)"),
        );
    }
    // a process-data frame is abandoned at its deadline, before ethercrab would send it again
    let set = set.rule_less_than("frame_deadline_s", "frame_timeout_s");
    Ok(set.rule("safety limits consistent", |v| {
        v.deserialize_group::<GuardParams>("safety")?
            .validate()
            .map_err(RuleError::refused)
    }))
}

fn main() -> ExitCode {
    match run() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("joint_driver: {e:#}");
            ExitCode::FAILURE
        }
    }
}

/// What the cycle thread hands to the node loop each cycle.
struct CycleSample {
    stamp: Time,
    reading: Reading,
    u_v: f64,
}

/// Shared between the node loop (commands, e-stop, lifecycle) and the cycle thread.
struct Shared {
    core: DriverCore,
    bus: Option<Bus>,
    /// the lifecycle state the cycle thread acts on
    state: u8,
    stats: CycleStats,
    last_bus_error: String,
    fault_cycle: Option<u64>,
}

#[derive(Default)]
struct CycleStats {
    round_trips_us: Vec<f64>,
    cycle_times_us: Vec<f64>,
    overruns: u64,
}

fn percentile(v: &mut [f64], q: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * q).round() as usize]
}

fn now_ns() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_nanos() as u64)
        .unwrap_or(0)
}

fn time_of(ns: u64) -> Time {
    Time {
        sec: (ns / 1_000_000_000) as i32,
        nanosec: (ns % 1_000_000_000) as u32,
    }
}

/// The 1 kHz cycle: outputs from the guard, one process-data exchange, inputs decoded, the
/// exchange judged; runs on its own thread at the node's real-time priority.
fn spawn_cycle(
    shared: Arc<Mutex<Shared>>,
    period: Duration,
    deadline: Duration,
    tx: tokio::sync::mpsc::UnboundedSender<CycleSample>,
    stop: Stop,
) -> anyhow::Result<()> {
    std::thread::Builder::new()
        .name("joint_driver-cycle".into())
        .spawn(move || {
            let mut next = Instant::now() + period;
            let mut last_start: Option<Instant> = None;
            let mut reading = Reading::default();
            let period_ns = period.as_nanos() as u64;
            let mut last_command_ns: Option<u64> = None;
            loop {
                let now = Instant::now();
                if next > now {
                    std::thread::sleep(next - now);
                }
                next += period;
                let now = Instant::now();
                if now > next {
                    let behind = (now - next).as_nanos() / period.as_nanos().max(1) + 1;
                    next += period * behind as u32;
                }
                let start = Instant::now();
                let Ok(mut guard) = shared.lock() else { return };
                let sh = &mut *guard;
                if let Some(t) = last_start {
                    sh.stats.cycle_times_us.push((start - t).as_secs_f64() * 1e6);
                    if start - t > period * 2 {
                        sh.stats.overruns += 1;
                    }
                }
                last_start = Some(start);
                let Some(bus) = sh.bus.as_mut() else {
                    if stop.now().is_some() {
                        return; // no bus to leave
                    }
                    last_command_ns = None;
                    continue;
                };
                let t_ns = now_ns();
                // a cycle more than 1.5 periods after the previous one: the driver itself did not
                // run (a stall of the host), so no state went out that a controller could have
                // answered; that time does not age the command (decision 0010, "own stalls")
                if let Some(prev) = last_command_ns.replace(t_ns) {
                    let scheduled = prev + period_ns;
                    if t_ns > scheduled + period_ns / 2 {
                        sh.core.guard.own_stall(scheduled, t_ns);
                    }
                }
                let out = sh.core.command(&reading, &mut bus.outputs, t_ns);
                let x = bus.exchange(deadline);
                if let Ok(e) = &x {
                    sh.stats.round_trips_us.push(e.round_trip.as_secs_f64() * 1e6);
                }
                let t_ns = now_ns();
                if sh.core.judge(&x) {
                    sh.fault_cycle = Some(sh.core.counters.cycles);
                    if let Some(f) = &sh.core.bus_fault {
                        sh.last_bus_error = f.to_string();
                        eprintln!(
                            "joint_driver: bus fault at cycle {}: {f}; 0 V and enable off from the next frame",
                            sh.core.counters.cycles
                        );
                    }
                }
                reading = sh.core.decode(&bus.inputs, t_ns);
                let _ = tx.send(CycleSample {
                    stamp: time_of(t_ns),
                    reading,
                    u_v: out.u_v,
                });
                if stop.now().is_some() {
                    // shutdown (SIGINT/SIGTERM): 0 V and enable off first, then leave OP
                    if let Some(b) = sh.bus.take() {
                        sh.core.guard.deactivate();
                        let _ = b.shutdown(deadline, Duration::from_secs(1));
                    }
                    return;
                }
            }
        })
        .context("cannot start the cycle thread")?;
    Ok(())
}

struct Outputs {
    joints: Publisher<JointState>,
    chamber_a: Publisher<FluidPressure>,
    chamber_b: Publisher<FluidPressure>,
    supply: Publisher<FluidPressure>,
    hydraulic: Publisher<HydraulicState>,
}

fn run() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let bus = bus_from_args(&args)?;
    let bus_values = bus.as_ref().map(|b| b.1.clone()).unwrap_or_default();
    let (mut node, own) =
        RosNode::from_command_line("joint_driver", "/", spec(&bus_values)?).or_msg()?;
    if let Some(a) = own.first() {
        return Err(anyhow!(
            "unknown argument '{a}' (joint_driver takes only ROS arguments after --ros-args)"
        ));
    }
    let (layout, _) = bus.context("no bus layout")?;
    let params = node.params().clone();
    let interface = params.str("interface").or_msg()?;
    let period = Duration::from_secs_f64(params.f64("period_s").or_msg()?);
    let deadline = Duration::from_secs_f64(params.f64("frame_deadline_s").or_msg()?);
    let configure_timeout = Duration::from_secs_f64(params.f64("configure_timeout_s").or_msg()?);
    let scan_policy = ScanPolicy {
        frame_timeout: Duration::from_secs_f64(params.f64("frame_timeout_s").or_msg()?),
        frame_resends: usize::try_from(params.i64("frame_resends").or_msg()?)
            .context("frame_resends")?,
        attempts: u32::try_from(params.i64("scan_attempts").or_msg()?).context("scan_attempts")?,
        budget: configure_timeout,
    };
    let release_budget = configure_timeout / 4;
    let names = JointNames::with_prefix(&params.str("joint_prefix").or_msg()?);
    let rigid = Mechanics::from_serde_name(&params.str("mechanics").or_msg()?)? == Mechanics::Rigid;
    let vr = params.f64("actuator.displacement_m3_per_rad").or_msg()?;
    let k_spring = params.f64("spring.stiffness_nm_per_rad").or_msg()?;
    let autostart = params.bool("autostart").or_msg()?;
    let core = DriverCore::new(
        &layout,
        params
            .values()
            .deserialize_group::<GuardParams>("safety")
            .or_msg()?,
        params.f64("velocity_filter_hz").or_msg()?,
        vr,
    )?;
    // SIGINT/SIGTERM: the runner's one shutdown path (decision 0019)
    let stop = limbact_node::shutdown::install().context("SIGINT/SIGTERM handling")?;

    let qos = TimeMode::Realtime.stream_publisher_qos();
    let outputs = Outputs {
        joints: node.publisher(topics::JOINT_STATES, qos).or_msg()?,
        chamber_a: node.publisher(topics::CHAMBER_A_PRESSURE, qos).or_msg()?,
        chamber_b: node.publisher(topics::CHAMBER_B_PRESSURE, qos).or_msg()?,
        supply: node.publisher(topics::SUPPLY_PRESSURE, qos).or_msg()?,
        hydraulic: node.publisher(topics::HYDRAULIC_STATE, qos).or_msg()?,
    };
    let commands = node
        .subscription::<ValveCommand>(
            topics::VALVE_COMMAND,
            TimeMode::Realtime.control_input_qos(),
        )
        .or_msg()?;
    let estop = node
        .subscription::<Bool>(topics::ESTOP, TopicQos::Latched)
        .or_msg()?;
    // a reset after a bus fault leaves OP and scans again: answered within both budgets
    let (_reset_server, resets) = limbact_node::reset::serve_reset_answering_within(
        &mut node,
        configure_timeout + release_budget + Duration::from_secs(2),
    )
    .or_msg()?;
    let (_lifecycle_server, life_state, lifecycle_requests) =
        lifecycle::serve(&mut node).or_msg()?;
    let events: Publisher<TransitionEvent> = node
        .publisher("~/transition_event", TopicQos::Events)
        .or_msg()?;
    let changes = params.subscribe();
    let diagnostics = node.diagnostics().or_msg()?;
    let logger = node.logger().clone();

    let shared = Arc::new(Mutex::new(Shared {
        core,
        bus: None,
        state: lifecycle::UNCONFIGURED,
        stats: CycleStats::default(),
        last_bus_error: String::new(),
        fault_cycle: None,
    }));
    let take = |label: &str, id: u8, to: u8| {
        let from = life_state.get();
        life_state.set(to);
        let _ = events.publish(lifecycle::event(now_ns(), id, label, from, to));
        logger.info(&format!(
            "lifecycle: {label}: {} → {}",
            lifecycle::state_label(from),
            lifecycle::state_label(to)
        ));
    };
    // configure: open, scan, compare identities, map, OP with outputs 0 (the guard is not armed yet)
    let configure = |sh: &mut Shared| -> Result<(), ArmError> {
        if sh.bus.is_none() {
            let t0 = Instant::now();
            let b = bus::configure(&interface, &layout, &scan_policy)?;
            logger.info(&format!(
                "{interface}: {} SubDevices match the parameters, OP in {:.0} ms ({} scan{})",
                layout.slots.len(),
                t0.elapsed().as_secs_f64() * 1e3,
                b.attempts,
                if b.attempts == 1 {
                    ""
                } else {
                    "s: the earlier ones hit a lost frame or a late state change"
                }
            ));
            sh.bus = Some(b);
        }
        Ok(())
    };
    // leave OP: 0 V and enable off first
    let release = |sh: &mut Shared| {
        sh.core.guard.deactivate();
        if let Some(b) = sh.bus.take() {
            if let Err(e) = b.shutdown(deadline, release_budget) {
                logger.warn(&format!("leaving OP: {e}"));
            }
        }
    };
    let arm = |sh: &mut Shared| -> Result<(), ArmError> {
        if life_state.get() == lifecycle::UNCONFIGURED {
            configure(sh)?;
            take("configure", T::TRANSITION_CONFIGURE, lifecycle::INACTIVE);
        }
        if life_state.get() == lifecycle::INACTIVE {
            configure(sh)?;
            sh.core
                .guard
                .activate(now_ns())
                .map_err(|e| ArmError::Guard(e.to_string()))?;
            take("activate", T::TRANSITION_ACTIVATE, lifecycle::ACTIVE);
        }
        Ok(())
    };
    if autostart {
        let mut sh = shared.lock().map_err(|_| anyhow!("poisoned"))?;
        if let Err(err) = arm(&mut sh) {
            logger.error(&format!("configure refused: {err}"));
            eprintln!("joint_driver: configure refused: {err}");
            return Err(anyhow!("configure refused: {err}"));
        }
    }
    let (tx, mut rx) = tokio::sync::mpsc::unbounded_channel();
    spawn_cycle(shared.clone(), period, deadline, tx, stop.clone())?;
    // after the cycle and EtherCAT TX/RX threads exist: every thread of the process at SCHED_FIFO
    let scheduling = limbact_node::realtime::schedule_node(
        TimeMode::Realtime,
        params.i64("thread_priority").or_msg()?,
        |m| logger.warn(m),
    );
    logger.info(&format!(
        "{} running on {interface}, period {:.3} ms",
        node.fully_qualified_name(),
        period.as_secs_f64() * 1e3
    ));

    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_time()
        .build()
        .context("tokio runtime")?;
    runtime.block_on(async {
        let mut last_diag = Instant::now();
        let mut undecodable = 0u64;
        let mut last_error = String::new();
        let mut last_sample: Option<CycleSample> = None;
        loop {
            tokio::select! {
                // the stop first: the cycle thread ends on the same request, and its closed channel
                // must not be read as a failure
                biased;
                signal = stop.requested() => {
                    logger.info(&format!("shutting down on {signal}: 0 V and enable off, then leaving OP"));
                    // the cycle thread sees the same request: its last frames carry 0 V and enable
                    // off, then it leaves OP and ends (its channel closes)
                    let _ = tokio::time::timeout(release_budget + Duration::from_secs(1), async {
                        while rx.recv().await.is_some() {}
                    })
                    .await;
                    if let Some((id, label, goal)) = lifecycle::shutdown_from(life_state.get()) {
                        take(label, id, goal);
                    }
                    tokio::time::sleep(limbact_node::shutdown::LINGER).await;
                    return Ok(());
                },
                taken = commands.async_take() => match taken {
                    Ok((cmd, _)) => match ns_from_time(&cmd.header.stamp) {
                        Some(s) => {
                            let mut sh = shared.lock().map_err(|_| anyhow!("poisoned"))?;
                            if let Err(reason) = sh.core.guard.offer(now_ns(), s, cmd.u_v) {
                                last_error = format!("valve_command {} V dropped: {reason:?}", cmd.u_v);
                            }
                            // the controller's last command before a controlled stop (decision 0010)
                            if cmd.header.frame_id == topics::CONTROLLED_STOP_FRAME_ID && sh.core.guard.end_of_commands(s) {
                                logger.info("the valve's controller stopped cleanly (its last command said so): 0 V until the next controller's commands, nothing latched");
                            }
                        }
                        None => { undecodable += 1; last_error = format!("valve_command with an invalid stamp {:?}", cmd.header.stamp); }
                    },
                    Err(err) => { undecodable += 1; last_error = format!("valve_command: {err:?}"); }
                },
                msg = estop.async_take() => if let Ok((b, _)) = msg {
                    let mut sh = shared.lock().map_err(|_| anyhow!("poisoned"))?;
                    sh.core.guard.set_estop(b.data);
                    if b.data { logger.error("e-stop pressed: safe state latched"); }
                },
                s = rx.recv() => {
                    let Some(s) = s else {
                        if stop.now().is_some() {
                            continue; // the stop arm takes it from here
                        }
                        return Err(anyhow!("the cycle thread ended"));
                    };
                    let r = s.reading;
                    let torque_act = vr * (r.chamber_pressure_a_pa - r.chamber_pressure_b_pa);
                    let load_torque = if rigid { torque_act } else { k_spring * (r.q_act_rad - r.q_load_rad) };
                    let t = ns_from_time(&s.stamp).unwrap_or(0) as f64 * 1e-9;
                    let m = Measurement {
                        time_s: t,
                        q_act_rad: r.q_act_rad,
                        q_load_rad: r.q_load_rad,
                        qd_act_rad_s: r.qd_act_rad_s,
                        qd_load_rad_s: r.qd_load_rad_s,
                        chamber_pressure_a_pa: r.chamber_pressure_a_pa,
                        chamber_pressure_b_pa: r.chamber_pressure_b_pa,
                        supply_pressure_pa: r.supply_pressure_pa,
                        torque_spring_nm: if rigid { 0.0 } else { load_torque },
                    };
                    let truth = PlantOutputs {
                        time_s: t,
                        u_v: s.u_v,
                        spool_position_m: r.spool_position_m.unwrap_or(f64::NAN),
                        spool_velocity_m_s: f64::NAN,
                        valve_flow_a_m3_s: f64::NAN,
                        valve_flow_b_m3_s: f64::NAN,
                        port_pressure_a_pa: f64::NAN,
                        port_pressure_b_pa: f64::NAN,
                        chamber_pressure_a_pa: r.chamber_pressure_a_pa,
                        chamber_pressure_b_pa: r.chamber_pressure_b_pa,
                        supply_pressure_pa: r.supply_pressure_pa,
                        q_act_rad: r.q_act_rad,
                        qd_act_rad_s: r.qd_act_rad_s,
                        q_load_rad: r.q_load_rad,
                        qd_load_rad_s: r.qd_load_rad_s,
                        torque_act_nm: torque_act,
                        torque_spring_nm: if rigid { 0.0 } else { load_torque },
                        // what the transducers see: the lower chamber; below 0 gauge it cavitates
                        // for certain (the driver does not know the tank line's pressure)
                        min_pressure_pa: r.chamber_pressure_a_pa.min(r.chamber_pressure_b_pa),
                        cavitation: r.chamber_pressure_a_pa.min(r.chamber_pressure_b_pa) < 0.0,
                        actuator_stuck: false,
                        load_stuck: false,
                    };
                    let _ = outputs.chamber_a.publish(convert::fluid_pressure(r.chamber_pressure_a_pa, 0.0, "chamber_a", s.stamp));
                    let _ = outputs.chamber_b.publish(convert::fluid_pressure(r.chamber_pressure_b_pa, 0.0, "chamber_b", s.stamp));
                    let _ = outputs.joints.publish(convert::joint_state(&m, torque_act, load_torque, &names, s.stamp));
                    let _ = outputs.hydraulic.publish(convert::hydraulic_state(&truth, s.stamp));
                    let _ = outputs.supply.publish(convert::fluid_pressure(r.supply_pressure_pa, 0.0, "supply", s.stamp));
                    last_sample = Some(s);
                    // the guard or a bus fault disarmed an active node: say so
                    let sh = shared.lock().map_err(|_| anyhow!("poisoned"))?;
                    if life_state.get() == lifecycle::ACTIVE && (!sh.core.guard.is_active() || sh.core.bus_fault.is_some()) {
                        let why = sh.core.bus_fault.as_ref().map(|f| f.to_string()).or_else(|| sh.core.guard.latched().map(|f| f.to_string())).unwrap_or_else(|| "disarmed".into());
                        drop(sh);
                        logger.error(&format!("safe state: {why}"));
                        take("deactivate", T::TRANSITION_DEACTIVATE, lifecycle::INACTIVE);
                    }
                },
            }
            while let Ok(change) = changes.try_recv() {
                if let Ok(g) = change.values.deserialize_group::<GuardParams>("safety") {
                    if let Ok(mut sh) = shared.lock() { sh.core.guard.set_params(g); }
                }
            }
            while let Ok(request) = lifecycle_requests.try_recv() {
                let mut sh = shared.lock().map_err(|_| anyhow!("poisoned"))?;
                let ok = match request.goal {
                    lifecycle::INACTIVE if life_state.get() == lifecycle::UNCONFIGURED => configure(&mut sh).map_err(|e| logger.error(&format!("configure refused: {e}"))).is_ok(),
                    lifecycle::ACTIVE => configure(&mut sh).and_then(|()| sh.core.guard.activate(now_ns()).map_err(|e| ArmError::Guard(e.to_string()))).map_err(|e| logger.warn(&format!("activate refused: {e}"))).is_ok(),
                    lifecycle::INACTIVE => { sh.core.guard.deactivate(); true }
                    _ => { release(&mut sh); true }
                };
                sh.state = request.goal;
                drop(sh);
                if ok { take(request.label, request.transition_id, request.goal); }
                request.done(ok);
            }
            // `~/reset`: the requests queued now get one reset and its answer; those that come in
            // while it runs (a client asking again) get the same answer
            let mut waiting: Vec<_> = std::iter::from_fn(|| resets.try_recv().ok()).collect();
            if !waiting.is_empty() {
                let t0 = Instant::now();
                let mut sh = shared.lock().map_err(|_| anyhow!("poisoned"))?;
                let reset = sh.core.guard.reset();
                if sh.core.bus_fault.is_some() {
                    // after a bus fault: leave OP, scan again, compare identities again
                    release(&mut sh);
                    sh.core.reset_bus();
                }
                if life_state.get() == lifecycle::ACTIVE {
                    take("deactivate", T::TRANSITION_DEACTIVATE, lifecycle::INACTIVE);
                }
                let armed = reset.map_err(|e| ArmError::Guard(e.to_string())).and_then(|()| if autostart { arm(&mut sh) } else { configure(&mut sh) });
                drop(sh);
                let (ok, message) = match armed {
                    Ok(()) => (true, format!("reset: {}", lifecycle::state_label(life_state.get()))),
                    Err(reason) => {
                        logger.error(&format!("reset refused after {:.0} ms: {reason}", t0.elapsed().as_secs_f64() * 1e3));
                        (false, format!("reset refused: {reason}"))
                    }
                };
                waiting.extend(std::iter::from_fn(|| resets.try_recv().ok()));
                for request in waiting {
                    request.done(ok, message.clone());
                }
            }
            if last_diag.elapsed() >= Duration::from_secs(1) {
                last_diag = Instant::now();
                let mut sh = shared.lock().map_err(|_| anyhow!("poisoned"))?;
                let mut rtt = std::mem::take(&mut sh.stats.round_trips_us);
                let mut cyc = std::mem::take(&mut sh.stats.cycle_times_us);
                let c = sh.core.counters.clone();
                let g = sh.core.guard.counters();
                let (level, message) = match (&sh.core.bus_fault, sh.core.guard.latched(), life_state.get()) {
                    (Some(f), _, _) => (Level::Error, format!("bus fault latched: {f}")),
                    (None, Some(f), _) => (Level::Error, format!("safe state latched: {f}")),
                    (None, None, lifecycle::ACTIVE) => (Level::Ok, "armed".to_string()),
                    (None, None, s) => (Level::Warn, format!("{} (safe state)", lifecycle::state_label(s))),
                };
                let status = Status::new(level, "actuator", message)
                    .value("lifecycle_state", lifecycle::state_label(life_state.get()))
                    .value("interface", &interface)
                    .value("cycles", c.cycles)
                    .value("cycle_time_p50_us", format!("{:.1}", percentile(&mut cyc, 0.5)))
                    .value("cycle_time_p99_us", format!("{:.1}", percentile(&mut cyc, 0.99)))
                    .value("round_trip_p50_us", format!("{:.1}", percentile(&mut rtt, 0.5)))
                    .value("round_trip_p99_us", format!("{:.1}", percentile(&mut rtt, 0.99)))
                    .value("lost_frames", c.lost_frames)
                    .value("stray_replies", sh.bus.as_ref().map_or(0, |b| b.tx_rx.stray.load(Ordering::Relaxed)))
                    .value("send_errors", sh.bus.as_ref().map_or(0, |b| b.tx_rx.send_errors.load(Ordering::Relaxed)))
                    .value("working_counter_errors", c.working_counter_errors)
                    .value("not_op_cycles", c.not_op_cycles)
                    .value("bus_faults", c.bus_faults)
                    .value("last_bus_fault", &sh.last_bus_error)
                    .value("bus_fault_cycle", sh.fault_cycle.map(|x| x.to_string()).unwrap_or_default())
                    .value("loop_overruns", sh.stats.overruns)
                    .value("last_fault", sh.core.guard.latched().map(|f| f.to_string()).unwrap_or_default())
                    .value("dropped_commands", g.dropped() + undecodable)
                    .value("own_stalls_excused", g.own_stalls)
                    .value("limit_hits", g.limit_hits())
                    .value("faults", g.faults)
                    .value("valve_command_v", last_sample.as_ref().map_or(f64::NAN, |s| s.u_v))
                    .value("last_error", &last_error)
                    .value("scheduling", scheduling.describe());
                drop(sh);
                if let Err(e) = diagnostics.publish([status]) {
                    logger.warn(&format!("cannot publish /diagnostics: {e}"));
                }
            }
        }
    })
}
