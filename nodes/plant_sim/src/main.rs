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

use limbact_graph::convert::{self, JointNames};
use limbact_graph::spec::{doc, spec_for, values_as, Change, Doc};
use limbact_graph::stamps::{ns_from_time, period_ns, stamp_of_period};
use limbact_graph::{time_mode_spec, topics, TimeMode};
use limbact_hydraulics::{Mechanics, Plant, PlantParams};
use limbact_msgs::builtin_interfaces::Time;
use limbact_msgs::limbact_interfaces::{HydraulicState, ValveCommand};
use limbact_msgs::rosgraph_msgs::Clock;
use limbact_msgs::sensor_msgs::{FluidPressure, JointState};
use limbact_ros::diagnostics::{Level, Status};
use limbact_ros::qos::TopicQos;
use limbact_ros::spec::{ParamSpec, ParamSpecSet};
use limbact_ros::RosNode;
use ros2_client::Publisher;
use std::process::ExitCode;
use std::time::{Duration, Instant};

const DOCS: &[Doc] = &[
    doc("mechanics", "seha (two bodies and the torsion spring) or rigid (one body, for the MB controller); applied at the next reset", Change::Live),
    doc("load", "free, or blocked (q_load held at 0; rigid: both held); applied at the next reset", Change::Live),
    doc("supply_pressure_pa", "P_S, supply (accumulator) pressure, gauge", Change::ReadOnly),
    doc("tank_pressure_pa", "P_T, tank pressure, gauge", Change::ReadOnly),
    doc("fluid.", "fluid", Change::ReadOnly),
    doc("valve.underlap_m", "d_1..d_4, underlaps of P→A, A→T, B→T, P→B (eqs. 3–6)", Change::ReadOnly),
    doc("valve.", "proportional valve", Change::ReadOnly),
    doc("actuator.friction.", "actuator Stribeck friction (eq. 13)", Change::ReadOnly),
    doc("actuator.", "vane actuator", Change::ReadOnly),
    doc("hose.", "each of the two hoses", Change::ReadOnly),
    doc("load_body.friction.", "load Stribeck friction (eq. 13)", Change::ReadOnly),
    doc("load_body.", "load (exoskeleton and forearm)", Change::ReadOnly),
    doc("spring.", "SEHA torsion spring", Change::ReadOnly),
    doc("sensors.noise_enabled", "seeded sensor noise on/off; applied at the next reset", Change::Live),
    doc("sensors.", "sensors", Change::ReadOnly),
    doc("integration.", "fixed-step RK4 integration", Change::ReadOnly),
];

fn spec() -> Result<ParamSpecSet, String> {
    spec_for(
        &PlantParams::default(),
        DOCS,
        &[("mechanics", &["seha", "rigid"]), ("load", &["free", "blocked"])],
        vec![
            time_mode_spec(),
            ParamSpec::double("period_s", 1.0e-3).unit("s").range(1.0e-4, 0.1).read_only().describe("controller period T: one state sample per period"),
            ParamSpec::string("joint_prefix", "elbow_").read_only().describe("joint names in joint_states are <prefix>actuator and <prefix>load"),
            ParamSpec::double("lockstep_republish_s", 0.05)
                .unit("s")
                .range(0.001, 10.0)
                .live()
                .describe("lockstep: while waiting for the current period's command, re-publish the state this often"),
        ],
        |p: &PlantParams| p.validate().map_err(|e| e.to_string()),
    )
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
        publish(&self.hydraulic, s.hydraulic.clone(), "hydraulic_state")?;
        publish(&self.supply, s.supply.clone(), "supply/pressure")?;
        publish(&self.chamber_a, s.chamber_a.clone(), "chamber_a/pressure")?;
        publish(&self.chamber_b, s.chamber_b.clone(), "chamber_b/pressure")?;
        publish(&self.joints, s.joints.clone(), "joint_states")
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
    dropped_commands: u64,
    stale_commands: u64,
    missed_periods: u64,
    latencies_us: Vec<f64>,
    last_error: String,
}

fn percentile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    sorted[((sorted.len() - 1) as f64 * q).round() as usize]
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
    let period_s = params.f64("period_s")?;
    let period = period_ns(period_s)?;
    let names = JointNames::with_prefix(&params.str("joint_prefix")?);
    let mut plant = Plant::new(values_as(&params.values(), &PlantParams::default())?)
        .map_err(|e| e.to_string())?;

    let outputs = Outputs {
        joints: node
            .publisher(topics::JOINT_STATES, TopicQos::StatePublisher)
            .map_err(|e| e.to_string())?,
        chamber_a: node
            .publisher(topics::CHAMBER_A_PRESSURE, TopicQos::StatePublisher)
            .map_err(|e| e.to_string())?,
        chamber_b: node
            .publisher(topics::CHAMBER_B_PRESSURE, TopicQos::StatePublisher)
            .map_err(|e| e.to_string())?,
        supply: node
            .publisher(topics::SUPPLY_PRESSURE, TopicQos::StatePublisher)
            .map_err(|e| e.to_string())?,
        hydraulic: node
            .publisher(topics::HYDRAULIC_STATE, TopicQos::StatePublisher)
            .map_err(|e| e.to_string())?,
        clock: match time_mode {
            TimeMode::Lockstep => Some(node.clock_publisher().map_err(|e| e.to_string())?),
            TimeMode::Realtime => None,
        },
    };
    // lockstep must not lose a command: reliable with history; realtime wants the newest only
    let command_qos = match time_mode {
        TimeMode::Lockstep => TopicQos::RecorderSubscription,
        TimeMode::Realtime => TopicQos::ControlSubscription,
    };
    let commands = node
        .subscription::<ValveCommand>(topics::VALVE_COMMAND, command_qos)
        .map_err(|e| e.to_string())?;
    let (_reset_server, resets) = limbact_graph::reset::serve_reset(&mut node)?;
    let changes = params.subscribe();
    let diagnostics = node.diagnostics().map_err(|e| e.to_string())?;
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
        let mut latest_u = 0.0;
        let mut tick = tokio::time::interval(Duration::from_nanos(period));
        tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
        let stamp_now = |k: u64, node_clock: &limbact_ros::clock::NodeClock| match time_mode {
            TimeMode::Lockstep => stamp_of_period(k, period),
            TimeMode::Realtime => node_clock.now(),
        };
        let node_clock = node.clock().clone();
        let mut current = sample(&mut plant, &names, stamp_now(0, &node_clock));
        let mut published_at = Instant::now();
        outputs.publish(&current)?;
        let mut answered = false;
        loop {
            let republish = Duration::from_secs_f64(params.f64("lockstep_republish_s").unwrap_or(0.05));
            tokio::select! {
                taken = commands.async_take() => {
                    let (cmd, _info) = match taken {
                        Ok(c) => c,
                        Err(e) => { stats.dropped_commands += 1; stats.last_error = format!("valve_command: {e:?}"); continue; }
                    };
                    if !cmd.u_v.is_finite() {
                        stats.dropped_commands += 1;
                        stats.last_error = format!("valve_command u_v = {} dropped", cmd.u_v);
                        continue;
                    }
                    if cmd.header.stamp != current.stamp {
                        stats.stale_commands += 1;
                        continue;
                    }
                    match time_mode {
                        TimeMode::Lockstep => {
                            plant.advance(cmd.u_v, period_s).map_err(|e| e.to_string())?;
                            period_index += 1;
                            stats.periods += 1;
                            current = sample(&mut plant, &names, stamp_now(period_index, &node_clock));
                            published_at = Instant::now();
                            outputs.publish(&current)?;
                        }
                        TimeMode::Realtime => {
                            if !answered {
                                stats.latencies_us.push(published_at.elapsed().as_secs_f64() * 1e6);
                                answered = true;
                            }
                            latest_u = cmd.u_v;
                        }
                    }
                }
                _ = tokio::time::sleep(republish), if time_mode == TimeMode::Lockstep => {
                    outputs.publish(&current)?;
                }
                _ = tick.tick(), if time_mode == TimeMode::Realtime => {
                    if !answered && period_index > 0 {
                        stats.missed_periods += 1;
                    }
                    plant.advance(latest_u, period_s).map_err(|e| e.to_string())?;
                    period_index += 1;
                    stats.periods += 1;
                    current = sample(&mut plant, &names, stamp_now(period_index, &node_clock));
                    published_at = Instant::now();
                    answered = false;
                    outputs.publish(&current)?;
                }
            }

            while let Ok(change) = changes.try_recv() {
                logger.info(&format!("parameters changed: {} (plant parameters take effect at the next reset)", change.changed.join(", ")));
            }
            while let Ok(request) = resets.try_recv() {
                match values_as::<PlantParams>(&params.values(), &PlantParams::default()).map_err(|e| e.to_string()).and_then(|p| Plant::new(p).map_err(|e| e.to_string())) {
                    Ok(fresh) => {
                        plant = fresh;
                        latest_u = 0.0;
                        // the stamp of the current period stays: time never runs backwards
                        current = sample(&mut plant, &names, current.stamp);
                        outputs.publish(&current)?;
                        logger.info(&format!("reset to the initial state ({:?}, load {:?})", plant.params().mechanics, plant.params().load));
                        request.done(true, format!("reset: {:?} mechanics, load {:?}", plant.params().mechanics, plant.params().load));
                    }
                    Err(e) => request.done(false, format!("reset refused: {e}")),
                }
            }
            if last_diagnostics.elapsed() >= Duration::from_secs(1) {
                last_diagnostics = Instant::now();
                let mut lat = std::mem::take(&mut stats.latencies_us);
                lat.sort_by(f64::total_cmp);
                let level = if stats.missed_periods > 0 { Level::Warn } else { Level::Ok };
                let status = Status::new(level, "plant_sim: loop", format!("{:?}, {} periods", time_mode, stats.periods))
                    .value("periods", stats.periods)
                    .value("sim_time_s", ns_from_time(&current.stamp).map_or(f64::NAN, |ns| ns as f64 * 1e-9))
                    .value("missed_periods", stats.missed_periods)
                    .value("dropped_commands", stats.dropped_commands)
                    .value("stale_commands", stats.stale_commands)
                    .value("latency_p50_us", format!("{:.1}", percentile(&lat, 0.5)))
                    .value("latency_p99_us", format!("{:.1}", percentile(&lat, 0.99)))
                    .value("latency_max_us", format!("{:.1}", lat.last().copied().unwrap_or(f64::NAN)))
                    .value("last_error", &stats.last_error);
                if let Err(e) = diagnostics.publish([status]) {
                    logger.warn(&format!("cannot publish /diagnostics: {e}"));
                }
            }
        }
    })
}
