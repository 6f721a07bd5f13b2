//! Benchmarks of the node graph (issue 4, item 5). Not timed tests: every figure is printed next to
//! a baseline measured in the same run, and nothing fails on a number.
//!
//! ```text
//! scripts/build.sh                              # the node executables (the one build), from target/release
//! cargo bench --workspace --bench graph [-- --quick] [-- --realtime-secs 60 --memory-secs 600 --parts 1,2,3,4,5]
//! ```
//!
//! 0. baseline: a bare ros2-client ping-pong (this program re-executed as the pong peer), 2-joint
//!    `JointState` both ways, reliable, flat out (round trips/s, p50/p99) and paced at 1 kHz; and
//!    with a best-effort reader, as the realtime control loops subscribe;
//! 1. lockstep simulated-time rate of plant_sim + torque_controller (mb) + position_controller
//!    (mb_cascade) + the driving probe at T = 1 ms, × real time;
//! 2. realtime (plant_sim at 1 kHz + torque_controller, constant torque reference): state-to-command
//!    latency p50/p99 and missed periods, read from the plant's `/diagnostics` (its own measurement:
//!    state published → command taken, 1-s windows) and cross-checked in the probe (state stamp → the
//!    probe's receipt of the command, every sample);
//! 3. lockstep rate with 1, 2 and 4 joints (/j0../j3) running at the same time;
//! 4. VmHWM / VmRSS (/proc/<pid>/status) of each node over a realtime run of the full cascade;
//! 5. (issue 6) the realtime latency again, without and with 10 extra subscribers on every topic,
//!    side by side: 10 subscriptions per topic in one observer participant, and 10 observer
//!    participants with one subscription per topic each (like 10 `ros2 topic echo` processes), in
//!    a process of their own on the normal scheduler, QoS adapted to the publishers as
//!    `ros2 topic echo` does; with the nodes and the probe at `thread_priority` 50 (the default)
//!    and, for comparison, 0;
//! 6. (issue 13) lockstep rate of the 3-node cascade with a recorder attached (one participant
//!    subscribing to every topic with reliable QoS, as a lockstep recorder must), the three nodes
//!    as separate processes and in `limbact_container` (loop topics in-process, every topic still
//!    on DDS), one after the other in the same run.
//!
//! Every DDS participant runs inside a loopback-only network namespace that this program creates
//! (`limbact_tests::isolate_process`), with `ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`.
//! Options (command line wins over the environment): `--quick` / `LIMBACT_BENCH_QUICK=1` (a few
//! seconds per part), `--realtime-secs` / `LIMBACT_BENCH_REALTIME_S` (default 60),
//! `--memory-secs` / `LIMBACT_BENCH_MEMORY_S` (60), `--lockstep-secs` / `LIMBACT_BENCH_LOCKSTEP_S`
//! (20), `--scaling-secs` / `LIMBACT_BENCH_SCALING_S` (10), `--pingpong-secs` /
//! `LIMBACT_BENCH_PINGPONG_S` (10), `--parts` / `LIMBACT_BENCH_PARTS` (`1,2,3,4,5,6`), `--repeats` /
//! `LIMBACT_BENCH_REPEATS` (part 5: independent graph starts per figure, 5; 1 in quick mode),
//! `--priority` / `LIMBACT_BENCH_PRIORITY` (the `thread_priority` of the realtime runs, 50; 0 runs
//! everything on the normal scheduler, and part 5 then has one block instead of two).

use limbact_msgs::builtin_interfaces::Time;
use limbact_msgs::diagnostic_msgs::DiagnosticArray;
use limbact_msgs::limbact_interfaces::{PositionReference, TorqueReference, ValveCommand};
use limbact_msgs::sensor_msgs::JointState;
use limbact_msgs::std_msgs::Header;
use limbact_msgs::RosMessage;
use limbact_node::stamps::{ns_from_time, time_from_ns};
use limbact_node::topics;
use limbact_ros::args::RosArgs;
use limbact_ros::env::{DdsEnv, DiscoveryRange};
use limbact_ros::qos::TopicQos;
use limbact_ros::spec::ParamSpecSet;
use limbact_ros::RosNode;
use limbact_tests::graph::params_file;
use limbact_tests::observers::{ObserverSpec, Observers};
use limbact_tests::{isolate_process, Graph, Isolation};
use ros2_client::{Context, MessageTypeName, NodeName, NodeOptions, Publisher, Subscription};
use std::net::{IpAddr, Ipv4Addr};
use std::process::{Child, Command, ExitCode, Stdio};
use std::sync::{Arc, Condvar, Mutex};
use std::time::{Duration, Instant};

const ROLE: &str = "LIMBACT_BENCH_ROLE";
/// Part 5: how many extra subscribers on every topic (issue 6).
const EXTRA_SUBSCRIBERS: usize = 10;
use limbact_node::realtime::DEFAULT_PRIORITY;
const PERIOD_S: f64 = 1.0e-3;

pub fn main() -> ExitCode {
    if std::env::var(ROLE).as_deref() == Ok("observers") {
        return match observers_main() {
            Ok(()) => ExitCode::SUCCESS,
            Err(e) => {
                eprintln!("observers: {e}");
                ExitCode::FAILURE
            }
        };
    }
    if std::env::var(ROLE).as_deref() == Ok("pong") {
        return match pong_main() {
            Ok(()) => ExitCode::SUCCESS,
            Err(e) => {
                eprintln!("pong peer: {e}");
                ExitCode::FAILURE
            }
        };
    }
    let config = match Config::read() {
        Ok(c) => c,
        // --help prints the help and succeeds; a bad option prints clap's message and fails with 2
        Err(e) => {
            let _ = e.print();
            return ExitCode::from(e.exit_code() as u8);
        }
    };
    match isolate_process("bench") {
        Ok(Isolation::Inside) => {}
        Ok(Isolation::RanInChild(status)) => {
            return if status.success() {
                ExitCode::SUCCESS
            } else {
                eprintln!("graph bench failed inside its namespace ({status})");
                ExitCode::FAILURE
            };
        }
        Err(e) => {
            eprintln!("graph bench: cannot make a loopback-only network namespace: {e}");
            return ExitCode::FAILURE;
        }
    }
    run(&config)
}

// ---------------------------------------------------------------------------------------------
// configuration

#[derive(Debug, Clone)]
struct Config {
    quick: bool,
    pingpong: Duration,
    lockstep: Duration,
    realtime: Duration,
    scaling: Duration,
    memory: Duration,
    warmup: Duration,
    parts: Vec<u32>,
    /// part 5: independent graph starts per figure (the send order of a writer's subscribers is
    /// random per start, so one start is one sample)
    repeats: usize,
    /// `thread_priority` of the realtime nodes and the probe in parts 2, 4 and 5 (0 = the normal
    /// scheduler only)
    priority: i64,
    /// the CPU the realtime runs' graph processes and the bare timer are pinned to (`None`: not
    /// pinned)
    loop_cpu: Option<usize>,
}

/// A positive, finite number of seconds.
fn positive_secs(v: &str) -> Result<f64, String> {
    v.parse::<f64>()
        .ok()
        .filter(|s| s.is_finite() && *s > 0.0)
        .ok_or_else(|| format!("'{v}' is not a positive number of seconds"))
}

/// The command line (every option also as an environment variable, for `cargo bench`, which
/// passes `--bench` and nothing else of ours).
#[derive(clap::Parser, Debug)]
#[command(
    name = "graph_bench",
    about = "Benchmarks of the limbact node graph: ping-pong baseline, lockstep rate, realtime latency and missed periods with the bare-timer baseline, scaling, memory (docs/benchmarks.md)"
)]
struct Cli {
    /// short runs (CI smoke test); LIMBACT_BENCH_QUICK=1 (0 or empty: off)
    #[arg(long, env = "LIMBACT_BENCH_QUICK", value_parser = clap::builder::FalseyValueParser::new())]
    quick: bool,
    /// seconds of each realtime run (default 60, quick 3)
    #[arg(long, env = "LIMBACT_BENCH_REALTIME_S", value_parser = positive_secs, allow_negative_numbers = true)]
    realtime_secs: Option<f64>,
    /// seconds of the memory run (default 60, quick 3)
    #[arg(long, env = "LIMBACT_BENCH_MEMORY_S", value_parser = positive_secs, allow_negative_numbers = true)]
    memory_secs: Option<f64>,
    /// seconds of the lockstep run (default 20, quick 3)
    #[arg(long, env = "LIMBACT_BENCH_LOCKSTEP_S", value_parser = positive_secs, allow_negative_numbers = true)]
    lockstep_secs: Option<f64>,
    /// seconds per scaling step (default 10, quick 2)
    #[arg(long, env = "LIMBACT_BENCH_SCALING_S", value_parser = positive_secs, allow_negative_numbers = true)]
    scaling_secs: Option<f64>,
    /// seconds per ping-pong variant (default 10, quick 1.5)
    #[arg(long, env = "LIMBACT_BENCH_PINGPONG_S", value_parser = positive_secs, allow_negative_numbers = true)]
    pingpong_secs: Option<f64>,
    /// the parts to run, e.g. 1,2 (default all: 1,2,3,4,5,6)
    #[arg(
        long,
        env = "LIMBACT_BENCH_PARTS",
        value_delimiter = ',',
        value_parser = clap::value_parser!(u32).range(1..=6)
    )]
    parts: Vec<u32>,
    /// part 5: independent graph starts per figure, 1 to 50 (default 5, quick 1)
    #[arg(long, env = "LIMBACT_BENCH_REPEATS", value_parser = clap::value_parser!(u64).range(1..=50))]
    repeats: Option<u64>,
    /// thread_priority of the realtime nodes and the probe, 0 (normal scheduler) to 99
    #[arg(
        long,
        env = "LIMBACT_BENCH_PRIORITY",
        default_value_t = DEFAULT_PRIORITY,
        value_parser = clap::value_parser!(i64).range(0..=limbact_node::realtime::MAX_PRIORITY)
    )]
    priority: i64,
    /// CPU the realtime runs' graph processes and the bare timer are pinned to: `last`, `none` or
    /// an index (decision 0010, "own stalls")
    #[arg(long, env = "LIMBACT_BENCH_LOOP_CPU", default_value = "last")]
    loop_cpu: limbact_tests::loop_cpu::LoopCpu,
    /// passed by `cargo bench`; ignored
    #[arg(long, hide = true)]
    bench: bool,
}

impl Config {
    /// The command line, or clap's message (with `--help`, the help) and exit code.
    fn read() -> Result<Self, clap::Error> {
        use clap::{CommandFactory, Parser};
        // an empty variable means "not set", as before clap (clap would refuse the empty value);
        // main runs this before any thread starts
        for arg in Cli::command().get_arguments() {
            if let Some(var) = arg.get_env() {
                if std::env::var_os(var).is_some_and(|v| v.is_empty()) {
                    std::env::remove_var(var);
                }
            }
        }
        let cli = Cli::try_parse()?;
        let quick = cli.quick;
        let secs = |given: Option<f64>, full: f64, short: f64| {
            Duration::from_secs_f64(given.unwrap_or(if quick { short } else { full }))
        };
        Ok(Self {
            quick,
            pingpong: secs(cli.pingpong_secs, 10.0, 1.5),
            lockstep: secs(cli.lockstep_secs, 20.0, 3.0),
            realtime: secs(cli.realtime_secs, 60.0, 3.0),
            scaling: secs(cli.scaling_secs, 10.0, 2.0),
            memory: secs(cli.memory_secs, 60.0, 3.0),
            warmup: Duration::from_secs_f64(if quick { 1.0 } else { 3.0 }),
            parts: if cli.parts.is_empty() {
                vec![1, 2, 3, 4, 5, 6]
            } else {
                cli.parts
            },
            repeats: cli
                .repeats
                .map_or(if quick { 1 } else { 5 }, |n| n as usize),
            priority: cli.priority,
            loop_cpu: cli
                .loop_cpu
                .resolve()
                .map_err(|e| Cli::command().error(clap::error::ErrorKind::InvalidValue, e))?,
        })
    }
}

// ---------------------------------------------------------------------------------------------
// statistics and printing

#[derive(Debug, Clone, Copy, Default)]
struct Stats {
    n: usize,
    p50: f64,
    p99: f64,
    max: f64,
}

fn stats(samples: &[f64]) -> Stats {
    if samples.is_empty() {
        return Stats {
            n: 0,
            p50: f64::NAN,
            p99: f64::NAN,
            max: f64::NAN,
        };
    }
    let mut s = samples.to_vec();
    s.sort_by(f64::total_cmp);
    let q = |q: f64| s[((s.len() - 1) as f64 * q).round() as usize];
    Stats {
        n: s.len(),
        p50: q(0.5),
        p99: q(0.99),
        max: *s.last().unwrap(),
    }
}

/// One figure of each of the plant's 1-s `/diagnostics` windows in a run, where it is finite.
fn window_values(run: &RealtimeRun, figure: impl Fn(&PlantDiag) -> f64) -> Vec<f64> {
    run.windows
        .iter()
        .map(figure)
        .filter(|x| x.is_finite())
        .collect()
}

/// The plant's own loop latency over a run: the median of its 1-s windows' p99.
fn plant_p99(run: &RealtimeRun) -> f64 {
    median(&window_values(run, |w| w.p99))
}

fn median(v: &[f64]) -> f64 {
    stats(v).p50
}

fn us(x: f64) -> String {
    if x.is_finite() {
        format!("{x:.0} µs")
    } else {
        "–".into()
    }
}

fn mb(kb: u64) -> String {
    format!("{:.1} MB", kb as f64 / 1024.0)
}

fn verdict(ok: bool) -> &'static str {
    if ok {
        "met"
    } else {
        "NOT met"
    }
}

/// One row of the final table: part, figure, measured, baseline (same run), target, verdict.
type Row = Vec<String>;

fn row(
    part: &'static str,
    figure: impl Into<String>,
    measured: impl Into<String>,
    baseline: impl Into<String>,
    target: impl Into<String>,
    verdict: impl Into<String>,
) -> Row {
    vec![
        part.to_string(),
        figure.into(),
        measured.into(),
        baseline.into(),
        target.into(),
        verdict.into(),
    ]
}

/// The final table, through the project's one table printer.
fn print_table(rows: &[Row]) {
    let table = limbact_table::Table {
        header: [
            "part",
            "figure",
            "measured",
            "baseline (same run)",
            "target",
            "",
        ]
        .map(String::from)
        .to_vec(),
        rows: rows.to_vec(),
    };
    print!("{}", table.markdown());
}

fn progress(msg: &str) {
    eprintln!("[graph bench {:>8}] {msg}", chrono_now());
}

fn chrono_now() -> String {
    let t = Time::now_system();
    let s = t.sec.rem_euclid(86_400);
    format!("{:02}:{:02}:{:02}", s / 3600, s / 60 % 60, s % 60)
}

fn loadavg() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .map(|s| s.split_whitespace().take(3).collect::<Vec<_>>().join(" "))
        .unwrap_or_else(|_| "?".into())
}

/// The 3-node cascade of [`start_graph`] in one `limbact_container` process (issue 13).
fn start_container_graph(graph: &mut Graph, ns: &str) {
    let period = format!("period_s:={PERIOD_S}");
    graph.start_container(
        "plant_sim,torque_controller,position_controller",
        ns,
        &[
            "-p",
            "time_mode:=lockstep",
            "-p",
            &period,
            "-p",
            "thread_priority:=0",
            "-p",
            "plant_sim:mechanics:=rigid",
            "-p",
            "plant_sim:load:=free",
            "-p",
            "torque_controller:mode:=mb",
            "-p",
            "position_controller:mode:=mb_cascade",
        ],
    );
}

fn hosting(container: bool, ahead: bool) -> String {
    let graph = if container {
        "lockstep cascade in limbact_container (one process, loop topics in-process, all topics on DDS) + recorder"
    } else {
        "lockstep cascade as 3 processes + recorder"
    };
    if ahead {
        format!("{graph}, references sent ahead (decision 0016)")
    } else {
        graph.to_string()
    }
}

/// Part 6: the lockstep cascade (separate processes or the container) with a recorder attached:
/// the run and the `joint_states` samples the recorder took.
fn lockstep_recorded(
    container: bool,
    ahead: bool,
    duration: Duration,
    warm: u64,
) -> Result<(LockstepRun, u64), String> {
    let ns = "/rec";
    let mut graph = Graph::new(if container {
        "rec-container"
    } else {
        "rec-separate"
    });
    if container {
        start_container_graph(&mut graph, ns);
    } else {
        start_graph(&mut graph, ns, "lockstep", true, 0);
    }
    let exe = std::env::current_exe().map_err(|e| e.to_string())?;
    let spec = ObserverSpec {
        participants: 1,
        readers: 1,
        insist_reliable: true,
    };
    let mut recorder = Observers::start(&exe, ns, spec)?;
    let run = drive_lockstep(ns, warm, duration, None, ahead)
        .map_err(|e| format!("{e}\n{}", graph.logs()))?;
    graph.check_alive()?;
    // the recorder's report of the last second
    std::thread::sleep(Duration::from_millis(1500));
    let recorded = recorder.taken_of(topics::JOINT_STATES);
    Ok((run, recorded))
}

/// Part 6: the whole graph in one `limbact_container` (the scenario hosted too, decision 0017):
/// two chirps of `duration` (`T-MB-5` warms up the services, `T-MB-50` is measured); with a
/// recorder attached or not. The rate is the scenario's own figure for the measured run's periods
/// (from its first reference to its last sample); also the `joint_states` the recorder took.
fn hosted_scenario_run(recorder: bool, duration: Duration) -> Result<HostedRun, String> {
    let ns = if recorder { "/hr" } else { "/hn" };
    let exe = std::env::current_exe().map_err(|e| e.to_string())?;
    let mut observers = if recorder {
        let spec = ObserverSpec {
            participants: 1,
            readers: 1,
            insist_reliable: true,
        };
        Some(Observers::start(&exe, ns, spec)?)
    } else {
        None
    };
    let out = std::env::temp_dir().join(format!(
        "limbact-bench-hosted-{}{}",
        std::process::id(),
        &ns[1..]
    ));
    let _ = std::fs::remove_dir_all(&out);
    let log = out.with_extension("log");
    let nodes = "plant_sim,torque_controller,position_controller,diagnostic_controller,scenario";
    let mut cmd = Command::new(limbact_tests::graph::node_exe("limbact_container"));
    cmd.args(["--nodes", nodes, "--out"])
        .arg(&out)
        .args(["--only", "T-MB-5,T-MB-50", "--no-report", "--no-diagnostic"])
        .args(["--chirp-duration-s", &format!("{}", duration.as_secs_f64())]);
    for f in [
        "plant_sim.yaml",
        "torque_controller.yaml",
        "position_controller.yaml",
    ] {
        cmd.args(["--params", &params_file(f)]);
    }
    cmd.arg("--ros-args")
        .args(limbact_tests::graph::container_ros_args(nodes, ns))
        .args(["-p", "time_mode:=lockstep"]);
    let started = Instant::now();
    let status = cmd
        .stdout(Stdio::null())
        .stderr(Stdio::from(
            std::fs::File::create(&log).map_err(|e| format!("{}: {e}", log.display()))?,
        ))
        .status()
        .map_err(|e| format!("cannot run limbact_container: {e}"))?;
    let wall_s = started.elapsed().as_secs_f64();
    let text = std::fs::read_to_string(&log).unwrap_or_default();
    if !status.success() {
        return Err(format!(
            "limbact_container with the scenario failed ({status}):\n{text}"
        ));
    }
    let line = text
        .lines()
        .find(|l| l.contains(" T-MB-50 ") && l.contains("× real time"))
        .ok_or_else(|| format!("no run line of T-MB-50 in the scenario's output:\n{text}"))?;
    let rate = line
        .rsplit(':')
        .next()
        .and_then(|t| t.trim().strip_suffix("× real time)"))
        .and_then(|t| t.trim().parse::<f64>().ok())
        .ok_or_else(|| format!("cannot read the rate of '{line}'"))?;
    let recorded = match observers.as_mut() {
        Some(o) => {
            std::thread::sleep(Duration::from_millis(1500));
            Some(o.taken_of(topics::JOINT_STATES))
        }
        None => None,
    };
    let _ = std::fs::remove_dir_all(&out);
    Ok(HostedRun {
        rate,
        line: line.trim().to_string(),
        wall_s,
        recorded,
    })
}

/// Part 6's in-process baseline (issue 25): the same closed loop (`T-MB-50`, the MB torque loop
/// on the reference plant) run by `limbact-sim` with no DDS and no threads, × real time. The rate is
/// differential, (periods of a `long` chirp − periods of a 1 s chirp) / (wall time of the one −
/// of the other), so that the process start and the result files cancel; the median of three pairs.
fn in_process_sim_rate(long: Duration) -> Result<(f64, String), String> {
    let exe = limbact_tests::graph::node_exe("limbact-sim");
    let out = std::env::temp_dir().join(format!("limbact-bench-sim-{}", std::process::id()));
    let run = |secs: f64| -> Result<f64, String> {
        let _ = std::fs::remove_dir_all(&out);
        let t0 = Instant::now();
        let st = Command::new(&exe)
            .args(["experiment", "--id", "T-MB-50", "--out"])
            .arg(&out)
            .args(["--chirp-duration", &format!("{secs}")])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .status()
            .map_err(|e| format!("cannot run limbact-sim: {e}"))?;
        if !st.success() {
            return Err(format!("limbact-sim experiment failed ({st})"));
        }
        Ok(t0.elapsed().as_secs_f64())
    };
    let long_s = long.as_secs_f64().max(2.0);
    let mut rates = Vec::new();
    for _ in 0..3 {
        let (a, b) = (run(long_s)?, run(1.0)?);
        if a > b {
            rates.push((long_s - 1.0) / (a - b));
        }
    }
    let _ = std::fs::remove_dir_all(&out);
    rates.sort_by(f64::total_cmp);
    let median = rates
        .get(rates.len() / 2)
        .copied()
        .ok_or("limbact-sim: the long chirp was never slower than the short one")?;
    Ok((
        median,
        format!(
            "{} pairs of {long_s:.0} s and 1 s chirps, × real time {}",
            rates.len(),
            rates
                .iter()
                .map(|r| format!("{r:.0}"))
                .collect::<Vec<_>>()
                .join(", ")
        ),
    ))
}

struct HostedRun {
    rate: f64,
    line: String,
    /// the container's whole run: start, discovery, both chirps, results
    wall_s: f64,
    recorded: Option<u64>,
}

fn hosted_scenario_row(r: &HostedRun, pp: &PingPong, bound: f64, sim: Option<f64>) -> Row {
    let graph = match r.recorded {
        Some(_) => "whole graph (scenario too) in limbact_container + recorder",
        None => "whole graph (scenario too) in limbact_container, no observer",
    };
    row(
        "6",
        graph,
        format!(
            "{:.2}× real time ({}; the process {:.1} s in all{})",
            r.rate,
            r.line,
            r.wall_s,
            r.recorded
                .map(|n| format!("; recorder took {n} joint_states"))
                .unwrap_or_default()
        ),
        match (sim, r.recorded) {
            (Some(sim), None) => format!(
                "in-process limbact-sim {sim:.0}× → {:.2} of it; ping-pong {:.0} round trips/s → {:.2}× for 3 hops",
                r.rate / sim,
                pp.flat_rate,
                bound
            ),
            _ => format!(
                "ping-pong {:.0} round trips/s → {:.2}× for 3 hops per period (1.5 round trips)",
                pp.flat_rate, bound
            ),
        },
        match r.recorded {
            None => "≥ 50× real time and ≥ 0.25 of limbact-sim",
            Some(_) => "≥ 50× real time",
        },
        verdict(r.rate >= 50.0 && (r.recorded.is_some() || sim.is_some_and(|s| r.rate >= 0.25 * s))),
    )
}

fn lockstep_recorded_row(
    container: bool,
    ahead: bool,
    r: &LockstepRun,
    recorded: u64,
    pp: &PingPong,
    bound: f64,
) -> Row {
    let (target, met) = if container {
        ("≥ 50× real time", r.rate() >= 50.0)
    } else {
        ("≥ 5× real time", r.rate() >= 5.0)
    };
    row(
        "6",
        hosting(container, ahead),
        format!(
            "{:.2}× real time ({} periods in {:.1} s; per period p50 {}, p99 {}; {} re-published; recorder took {} joint_states)",
            r.rate(),
            r.periods,
            r.wall_s,
            us(r.period_us.p50),
            us(r.period_us.p99),
            r.republished,
            recorded
        ),
        format!(
            "ping-pong {:.0} round trips/s → {:.2}× for 3 hops per period (1.5 round trips)",
            pp.flat_rate, bound
        ),
        target,
        verdict(met),
    )
}

// ---------------------------------------------------------------------------------------------
// the bare ros2-client ping-pong

/// A participant restricted to loopback, built directly with rustdds (no limbact glue).
fn bare_participant() -> Result<rustdds::DomainParticipant, String> {
    rustdds::DomainParticipantBuilder::new(0)
        .with_only_networks([IpAddr::V4(Ipv4Addr::LOCALHOST)])
        .build()
        .map_err(|e| format!("participant: {e}"))
}

/// The two QoS variants: (label, writer QoS, reader QoS).
const PING_MODES: [(&str, TopicQos, TopicQos); 2] = [
    (
        "reliable",
        TopicQos::StatePublisher,
        TopicQos::RecorderSubscription,
    ),
    (
        "best_effort",
        TopicQos::StatePublisher,
        TopicQos::ControlSubscription,
    ),
];

struct BareEnds {
    _node: ros2_client::Node,
    publishers: Vec<Publisher<JointState>>,
    subscriptions: Vec<Subscription<JointState>>,
}

/// A bare ros2-client node writing `rt/bench/<out>_<mode>` and reading `rt/bench/<inp>_<mode>`.
fn bare_ends(name: &str, out: &str, inp: &str) -> Result<BareEnds, String> {
    let ctx =
        Context::from_domain_participant(bare_participant()?).map_err(|e| format!("{e:?}"))?;
    let mut node = ctx
        .new_node(
            NodeName::new("/bench", name).map_err(|e| format!("{e}"))?,
            NodeOptions::new().enable_rosout(false),
        )
        .map_err(|e| format!("{e}"))?;
    let (pkg, _, ty) = JointState::ros_type_parts();
    let mut publishers = Vec::new();
    let mut subscriptions = Vec::new();
    for (mode, wq, rq) in PING_MODES {
        let t_out = ctx
            .create_topic(
                format!("rt/bench/{out}_{mode}"),
                MessageTypeName::new(pkg, ty),
                &wq.profile(),
            )
            .map_err(|e| format!("{e}"))?;
        let t_in = ctx
            .create_topic(
                format!("rt/bench/{inp}_{mode}"),
                MessageTypeName::new(pkg, ty),
                &rq.profile(),
            )
            .map_err(|e| format!("{e}"))?;
        publishers.push(
            node.create_publisher::<JointState>(&t_out, Some(wq.profile()))
                .map_err(|e| format!("{e}"))?,
        );
        subscriptions.push(
            node.create_subscription::<JointState>(&t_in, Some(rq.profile()))
                .map_err(|e| format!("{e}"))?,
        );
    }
    Ok(BareEnds {
        _node: node,
        publishers,
        subscriptions,
    })
}

/// The pong peer: echoes every ping on the same QoS variant.
fn pong_main() -> Result<(), String> {
    let ends = bare_ends("pong", "pong", "ping")?;
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_time()
        .build()
        .map_err(|e| e.to_string())?;
    rt.block_on(async {
        loop {
            tokio::select! {
                r = ends.subscriptions[0].async_take() => if let Ok((m, _)) = r { let _ = ends.publishers[0].publish(m); },
                r = ends.subscriptions[1].async_take() => if let Ok((m, _)) = r { let _ = ends.publishers[1].publish(m); },
            }
        }
    })
}

fn ping_message(seq: u64) -> JointState {
    JointState {
        header: Header::new(time_from_ns(seq), ""),
        name: vec!["elbow_actuator".into(), "elbow_load".into()],
        position: vec![0.1, 0.2],
        velocity: vec![0.3, 0.4],
        effort: vec![0.5, 0.6],
    }
}

/// A child process killed when dropped.
struct ChildGuard(Child);
impl Drop for ChildGuard {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

#[derive(Debug, Default)]
struct PingPong {
    flat_rate: f64,
    flat: Stats,
    /// per QoS variant: (label, 1 kHz paced RTTs, lost)
    paced: Vec<(&'static str, Stats, u64)>,
}

async fn round_trip(
    p: &Publisher<JointState>,
    s: &Subscription<JointState>,
    seq: u64,
    timeout: Duration,
) -> Option<Duration> {
    let t0 = Instant::now();
    p.publish(ping_message(seq)).ok()?;
    loop {
        let left = timeout.checked_sub(t0.elapsed())?;
        match tokio::time::timeout(left, s.async_take()).await {
            Ok(Ok((m, _))) if ns_from_time(&m.header.stamp) == Some(seq) => {
                return Some(t0.elapsed())
            }
            Ok(_) => continue,
            Err(_) => return None,
        }
    }
}

fn run_pingpong(cfg: &Config) -> Result<PingPong, String> {
    let exe = std::env::current_exe().map_err(|e| e.to_string())?;
    let _pong = ChildGuard(
        Command::new(exe)
            .env(ROLE, "pong")
            .stdout(Stdio::null())
            .spawn()
            .map_err(|e| format!("cannot start the pong peer: {e}"))?,
    );
    let ends = bare_ends("ping", "ping", "pong")?;
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_time()
        .build()
        .map_err(|e| e.to_string())?;
    rt.block_on(async {
        let mut seq = 1u64;
        let mut out = PingPong::default();
        for (i, (label, _, _)) in PING_MODES.iter().enumerate() {
            let (p, s) = (&ends.publishers[i], &ends.subscriptions[i]);
            // discovery and warm-up: 50 answered round trips in a row
            let start = Instant::now();
            let mut ok = 0;
            while ok < 50 {
                if start.elapsed() > Duration::from_secs(60) {
                    return Err(format!("ping-pong {label}: no steady answers within 60 s"));
                }
                seq += 1;
                if round_trip(p, s, seq, Duration::from_millis(100))
                    .await
                    .is_some()
                {
                    ok += 1;
                } else {
                    ok = 0;
                }
            }
            if i == 0 {
                // flat out, reliable
                let mut rtts = Vec::new();
                let t0 = Instant::now();
                while t0.elapsed() < cfg.pingpong / 2 {
                    seq += 1;
                    if let Some(d) = round_trip(p, s, seq, Duration::from_millis(200)).await {
                        rtts.push(d.as_secs_f64() * 1e6);
                    }
                }
                out.flat_rate = rtts.len() as f64 / t0.elapsed().as_secs_f64();
                out.flat = stats(&rtts);
            }
            // paced at 1 kHz
            let mut tick = tokio::time::interval(Duration::from_millis(1));
            tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
            let mut rtts = Vec::new();
            let mut lost = 0;
            let t0 = Instant::now();
            while t0.elapsed() < cfg.pingpong {
                tick.tick().await;
                seq += 1;
                match round_trip(p, s, seq, Duration::from_millis(20)).await {
                    Some(d) => rtts.push(d.as_secs_f64() * 1e6),
                    None => lost += 1,
                }
            }
            out.paced.push((label, stats(&rtts), lost));
        }
        Ok(out)
    })
}

// ---------------------------------------------------------------------------------------------
// the node graph

fn probe_node(ns: &str, name: &str) -> Result<RosNode, String> {
    let (args, _) =
        RosArgs::parse(["--ros-args", "-r", &format!("__ns:={ns}")]).map_err(|e| e.to_string())?;
    let env = DdsEnv {
        domain_id: 0,
        discovery_range: DiscoveryRange::Localhost,
    };
    RosNode::new(name, "/", ParamSpecSet::new(), args, env).map_err(|e| e.to_string())
}

fn start_graph(graph: &mut Graph, ns: &str, time_mode: &str, cascade: bool, priority: i64) {
    let ns_arg = format!("__ns:={ns}");
    let tm = format!("time_mode:={time_mode}");
    let prio = format!("thread_priority:={priority}");
    let period = format!("period_s:={PERIOD_S}");
    let load = if cascade {
        "load:=free"
    } else {
        "load:=blocked"
    };
    graph.start(
        "plant_sim",
        &[
            "--params-file",
            &params_file("plant_sim.yaml"),
            "-r",
            &ns_arg,
            "-p",
            &tm,
            "-p",
            &period,
            "-p",
            &prio,
            "-p",
            "mechanics:=rigid",
            "-p",
            load,
        ],
    );
    graph.start(
        "torque_controller",
        &[
            "--params-file",
            &params_file("torque_controller.yaml"),
            "-r",
            &ns_arg,
            "-p",
            &tm,
            "-p",
            &period,
            "-p",
            &prio,
            "-p",
            "mode:=mb",
        ],
    );
    if cascade {
        graph.start(
            "position_controller",
            &[
                "--params-file",
                &params_file("position_controller.yaml"),
                "-r",
                &ns_arg,
                "-p",
                &tm,
                "-p",
                &period,
                "-p",
                &prio,
                "-p",
                "mode:=mb_cascade",
            ],
        );
    }
}

#[derive(Debug, Clone, Default)]
struct LockstepRun {
    periods: u64,
    sim_s: f64,
    wall_s: f64,
    period_us: Stats,
    republished: u64,
}

impl LockstepRun {
    fn rate(&self) -> f64 {
        self.sim_s / self.wall_s
    }
}

/// Drives one joint's lockstep cascade: answers each new period's `joint_states` with a position
/// reference of that stamp (re-sends it when the plant re-publishes the period). With `send_ahead`
/// (what the scenario does, decision 0016) it also sends the next period's reference at once, so
/// the probe is off the loop's critical path: 3 hops per period instead of 4.
fn drive_lockstep(
    ns: &str,
    warm_periods: u64,
    duration: Duration,
    barrier: Option<Arc<StartLine>>,
    send_ahead: bool,
) -> Result<LockstepRun, String> {
    let mut node = probe_node(ns, "bench_probe")?;
    let joints: Subscription<JointState> = node
        .subscription(topics::JOINT_STATES, TopicQos::RecorderSubscription)
        .map_err(|e| e.to_string())?;
    let reference: Publisher<PositionReference> = node
        .publisher(topics::POSITION_REFERENCE, TopicQos::CommandPublisher)
        .map_err(|e| e.to_string())?;
    let period_ns = (PERIOD_S * 1e9).round() as u64;
    let mut sent_ahead: Option<u64> = None;
    let send = |stamp: Time| {
        let _ = reference.publish(PositionReference {
            header: Header::new(stamp, ""),
            position_rad: 0.05,
            velocity_rad_s: 0.0,
            acceleration_rad_s2: 0.0,
        });
    };
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_time()
        .build()
        .map_err(|e| e.to_string())?;
    rt.block_on(async {
        let mut last: Option<u64> = None;
        let mut warm = 0u64;
        let mut measuring: Option<(Instant, u64)> = None; // (start, first stamp)
        let mut prev = Instant::now();
        let mut periods_us = Vec::new();
        let mut run = LockstepRun::default();
        let first_wait = Duration::from_secs(60);
        loop {
            let wait = if last.is_none() {
                first_wait
            } else {
                Duration::from_secs(10)
            };
            let js = match tokio::time::timeout(wait, joints.async_take()).await {
                Ok(Ok((m, _))) => m,
                Ok(Err(_)) => continue,
                Err(_) => {
                    return Err(format!(
                        "{ns}: lockstep stalled ({} periods driven)",
                        warm + run.periods
                    ))
                }
            };
            let Some(s) = ns_from_time(&js.header.stamp) else {
                continue;
            };
            match last {
                Some(l) if s < l => continue,
                Some(l) if s == l => {
                    send(js.header.stamp);
                    if measuring.is_some() {
                        run.republished += 1;
                    }
                    continue;
                }
                _ => {}
            }
            if sent_ahead != Some(s) {
                send(js.header.stamp);
            }
            if send_ahead {
                send(time_from_ns(s + period_ns));
                sent_ahead = Some(s + period_ns);
            }
            last = Some(s);
            let now = Instant::now();
            match measuring {
                None => {
                    warm += 1;
                    if warm >= warm_periods {
                        if let Some(b) = &barrier {
                            b.arrive(Duration::from_secs(120))?;
                        }
                        measuring = Some((Instant::now(), s));
                        prev = Instant::now();
                    }
                }
                Some((start, first)) => {
                    periods_us.push((now - prev).as_secs_f64() * 1e6);
                    prev = now;
                    run.periods += 1;
                    if now - start >= duration {
                        run.wall_s = (now - start).as_secs_f64();
                        run.sim_s = (s - first) as f64 * 1e-9;
                        run.period_us = stats(&periods_us);
                        return Ok(run);
                    }
                }
            }
        }
    })
}

/// Where the joints' drivers wait for each other before they start measuring together: a barrier
/// with a timeout, which a driver that failed releases, so that one stalled joint fails the part
/// instead of leaving the others waiting for ever.
struct StartLine {
    /// (arrived, someone gave up)
    state: Mutex<(usize, bool)>,
    all_in: Condvar,
    joints: usize,
}

impl StartLine {
    fn new(joints: usize) -> Self {
        Self {
            state: Mutex::new((0, false)),
            all_in: Condvar::new(),
            joints,
        }
    }

    fn arrive(&self, timeout: Duration) -> Result<(), String> {
        let deadline = Instant::now() + timeout;
        let mut state = self.state.lock().map_err(|_| "start line poisoned")?;
        state.0 += 1;
        self.all_in.notify_all();
        loop {
            if state.0 >= self.joints {
                return Ok(());
            }
            if state.1 {
                return Err("another joint's driver failed before the start".into());
            }
            let left = deadline
                .checked_duration_since(Instant::now())
                .ok_or_else(|| {
                    format!(
                        "only {} of {} joints ready within {:.0} s",
                        state.0,
                        self.joints,
                        timeout.as_secs_f64()
                    )
                })?;
            state = self
                .all_in
                .wait_timeout(state, left)
                .map_err(|_| "start line poisoned")?
                .0;
        }
    }

    fn give_up(&self) {
        if let Ok(mut state) = self.state.lock() {
            state.1 = true;
        }
        self.all_in.notify_all();
    }
}

/// `n` joints (/j0…) at once; returns each joint's run and the graph's node memory.
fn lockstep_joints(
    n: usize,
    duration: Duration,
    warm: u64,
    send_ahead: bool,
) -> Result<(Vec<LockstepRun>, Vec<Memory>), String> {
    let mut graph = Graph::new(&format!("lockstep{n}"));
    let names: Vec<String> = (0..n).map(|i| format!("/j{i}")).collect();
    for ns in &names {
        start_graph(&mut graph, ns, "lockstep", true, 0);
    }
    let barrier = Arc::new(StartLine::new(n));
    let handles: Vec<_> = names
        .iter()
        .map(|ns| {
            let ns = ns.clone();
            let b = (n > 1).then(|| barrier.clone());
            std::thread::spawn(move || {
                let run = drive_lockstep(&ns, warm, duration, b.clone(), send_ahead);
                if let (Err(_), Some(b)) = (&run, b) {
                    // the others must not wait for this joint
                    b.give_up();
                }
                run
            })
        })
        .collect();
    let mut runs = Vec::new();
    let mut err = None;
    for h in handles {
        match h
            .join()
            .map_err(|_| "driver thread panicked".to_string())
            .and_then(|r| r)
        {
            Ok(r) => runs.push(r),
            Err(e) => err = Some(e),
        }
    }
    graph.check_alive()?;
    if let Some(e) = err {
        return Err(format!("{e}\n{}", graph.logs()));
    }
    let mem = graph
        .pids()
        .iter()
        .map(|(tag, pid)| Memory::read(tag, *pid))
        .collect();
    Ok((runs, mem))
}

// ---------------------------------------------------------------------------------------------
// memory

#[derive(Debug, Clone, Default)]
struct Memory {
    tag: String,
    hwm_kb: u64,
    rss_kb: u64,
}

impl Memory {
    fn read(tag: &str, pid: u32) -> Memory {
        let text = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap_or_default();
        let field = |name: &str| {
            text.lines()
                .find(|l| l.starts_with(name))
                .and_then(|l| l.split_whitespace().nth(1))
                .and_then(|v| v.parse::<u64>().ok())
                .unwrap_or(0)
        };
        Memory {
            tag: tag.to_string(),
            hwm_kb: field("VmHWM:"),
            rss_kb: field("VmRSS:"),
        }
    }

    /// `plant_sim` from `0-plant_sim`.
    fn exe(&self) -> &str {
        self.tag.split_once('-').map_or(&self.tag, |(_, e)| e)
    }
}

/// A node's memory over a run: samples (seconds since the start of the measured window, Memory).
#[derive(Debug, Clone, Default)]
struct MemoryTrace {
    samples: Vec<(f64, Memory)>,
}

impl MemoryTrace {
    fn first(&self) -> Memory {
        self.samples
            .first()
            .map(|s| s.1.clone())
            .unwrap_or_default()
    }
    fn last(&self) -> Memory {
        self.samples.last().map(|s| s.1.clone()).unwrap_or_default()
    }
    /// VmRSS at 0, ¼, ½, ¾ and the end of the run, MB.
    fn quarters(&self) -> String {
        let end = self.samples.last().map_or(0.0, |s| s.0);
        (0..=4)
            .map(|q| {
                let t = end * q as f64 / 4.0;
                let m = self
                    .samples
                    .iter()
                    .find(|s| s.0 >= t - 1e-9)
                    .map_or(0, |s| s.1.rss_kb);
                format!("{:.2}", m as f64 / 1024.0)
            })
            .collect::<Vec<_>>()
            .join(" → ")
    }
    /// Least-squares slope of VmRSS over the second half of the run, kB per minute.
    fn slope_kb_per_min(&self) -> f64 {
        let half: Vec<(f64, f64)> = self
            .samples
            .iter()
            .skip(self.samples.len() / 2)
            .map(|(t, m)| (*t, m.rss_kb as f64))
            .collect();
        if half.len() < 3 {
            return f64::NAN;
        }
        let n = half.len() as f64;
        let (mt, mr) = (
            half.iter().map(|p| p.0).sum::<f64>() / n,
            half.iter().map(|p| p.1).sum::<f64>() / n,
        );
        let cov: f64 = half.iter().map(|p| (p.0 - mt) * (p.1 - mr)).sum();
        let var: f64 = half.iter().map(|p| (p.0 - mt).powi(2)).sum();
        if var == 0.0 {
            0.0
        } else {
            cov / var * 60.0
        }
    }
}

// ---------------------------------------------------------------------------------------------
// realtime

/// One `/diagnostics` status of the plant.
#[derive(Debug, Clone, Default)]
struct PlantDiag {
    periods: u64,
    missed: u64,
    stale: u64,
    dropped: u64,
    faults: u64,
    lifecycle: String,
    scheduling: String,
    p50: f64,
    p99: f64,
    max: f64,
}

fn plant_diag(msg: &DiagnosticArray) -> Option<PlantDiag> {
    let s = msg.status.iter().find(|s| s.name.contains("plant_sim"))?;
    let get = |k: &str| {
        s.values
            .iter()
            .find(|v| v.key == k)
            .map(|v| v.value.clone())
            .unwrap_or_default()
    };
    let f = |k: &str| get(k).parse::<f64>().unwrap_or(f64::NAN);
    let u = |k: &str| get(k).parse::<u64>().unwrap_or(0);
    Some(PlantDiag {
        periods: u("periods"),
        missed: u("missed_periods"),
        // `dropped_stale` since the safety layer, `stale_commands` before it
        stale: u("dropped_stale") + u("stale_commands"),
        dropped: u("dropped_commands"),
        faults: u("faults"),
        lifecycle: get("lifecycle_state"),
        scheduling: get("scheduling"),
        p50: f("latency_p50_us"),
        p99: f("latency_p99_us"),
        max: f("latency_max_us"),
    })
}

#[derive(Debug, Default)]
struct RealtimeRun {
    wall_s: f64,
    /// the plant's 1-s windows inside the measured interval
    windows: Vec<PlantDiag>,
    start: PlantDiag,
    end: PlantDiag,
    /// the probe's own figure: state stamp → command received by the probe, µs
    probe: Stats,
    /// share of the probe's commands later than one period
    probe_late: f64,
    /// time between the stamps of consecutive states (the plant's tick to tick), µs, seen in the
    /// commands' stamps; the share shorter than half a period; the 1st percentile
    tick_gaps: Stats,
    tick_gaps_short: f64,
    tick_gaps_p01: f64,
    commands_seen: u64,
    memory: Vec<MemoryTrace>,
    /// samples per second per observer of each topic (empty without observers)
    observer_rates: Vec<(String, f64)>,
    probe_scheduling: String,
}

impl RealtimeRun {
    fn periods(&self) -> u64 {
        self.end.periods.saturating_sub(self.start.periods)
    }
    fn missed(&self) -> u64 {
        self.end.missed.saturating_sub(self.start.missed)
    }
    /// periods the plant's timer did not run at all (ticks skipped because the loop was late)
    fn skipped(&self) -> i64 {
        (self.wall_s / PERIOD_S).round() as i64 - self.periods() as i64
    }
}

/// How the extra subscribers of part 5 are spread: `participants` observer participants with
/// `readers` subscriptions per topic each.
#[derive(Debug, Clone, Copy)]
struct Layout {
    participants: usize,
    readers: usize,
}

impl Layout {
    const NONE: Layout = Layout {
        participants: 0,
        readers: 0,
    };
    fn subscribers(self) -> usize {
        self.participants * self.readers
    }
}

/// The topics every observer subscribes to, with the QoS `ros2 topic echo` would pick for each
/// (it adapts to the publishers: best effort on the realtime streams, reliable where they offer
/// it, transient local for `/rosout`).
const OBSERVED: &[(&str, TopicQos)] = &[
    (topics::JOINT_STATES, TopicQos::MonitorSubscription),
    (topics::CHAMBER_A_PRESSURE, TopicQos::MonitorSubscription),
    (topics::CHAMBER_B_PRESSURE, TopicQos::MonitorSubscription),
    (topics::SUPPLY_PRESSURE, TopicQos::MonitorSubscription),
    (topics::HYDRAULIC_STATE, TopicQos::MonitorSubscription),
    (topics::VALVE_COMMAND, TopicQos::MonitorSubscription),
    (topics::TORQUE_REFERENCE, TopicQos::MonitorSubscription),
    (topics::POSITION_REFERENCE, TopicQos::MonitorSubscription),
    ("torque_controller/state", TopicQos::MonitorSubscription),
    ("plant_sim/transition_event", TopicQos::Events),
    ("/diagnostics", TopicQos::RecorderSubscription),
    ("/rosout", TopicQos::Rosout),
    ("/parameter_events", TopicQos::ParameterEvents),
];

/// One observer: a node (participant) of its own with `readers` subscriptions on every
/// [`OBSERVED`] topic; its drains take what arrived, one per (topic, reader).
struct Observer {
    _node: RosNode,
    drains: Vec<Box<dyn FnMut() -> u64>>,
}

impl Observer {
    /// `insist_reliable`: ask for reliable on the streams too, as a recorder that will not adapt
    /// (such a reader does not match a realtime stream, decision 0008).
    fn new(ns: &str, name: &str, readers: usize, insist_reliable: bool) -> Result<Self, String> {
        use limbact_msgs::diagnostic_msgs::DiagnosticArray as Diag;
        use limbact_msgs::lifecycle_msgs::TransitionEvent;
        use limbact_msgs::limbact_interfaces::{HydraulicState, TorqueControllerState};
        use limbact_msgs::rcl_interfaces::{Log, ParameterEvent};
        use limbact_msgs::sensor_msgs::FluidPressure;
        fn drain<M: RosMessage + 'static>(
            node: &mut RosNode,
            topic: &str,
            qos: TopicQos,
        ) -> Result<Box<dyn FnMut() -> u64>, String> {
            let sub: Subscription<M> = node
                .subscription(topic, qos)
                .map_err(|e| format!("{topic}: {e}"))?;
            Ok(Box::new(move || {
                let mut k = 0;
                while let Ok(Some(_)) = sub.take() {
                    k += 1;
                }
                k
            }))
        }
        let mut node = probe_node(ns, name)?;
        let mut drains = Vec::new();
        for (topic, qos) in OBSERVED
            .iter()
            .flat_map(|t| std::iter::repeat_n(t, readers))
        {
            let n = &mut node;
            let qos = &match qos {
                TopicQos::MonitorSubscription if insist_reliable => TopicQos::RecorderSubscription,
                q => *q,
            };
            drains.push(match *topic {
                topics::JOINT_STATES => drain::<JointState>(n, topic, *qos)?,
                topics::CHAMBER_A_PRESSURE
                | topics::CHAMBER_B_PRESSURE
                | topics::SUPPLY_PRESSURE => drain::<FluidPressure>(n, topic, *qos)?,
                topics::HYDRAULIC_STATE => drain::<HydraulicState>(n, topic, *qos)?,
                topics::VALVE_COMMAND => drain::<ValveCommand>(n, topic, *qos)?,
                topics::TORQUE_REFERENCE => drain::<TorqueReference>(n, topic, *qos)?,
                topics::POSITION_REFERENCE => drain::<PositionReference>(n, topic, *qos)?,
                "torque_controller/state" => drain::<TorqueControllerState>(n, topic, *qos)?,
                "plant_sim/transition_event" => drain::<TransitionEvent>(n, topic, *qos)?,
                "/diagnostics" => drain::<Diag>(n, topic, *qos)?,
                "/rosout" => drain::<Log>(n, topic, *qos)?,
                "/parameter_events" => drain::<ParameterEvent>(n, topic, *qos)?,
                other => return Err(format!("no message type for {other}")),
            });
        }
        Ok(Self {
            _node: node,
            drains,
        })
    }
}

/// The observers' process (this program re-executed with `LIMBACT_BENCH_ROLE=observers`): `n`
/// observers (`LIMBACT_BENCH_OBSERVERS`), each in a thread and a participant of its own, like `n`
/// separate `ros2 topic echo` processes, with `LIMBACT_BENCH_READERS` subscriptions per topic
/// each, on the normal scheduler; `LIMBACT_BENCH_OBSERVER_QOS=reliable` makes them insist on
/// reliable (the safety tests suspend such observers to show they cannot stall the loop). Prints `ready` once every subscription exists, then every
/// second `taken` and the samples taken so far per topic, summed over the observers.
fn observers_main() -> Result<(), String> {
    use std::io::Write;
    use std::sync::atomic::{AtomicU64, Ordering};
    let n: usize = std::env::var("LIMBACT_BENCH_OBSERVERS")
        .ok()
        .and_then(|v| v.parse().ok())
        .ok_or("LIMBACT_BENCH_OBSERVERS: a count is needed")?;
    let readers: usize = std::env::var("LIMBACT_BENCH_READERS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(1);
    let ns = std::env::var("LIMBACT_BENCH_NS").map_err(|_| "LIMBACT_BENCH_NS is needed")?;
    let insist_reliable = match std::env::var("LIMBACT_BENCH_OBSERVER_QOS").as_deref() {
        Ok("reliable") => true,
        Ok("adapted") | Err(_) => false,
        Ok(other) => {
            return Err(format!(
                "LIMBACT_BENCH_OBSERVER_QOS='{other}': adapted or reliable"
            ))
        }
    };
    let counts: Arc<Vec<AtomicU64>> =
        Arc::new(OBSERVED.iter().map(|_| AtomicU64::new(0)).collect());
    let (ready_tx, ready_rx) = std::sync::mpsc::channel::<Result<(), String>>();
    for i in 0..n {
        let (ns, counts, ready) = (ns.clone(), counts.clone(), ready_tx.clone());
        std::thread::spawn(move || {
            let mut observer = match Observer::new(
                &ns,
                &format!("bench_observer_{i}"),
                readers,
                insist_reliable,
            ) {
                Ok(o) => {
                    let _ = ready.send(Ok(()));
                    o
                }
                Err(e) => {
                    let _ = ready.send(Err(e));
                    return;
                }
            };
            loop {
                for (k, d) in observer.drains.iter_mut().enumerate() {
                    counts[k / readers].fetch_add(d(), Ordering::Relaxed);
                }
                // like an echo that prints: it wakes, takes what arrived, sleeps
                std::thread::sleep(Duration::from_millis(1));
            }
        });
    }
    for _ in 0..n {
        ready_rx.recv().map_err(|e| e.to_string())??;
    }
    let mut out = std::io::stdout();
    writeln!(out, "ready").map_err(|e| e.to_string())?;
    loop {
        std::thread::sleep(Duration::from_secs(1));
        let line: Vec<String> = OBSERVED
            .iter()
            .zip(counts.iter())
            .map(|((t, _), c)| format!("{t}={}", c.load(Ordering::Relaxed)))
            .collect();
        // the parent went away: end
        if writeln!(out, "taken {}", line.join(" ")).is_err() {
            return Ok(());
        }
    }
}

/// Extra subscribers on every topic of a realtime graph (issue 6: the loop's latency must not
/// care): the observers' process with `layout`, started before the probe raises its own priority
/// so that it keeps the normal scheduler. None for an empty layout.
struct ExtraSubscribers {
    observers: Option<Observers>,
    layout: Layout,
}

impl ExtraSubscribers {
    fn start(ns: &str, layout: Layout) -> Result<Self, String> {
        if layout.subscribers() == 0 {
            return Ok(Self {
                observers: None,
                layout,
            });
        }
        let exe = std::env::current_exe().map_err(|e| e.to_string())?;
        let spec = ObserverSpec {
            participants: layout.participants,
            readers: layout.readers,
            insist_reliable: false,
        };
        Ok(Self {
            observers: Some(Observers::start(&exe, ns, spec)?),
            layout,
        })
    }

    /// Samples per second per subscription of each topic since the start, from the newest
    /// report.
    fn rates(&mut self) -> Vec<(String, f64)> {
        let n = self.layout.subscribers().max(1) as f64;
        match &mut self.observers {
            Some(o) => {
                let secs = o.elapsed_s().max(1e-9);
                o.taken()
                    .into_iter()
                    .map(|(t, k)| (t, k as f64 / secs / n))
                    .collect()
            }
            None => Vec::new(),
        }
    }
}

/// A realtime run: plant_sim at 1 kHz + torque_controller (+ position_controller when `cascade`),
/// with a constant reference published every 5 ms, and `extra_subscribers` extra subscribers on
/// every topic. The nodes run at `thread_priority` `priority`, and so does this probe (it
/// measures the loop and must not be the slowest part of it); the observers keep the normal
/// scheduler.
fn run_realtime(
    label: &str,
    cascade: bool,
    duration: Duration,
    warmup: Duration,
    extra_subscribers: Layout,
    priority: i64,
    loop_cpu: Option<usize>,
) -> Result<RealtimeRun, String> {
    let ns = if cascade { "/rtc" } else { "/rt" };
    let mut graph = Graph::new(label);
    graph.pin_to_cpu(loop_cpu);
    start_graph(&mut graph, ns, "realtime", cascade, priority);
    let mut extra = ExtraSubscribers::start(ns, extra_subscribers)?;
    let pids = graph.pids();
    let mut node = probe_node(ns, "bench_probe")?;
    let probe_scheduling = limbact_node::realtime::set_process_priority(priority);
    // back to the normal scheduler when the run ends, however it ends
    struct NormalAgain;
    impl Drop for NormalAgain {
        fn drop(&mut self) {
            let _ = limbact_node::realtime::set_process_priority(0);
        }
    }
    let _normal_again = NormalAgain;
    let e = |e: limbact_ros::NodeError| e.to_string();
    let torque_ref: Publisher<TorqueReference> = node
        .publisher(topics::TORQUE_REFERENCE, TopicQos::RealtimePublisher)
        .map_err(e)?;
    let position_ref: Publisher<PositionReference> = node
        .publisher(topics::POSITION_REFERENCE, TopicQos::RealtimePublisher)
        .map_err(e)?;
    let commands: Subscription<ValveCommand> = node
        .subscription(topics::VALVE_COMMAND, TopicQos::ControlSubscription)
        .map_err(e)?;
    let diagnostics: Subscription<DiagnosticArray> = node
        .subscription("/diagnostics", TopicQos::RecorderSubscription)
        .map_err(e)?;
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_time()
        .build()
        .map_err(|e| e.to_string())?;
    let result = rt.block_on(async {
        // references every 5 ms: fresh for the controllers' 20 ms reference timeout
        let mut refs = tokio::time::interval(Duration::from_millis(5));
        let mut mem_tick = tokio::time::interval(Duration::from_secs(1));
        let begin = Instant::now();
        let mut ready_at: Option<Instant> = None; // first plant diagnostics with latencies
        let mut window: Option<(Instant, PlantDiag)> = None; // measured interval start
        let mut run = RealtimeRun {
            memory: pids.iter().map(|_| MemoryTrace::default()).collect(),
            ..Default::default()
        };
        let mut latencies = Vec::new();
        let mut last_stamp: Option<i64> = None;
        let mut tick_gaps = Vec::new();
        loop {
            if begin.elapsed() > duration + warmup + Duration::from_secs(90) {
                return Err(format!("{label}: no plant /diagnostics (timed out)"));
            }
            tokio::select! {
                _ = refs.tick() => {
                    let header = Header::new(Time::now_system(), "");
                    if cascade {
                        let _ = position_ref.publish(PositionReference { header, position_rad: 0.05, velocity_rad_s: 0.0, acceleration_rad_s2: 0.0 });
                    } else {
                        let _ = torque_ref.publish(TorqueReference { header, torque_nm: 10.0, torque_rate_nm_s: 0.0 });
                    }
                }
                _ = mem_tick.tick() => {
                    if let Some((start, _)) = &window {
                        let t = start.elapsed().as_secs_f64();
                        for (trace, (tag, pid)) in run.memory.iter_mut().zip(&pids) {
                            trace.samples.push((t, Memory::read(tag, *pid)));
                        }
                    }
                }
                r = commands.async_take() => if let Ok((cmd, _)) = r {
                    let stamp = cmd.header.stamp.to_nanos();
                    if window.is_some() && last_stamp.is_some_and(|l| stamp > l) {
                        tick_gaps.push((stamp - last_stamp.unwrap_or(stamp)) as f64 * 1e-3);
                    }
                    if last_stamp.is_none_or(|l| stamp > l) {
                        last_stamp = Some(stamp);
                    }
                    if window.is_some() {
                        let lat = (Time::now_system().to_nanos() - cmd.header.stamp.to_nanos()) as f64 * 1e-3;
                        latencies.push(lat);
                        run.commands_seen += 1;
                    }
                },
                r = diagnostics.async_take() => if let Ok((msg, _)) = r {
                    let Some(d) = plant_diag(&msg) else { continue };
                    let now = Instant::now();
                    match (&window, ready_at) {
                        (None, None) => if d.periods > 0 && d.p50.is_finite() { ready_at = Some(now) },
                        (None, Some(t)) => if now - t >= warmup {
                            window = Some((now, d.clone()));
                            for (trace, (tag, pid)) in run.memory.iter_mut().zip(&pids) {
                                trace.samples.push((0.0, Memory::read(tag, *pid)));
                            }
                        },
                        (Some((start, first)), _) => {
                            run.windows.push(d.clone());
                            if now - *start >= duration {
                                run.wall_s = (now - *start).as_secs_f64();
                                run.start = first.clone();
                                run.end = d.clone();
                                for (trace, (tag, pid)) in run.memory.iter_mut().zip(&pids) {
                                    trace.samples.push((run.wall_s, Memory::read(tag, *pid)));
                                }
                                run.probe = stats(&latencies);
                                run.tick_gaps = stats(&tick_gaps);
                                run.tick_gaps_short = tick_gaps.iter().filter(|g| **g < 0.5 * PERIOD_S * 1e6).count() as f64
                                    / tick_gaps.len().max(1) as f64;
                                let mut g = tick_gaps.clone();
                                g.sort_by(f64::total_cmp);
                                run.tick_gaps_p01 = g.get(g.len() / 100).copied().unwrap_or(f64::NAN);
                                run.probe_late = latencies.iter().filter(|l| **l > PERIOD_S * 1e6).count() as f64
                                    / latencies.len().max(1) as f64;
                                run.observer_rates = extra.rates();
                                run.probe_scheduling = probe_scheduling.describe();
                                return Ok(run);
                            }
                        }
                    }
                },
            }
        }
    });
    graph.check_alive()?;
    result.map_err(|e| format!("{e}\n{}", graph.logs()))
}

// ---------------------------------------------------------------------------------------------
// the run

fn run(cfg: &Config) -> ExitCode {
    let cpus = std::thread::available_parallelism().map_or(0, |n| n.get());
    println!("# limbact node-graph benchmarks");
    println!();
    println!(
        "{} CPUs, load average at start {}, loopback-only network namespace, {} mode; T = 1 ms",
        cpus,
        loadavg(),
        if cfg.quick {
            "QUICK (smoke test: a few seconds per part, numbers not meaningful)"
        } else {
            "full"
        }
    );
    println!(
        "durations: ping-pong {:.0} s per variant, lockstep {:.0} s, realtime {:.0} s, scaling {:.0} s per step, memory {:.0} s; parts {:?}",
        cfg.pingpong.as_secs_f64(),
        cfg.lockstep.as_secs_f64(),
        cfg.realtime.as_secs_f64(),
        cfg.scaling.as_secs_f64(),
        cfg.memory.as_secs_f64(),
        cfg.parts
    );
    println!(
        "realtime runs: graph processes and the bare timer {}",
        cfg.loop_cpu
            .map_or("not pinned (--loop-cpu none)".to_string(), |c| format!(
                "pinned to CPU {c} (--loop-cpu; decision 0010, \"own stalls\")"
            ))
    );
    println!();
    let mut rows: Vec<Row> = Vec::new();
    let mut failed = false;
    let mut memory_rows: Vec<Row> = Vec::new();

    progress("ping-pong baseline (bare ros2-client)");
    let pp = match run_pingpong(cfg) {
        Ok(pp) => pp,
        Err(e) => {
            eprintln!("ping-pong failed: {e}");
            println!("ping-pong baseline FAILED: {e}");
            return ExitCode::FAILURE;
        }
    };
    rows.push(row(
        "0",
        "ping-pong reliable, flat out (bare ros2-client, 2-joint JointState)",
        format!(
            "{:.0} round trips/s, p50 {}, p99 {}",
            pp.flat_rate,
            us(pp.flat.p50),
            us(pp.flat.p99)
        ),
        "(baseline)",
        "–",
        "",
    ));
    for (label, s, lost) in &pp.paced {
        let name = if *label == "reliable" {
            "ping-pong reliable, 1 kHz".to_string()
        } else {
            "ping-pong best-effort reader, 1 kHz (the realtime loops' QoS)".to_string()
        };
        rows.push(row(
            "0",
            name,
            format!(
                "p50 {}, p99 {}, max {}, {} of {} lost",
                us(s.p50),
                us(s.p99),
                us(s.max),
                lost,
                s.n as u64 + lost
            ),
            "(baseline)",
            "–",
            "",
        ));
    }
    let pp_p99 = pp.paced[0].1.p99;
    // a lockstep period is 4 hops in a row when the reference waits for the state (plant → probe
    // → position → torque → plant): 2 round trips; 3 when it is sent ahead (decision 0016)
    let bound_hops = |hops: f64| pp.flat_rate * 2.0 / hops * PERIOD_S;
    let bound = bound_hops(3.0);

    if cfg.parts.contains(&1) {
        // the two ways side by side, same graph code, same ping-pong
        for (send_ahead, hops) in [(false, 4.0), (true, 3.0)] {
            let how = if send_ahead {
                "reference sent ahead, 3 hops"
            } else {
                "reference on sight of the state, 4 hops"
            };
            progress(&format!("part 1: lockstep 3-node graph, {how}"));
            match lockstep_joints(1, cfg.lockstep, 200, send_ahead) {
                Ok((runs, mem)) => {
                    let r = &runs[0];
                    let b = bound_hops(hops);
                    rows.push(row(
                        "1",
                        format!("lockstep 3-node graph (plant_sim + torque_controller mb + position_controller mb_cascade + probe), T = 1 ms, {how}"),
                        format!(
                            "{:.2}× real time ({} periods in {:.1} s; wall time per period p50 {}, p99 {}; {} re-published) = {:.2} of the {hops:.0}-hop bound",
                            r.rate(), r.periods, r.wall_s, us(r.period_us.p50), us(r.period_us.p99), r.republished, r.rate() / b
                        ),
                        format!(
                            "ping-pong {:.0} round trips/s → {:.2}× for {hops:.0} hops in series ({:.2}× for 4, {:.2}× for 3); {hops:.0}/2 × RTT p50 = {}",
                            pp.flat_rate, b, bound_hops(4.0), bound_hops(3.0), us(hops / 2.0 * pp.flat.p50)
                        ),
                        if send_ahead { "≥ 5× real time or ≥ 0.9 of the 3-hop bound" } else { "(before send-ahead)" },
                        if send_ahead { verdict(r.rate() >= 5.0 || r.rate() >= 0.9 * b) } else { "" },
                    ));
                    for m in mem.into_iter().filter(|_| send_ahead) {
                        memory_rows.push(row(
                            "4",
                            format!("memory {} (lockstep, after part 1)", m.exe()),
                            format!("VmHWM {}, VmRSS {}", mb(m.hwm_kb), mb(m.rss_kb)),
                            "–",
                            "≤ 50 MB",
                            verdict(m.hwm_kb <= 50 * 1024),
                        ));
                    }
                }
                Err(e) => {
                    failed = true;
                    rows.push(row(
                        "1",
                        format!("lockstep 3-node graph, {how}"),
                        format!("FAILED: {}", first_line(&e)),
                        "",
                        "",
                        "",
                    ));
                    eprintln!("{e}");
                }
            }
        }
    }

    if cfg.parts.contains(&2) {
        progress(&format!(
            "part 2: realtime 1 kHz, plant + torque controller, {:.0} s",
            cfg.realtime.as_secs_f64()
        ));
        // the machine's own limit, beside the loop in the same run: a bare 1 kHz SCHED_FIFO timer
        // without DDS, for the loop's warm-up and measured window
        let bare = limbact_tests::timer_baseline::spawn_on(
            cfg.warmup + cfg.realtime,
            cfg.priority.clamp(0, 99) as i32,
            cfg.loop_cpu,
        );
        let realtime = run_realtime(
            "realtime",
            false,
            cfg.realtime,
            cfg.warmup,
            Layout::NONE,
            cfg.priority,
            cfg.loop_cpu,
        );
        let bare = bare.join().unwrap_or_default();
        match realtime {
            Ok(r) => {
                rows.push(row(
                    "2",
                    "bare 1 kHz timer, no DDS (a thread sleeping to absolute 1 ms deadlines, beside the loop, same run)",
                    bare.describe(),
                    "the machine's own limit".to_string(),
                    "baseline",
                    "",
                ));
                let p50s = window_values(&r, |w| w.p50);
                let p99s = window_values(&r, |w| w.p99);
                let worst_p99 = p99s.iter().copied().fold(f64::NAN, f64::max);
                let max = window_values(&r, |w| w.max)
                    .into_iter()
                    .fold(f64::NAN, f64::max);
                let p99 = plant_p99(&r);
                rows.push(row(
                    "2",
                    "realtime state-to-command latency (probe: state stamp → command received by the probe, every command, late ones included)",
                    format!(
                        "p50 {}, p99 {}, max {} ({} commands, {:.1} % later than 1 ms)",
                        us(r.probe.p50), us(r.probe.p99), us(r.probe.max), r.commands_seen, r.probe_late * 100.0
                    ),
                    format!("ping-pong reliable 1 kHz p99 {} → 2× = {} (best-effort reader: p99 {})", us(pp_p99), us(2.0 * pp_p99), us(pp.paced[1].1.p99)),
                    "p99 ≤ 2× ping-pong p99",
                    verdict(r.probe.p99 <= 2.0 * pp_p99),
                ));
                let missed_share = r.missed() as f64 / r.periods().max(1) as f64;
                rows.push(row(
                    "2",
                    "realtime missed periods against the bare timer (ratio target of issue 11)",
                    format!(
                        "loop missed {:.3} % of periods; bare timer late (> 500 µs) {:.3} % of wake-ups; ratio {:.2}",
                        missed_share * 100.0,
                        bare.late_share() * 100.0,
                        missed_share / bare.late_share().max(1e-9)
                    ),
                    format!("bare timer {}", bare.describe()),
                    "missed share ≤ 2× bare timer late share",
                    verdict(missed_share <= 2.0 * bare.late_share()),
                ));
                rows.push(row(
                    "2",
                    "realtime state-to-command latency (plant /diagnostics: state published → command taken; on-time answers only, 1-s windows)",
                    format!(
                        "p50 {}, p99 {} (median of {} windows; worst window p99 {}), max {}; {:.1} % of periods had no answer in time, so the uncensored p99 is ≥ 1000 µs when that share is over 1 %",
                        us(median(&p50s)), us(p99), p99s.len(), us(worst_p99), us(max), missed_share * 100.0
                    ),
                    format!("ping-pong reliable 1 kHz p99 {} → 2× = {}", us(pp_p99), us(2.0 * pp_p99)),
                    "p99 ≤ 2× ping-pong p99",
                    verdict(p99 <= 2.0 * pp_p99 && missed_share <= 0.01),
                ));
                rows.push(row(
                    "2",
                    "realtime plant tick-to-tick interval (stamps of consecutive states, seen in the commands)",
                    format!(
                        "p1 {}, p50 {}, p99 {}, max {}; {:.1} % shorter than 500 µs",
                        us(r.tick_gaps_p01), us(r.tick_gaps.p50), us(r.tick_gaps.p99), us(r.tick_gaps.max), r.tick_gaps_short * 100.0
                    ),
                    format!("latency p50 {} (probe)", us(r.probe.p50)),
                    "1000 µs steady",
                    "",
                ));
                rows.push(row(
                    "2",
                    "realtime missed periods (no command before the next tick)",
                    format!(
                        "{} missed of {} periods in {:.1} s; timer ticks skipped ≈ {}; commands dropped {} (stale {}); safety faults {}{}",
                        r.missed(), r.periods(), r.wall_s, r.skipped(), r.end.dropped.saturating_sub(r.start.dropped), r.end.stale.saturating_sub(r.start.stale),
                        r.end.faults.saturating_sub(r.start.faults),
                        if r.end.lifecycle.is_empty() { String::new() } else { format!(", lifecycle {}", r.end.lifecycle) }
                    ),
                    "–",
                    "0 missed",
                    verdict(r.missed() == 0),
                ));
                for t in &r.memory {
                    let (a, b) = (t.first(), t.last());
                    memory_rows.push(row(
                        "4",
                        format!("memory {} (realtime torque loop, part 2)", b.exe()),
                        format!(
                            "VmHWM {}, VmRSS {} → {} over {:.0} s",
                            mb(b.hwm_kb),
                            mb(a.rss_kb),
                            mb(b.rss_kb),
                            r.wall_s
                        ),
                        "–",
                        "≤ 50 MB",
                        verdict(b.hwm_kb <= 50 * 1024),
                    ));
                }
            }
            Err(e) => {
                failed = true;
                rows.push(row(
                    "2",
                    "realtime state-to-command latency",
                    format!("FAILED: {}", first_line(&e)),
                    "",
                    "",
                    "",
                ));
                eprintln!("{e}");
            }
        }
    }

    if cfg.parts.contains(&3) {
        let mut single = None;
        for n in [1usize, 2, 4] {
            progress(&format!("part 3: lockstep scaling, {n} joint(s) at once"));
            match lockstep_joints(n, cfg.scaling, 100, true) {
                Ok((runs, _)) => {
                    let rates: Vec<f64> = runs.iter().map(LockstepRun::rate).collect();
                    let mean = rates.iter().sum::<f64>() / n as f64;
                    let min = rates.iter().copied().fold(f64::INFINITY, f64::min);
                    let total: f64 = rates.iter().sum();
                    if n == 1 {
                        single = Some(total);
                    }
                    let per = format!(
                        "{:.2}× real time per joint (slowest {:.2}×), {:.2} joint-seconds per second in all",
                        mean, min, total
                    );
                    let base = match single {
                        Some(s) if n > 1 => format!(
                            "1 joint alone {:.2}× → {:.0} % of it per joint, total ×{:.2}",
                            s,
                            mean / s * 100.0,
                            total / s
                        ),
                        _ => format!("ping-pong bound {:.2}×", bound),
                    };
                    rows.push(row(
                        "3",
                        format!(
                            "lockstep scaling, {n} joint{} (/j0…) at once",
                            if n == 1 { "" } else { "s" }
                        ),
                        per,
                        base,
                        "–",
                        "",
                    ));
                }
                Err(e) => {
                    failed = true;
                    rows.push(row(
                        "3",
                        format!("lockstep scaling, {n} joints"),
                        format!("FAILED: {}", first_line(&e)),
                        "",
                        "",
                        "",
                    ));
                    eprintln!("{e}");
                }
            }
        }
    }

    if cfg.parts.contains(&5) {
        // the time per run: up to 30 s, and 15 s when repeated
        let each = cfg
            .realtime
            .min(Duration::from_secs(if cfg.repeats > 1 { 15 } else { 30 }));
        progress(&format!(
            "part 5: realtime latency without and with {EXTRA_SUBSCRIBERS} extra subscribers on every topic, {:.0} s per run, {} independent starts per figure",
            each.as_secs_f64(),
            cfg.repeats
        ));
        let in_one = Layout {
            participants: 1,
            readers: EXTRA_SUBSCRIBERS,
        };
        let in_ten = Layout {
            participants: EXTRA_SUBSCRIBERS,
            readers: 1,
        };
        let blocks = if cfg.priority > 0 {
            vec![
                (
                    cfg.priority,
                    if cfg.priority == DEFAULT_PRIORITY {
                        format!("SCHED_FIFO {DEFAULT_PRIORITY}, the default")
                    } else {
                        format!("SCHED_FIFO {}", cfg.priority)
                    },
                    vec![in_one, in_ten],
                ),
                (
                    0,
                    "normal scheduler, thread_priority 0".to_string(),
                    vec![in_ten],
                ),
            ]
        } else {
            vec![(
                0,
                "normal scheduler, thread_priority 0 (--priority 0)".to_string(),
                vec![in_one, in_ten],
            )]
        };
        for (priority, scheduling, layouts) in blocks {
            let tag = format!("p{priority}");
            // per repetition: a run without extra subscribers, then one per layout
            let mut bases: Vec<RealtimeRun> = Vec::new();
            let mut loaded: Vec<Vec<(f64, RealtimeRun)>> =
                layouts.iter().map(|_| Vec::new()).collect();
            let mut failures: Vec<String> = Vec::new();
            for rep in 0..cfg.repeats {
                progress(&format!(
                    "part 5 ({scheduling}): start {} of {}",
                    rep + 1,
                    cfg.repeats
                ));
                let base = match run_realtime(
                    &format!("extra-0-{tag}-{rep}"),
                    false,
                    each,
                    cfg.warmup,
                    Layout::NONE,
                    priority,
                    cfg.loop_cpu,
                ) {
                    Ok(b) => b,
                    Err(e) => {
                        eprintln!("{e}");
                        failures.push(first_line(&e).to_string());
                        continue;
                    }
                };
                for (i, layout) in layouts.iter().enumerate() {
                    let label = format!(
                        "extra-{}x{}-{tag}-{rep}",
                        layout.participants, layout.readers
                    );
                    match run_realtime(
                        &label,
                        false,
                        each,
                        cfg.warmup,
                        *layout,
                        priority,
                        cfg.loop_cpu,
                    ) {
                        Ok(l) => {
                            let change = (l.probe.p99 - base.probe.p99) / base.probe.p99 * 100.0;
                            loaded[i].push((change, l));
                        }
                        Err(e) => {
                            eprintln!("{e}");
                            failures.push(first_line(&e).to_string());
                        }
                    }
                }
                bases.push(base);
            }
            if !failures.is_empty() {
                failed = true;
                rows.push(row(
                    "5",
                    format!("realtime latency with extra subscribers ({scheduling})"),
                    format!("FAILED: {}", failures.join("; ")),
                    "",
                    "",
                    "",
                ));
            }
            let med = |v: Vec<f64>| median(&v);
            let base_p99 = med(bases.iter().map(|b| b.probe.p99).collect());
            let base_p50 = med(bases.iter().map(|b| b.probe.p50).collect());
            let base_plant = med(bases.iter().map(plant_p99).collect());
            let base_missed: u64 = bases.iter().map(|b| b.missed()).sum();
            let base_periods: u64 = bases.iter().map(|b| b.periods()).sum();
            let probe_scheduling = bases
                .first()
                .map(|b| b.probe_scheduling.clone())
                .unwrap_or_default();
            for (layout, runs) in layouts.iter().zip(&loaded) {
                if runs.is_empty() {
                    continue;
                }
                let spread = if layout.participants == 1 {
                    format!(
                        "{} subscriptions per topic in one observer participant",
                        layout.readers
                    )
                } else {
                    format!("{} observer participants (like {} `ros2 topic echo` processes), one subscription per topic each", layout.participants, layout.participants)
                };
                let changes: Vec<f64> = runs.iter().map(|(c, _)| *c).collect();
                let change = med(changes.clone());
                let (lo, hi) = changes
                    .iter()
                    .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), c| {
                        (a.min(*c), b.max(*c))
                    });
                let p99 = med(runs.iter().map(|(_, r)| r.probe.p99).collect());
                let p50 = med(runs.iter().map(|(_, r)| r.probe.p50).collect());
                let plant = med(runs.iter().map(|(_, r)| plant_p99(r)).collect());
                let plant_change = (plant - base_plant) / base_plant * 100.0;
                let missed: u64 = runs.iter().map(|(_, r)| r.missed()).sum();
                let periods: u64 = runs.iter().map(|(_, r)| r.periods()).sum();
                let rate = |topic: &str| {
                    med(runs
                        .iter()
                        .map(|(_, r)| {
                            r.observer_rates
                                .iter()
                                .find(|(t, _)| t == topic)
                                .map_or(0.0, |(_, x)| *x)
                        })
                        .collect())
                };
                let plant_scheduling = runs
                    .last()
                    .map(|(_, r)| r.end.scheduling.clone())
                    .unwrap_or_default();
                let per_start: Vec<String> = changes.iter().map(|c| format!("{c:+.0}")).collect();
                rows.push(row(
                    "5",
                    format!("realtime loop latency with {} extra subscribers on every topic: {spread}; nodes and probe on {scheduling} (issue 6)", layout.subscribers()),
                    format!(
                        "probe p50 {}, p99 {}: p99 change {change:+.1} % (median of {} starts; per start {} %); plant's own p99 {} ({plant_change:+.1} %); missed {missed} of {periods}; each subscription took {:.0} joint_states/s, {:.0} valve_command/s, {:.1} /diagnostics/s; plant {plant_scheduling}",
                        us(p50),
                        us(p99),
                        runs.len(),
                        per_start.join(", "),
                        us(plant),
                        rate(topics::JOINT_STATES),
                        rate(topics::VALVE_COMMAND),
                        rate("/diagnostics"),
                    ),
                    format!(
                        "no extra subscribers, same starts: probe p50 {}, p99 {} (median of {}); plant's own p99 {}; missed {base_missed} of {base_periods}; probe {probe_scheduling}",
                        us(base_p50),
                        us(base_p99),
                        bases.len(),
                        us(base_plant),
                    ),
                    "p99 change < 10 %",
                    format!("{} (range {lo:+.0} … {hi:+.0} %)", verdict(change.abs() < 10.0)),
                ));
            }
        }
    }

    if cfg.parts.contains(&4) {
        progress(&format!(
            "part 4: memory over a realtime run of the cascade, {:.0} s",
            cfg.memory.as_secs_f64()
        ));
        match run_realtime(
            "memory",
            true,
            cfg.memory,
            cfg.warmup,
            Layout::NONE,
            cfg.priority,
            cfg.loop_cpu,
        ) {
            Ok(r) => {
                for t in &r.memory {
                    let (a, b) = (t.first(), t.last());
                    let growth = b.rss_kb as i64 - a.rss_kb as i64;
                    let slope = t.slope_kb_per_min();
                    // "no growth": less than 1 MB over the run and no steady climb in its second half
                    let no_growth = growth < 1024 && (slope.is_nan() || slope <= 64.0);
                    memory_rows.push(row(
                        "4",
                        format!("memory {} (realtime cascade, 1 kHz)", b.exe()),
                        format!(
                            "VmHWM {}; VmRSS {} MB at 0, ¼, ½, ¾, end of {:.0} s ({:+} kB; second half {:+.0} kB/min)",
                            mb(b.hwm_kb), t.quarters(), r.wall_s, growth, slope
                        ),
                        "–",
                        "≤ 50 MB, no growth",
                        verdict(b.hwm_kb <= 50 * 1024 && no_growth),
                    ));
                }
                let p99s: Vec<f64> = r
                    .windows
                    .iter()
                    .map(|w| w.p99)
                    .filter(|x| x.is_finite())
                    .collect();
                memory_rows.push(row(
                    "4",
                    "realtime cascade during the memory run (plant /diagnostics)",
                    format!(
                        "latency p99 {} (median of windows), {} missed of {} periods",
                        us(median(&p99s)),
                        r.missed(),
                        r.periods()
                    ),
                    format!("ping-pong reliable 1 kHz p99 {}", us(pp_p99)),
                    "–",
                    "",
                ));
            }
            Err(e) => {
                failed = true;
                memory_rows.push(row(
                    "4",
                    "memory over a realtime run",
                    format!("FAILED: {}", first_line(&e)),
                    "",
                    "",
                    "",
                ));
                eprintln!("{e}");
            }
        }
    }
    if cfg.parts.contains(&6) {
        progress("part 6: lockstep with a recorder, separate processes and the container");
        for (container, ahead) in [(false, false), (true, false), (false, true), (true, true)] {
            rows.push(
                match lockstep_recorded(container, ahead, cfg.lockstep, 200) {
                    Ok((r, recorded)) => {
                        lockstep_recorded_row(container, ahead, &r, recorded, &pp, bound)
                    }
                    Err(e) => {
                        failed = true;
                        eprintln!("{e}");
                        row(
                            "6",
                            hosting(container, ahead),
                            format!("FAILED: {}", first_line(&e)),
                            "",
                            "",
                            "",
                        )
                    }
                },
            );
        }
        let sim = match in_process_sim_rate(cfg.lockstep) {
            Ok((rate, detail)) => {
                rows.push(row(
                    "6",
                    "closed loop in-process (limbact-sim, no DDS), the same T-MB-50",
                    format!("{rate:.0}× real time ({detail})"),
                    "(baseline)",
                    "–",
                    "",
                ));
                Some(rate)
            }
            Err(e) => {
                failed = true;
                eprintln!("{e}");
                None
            }
        };
        for recorder in [true, false] {
            rows.push(match hosted_scenario_run(recorder, cfg.lockstep) {
                Ok(r) => hosted_scenario_row(&r, &pp, bound, sim),
                Err(e) => {
                    failed = true;
                    eprintln!("{e}");
                    row(
                        "6",
                        "whole graph in limbact_container",
                        format!("FAILED: {}", first_line(&e)),
                        "",
                        "",
                        "",
                    )
                }
            });
        }
    }
    rows.extend(memory_rows);

    println!();
    print_table(&rows);
    println!();
    println!("load average at the end {}", loadavg());
    if failed {
        ExitCode::FAILURE
    } else {
        ExitCode::SUCCESS
    }
}

fn first_line(s: &str) -> &str {
    s.lines().next().unwrap_or("")
}
