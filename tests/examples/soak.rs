//! The realtime soak (issue 11; `scripts/soak.sh`, 60 s in `tests/tests/soak.rs`): the realtime
//! cascade (plant_sim rigid/free, torque_controller mb, position_controller mb_cascade,
//! `params/*.yaml`), an external 100 Hz position reference from a process of its own
//! (`reference_source`: stamps = now, like rclpy), two `ros2 topic echo`-style observer processes
//! and, every 5 s, a new DDS participant that joins, discovers the graph and leaves (what every
//! `ros2` CLI call does). A bare 1 kHz SCHED_FIFO timer without DDS runs beside it all as the
//! machine's own limit.
//!
//! Prints: latched faults (target 0), holds, missed periods next to the bare timer's late share,
//! the lifecycle state at the end (target active). Exit status 0 when faults are 0 and the plant
//! is active at the end.
//!
//! ```text
//! soak [--duration-s 600]
//! ```
//! Runs everything in a loopback-only network namespace it makes (root), like the benchmark.

use clap::Parser;
use limbact_tests::diagnostics_log::{value, DiagnosticsLog};
use limbact_tests::graph::bin_dir;
use limbact_tests::loop_cpu::LoopCpu;
use limbact_tests::observers::{ObserverSpec, Observers};
use limbact_tests::{isolate_process, timer_baseline, Graph, Isolation};
use std::process::{Command, ExitCode, Stdio};
use std::time::{Duration, Instant};

#[derive(Parser, Debug)]
#[command(
    about = "Realtime soak of the cascade with an external reference, observers and joining participants"
)]
struct Cli {
    /// how long the soak runs (s)
    #[arg(long, default_value_t = 600.0)]
    duration_s: f64,
    /// seconds between joining participants
    #[arg(long, default_value_t = 5.0)]
    join_every_s: f64,
    /// CPU the loop's processes (plant, both controllers) are pinned to: `last` (the last CPU),
    /// `none` (no pinning) or an index
    #[arg(long, default_value = "last")]
    loop_cpu: LoopCpu,
}

const NS: &str = "/elbow";

fn num(kv: &std::collections::BTreeMap<String, String>, key: &str) -> u64 {
    value(kv, key).parse().unwrap_or(0)
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match isolate_process("soak") {
        Ok(Isolation::Inside) => {}
        Ok(Isolation::RanInChild(status)) => {
            return if status.success() {
                ExitCode::SUCCESS
            } else {
                ExitCode::FAILURE
            }
        }
        Err(e) => {
            eprintln!("soak: cannot make a loopback-only network namespace: {e}");
            return ExitCode::FAILURE;
        }
    }
    match soak(&cli) {
        Ok(true) => ExitCode::SUCCESS,
        Ok(false) => ExitCode::FAILURE,
        Err(e) => {
            eprintln!("soak: {e}");
            ExitCode::FAILURE
        }
    }
}

fn soak(cli: &Cli) -> Result<bool, String> {
    let duration = Duration::from_secs_f64(cli.duration_s);
    let examples = bin_dir().join("examples");
    let observer_exe = examples.join("graph_bench");
    let source_exe = examples.join("reference_source");
    for exe in [&observer_exe, &source_exe] {
        if !exe.exists() {
            return Err(format!("{} not built (scripts/build.sh)", exe.display()));
        }
    }
    let mut graph = Graph::new("soak");
    let loop_cpu = cli.loop_cpu.resolve()?;
    graph
        .pin_to_cpu(loop_cpu)
        .start_node(
            "plant_sim",
            NS,
            &[
                ("time_mode", "realtime"),
                ("mechanics", "rigid"),
                ("load", "free"),
            ],
        )
        .start_node(
            "torque_controller",
            NS,
            &[("time_mode", "realtime"), ("mode", "mb")],
        )
        .start_node(
            "position_controller",
            NS,
            &[("time_mode", "realtime"), ("mode", "mb_cascade")],
        );
    let mut diag = DiagnosticsLog::new();
    diag.wait_for("plant_sim: actuator", Duration::from_secs(30), |_| true);
    let observer = ObserverSpec {
        participants: 1,
        readers: 1,
        insist_reliable: false,
    };
    let _echo_a = Observers::start(&observer_exe, NS, observer)?;
    let _echo_b = Observers::start(&observer_exe, NS, observer)?;
    let start_plant = diag.wait_for("plant_sim: actuator", Duration::from_secs(10), |_| true);
    let bare = timer_baseline::spawn_on(
        duration,
        limbact_node::realtime::DEFAULT_PRIORITY as i32,
        loop_cpu,
    );
    let mut source = Command::new(&source_exe)
        .args([
            "--ns",
            NS,
            "--kind",
            "position",
            "--value",
            "0.0",
            "--rate-hz",
            "100",
        ])
        .args(["--duration-s", &cli.duration_s.to_string()])
        .stdout(Stdio::null())
        .spawn()
        .map_err(|e| format!("cannot start {}: {e}", source_exe.display()))?;
    let t0 = Instant::now();
    let mut joined = 0u32;
    let mut next_join = t0 + Duration::from_secs_f64(cli.join_every_s);
    let mut last_print = t0;
    while t0.elapsed() < duration {
        diag.take();
        if Instant::now() >= next_join {
            next_join += Duration::from_secs_f64(cli.join_every_s);
            // a participant joins, discovers the graph (its subscriptions match) and leaves
            let visitor = ObserverSpec {
                participants: 1,
                readers: 1,
                insist_reliable: false,
            };
            match Observers::start(&observer_exe, NS, visitor) {
                Ok(v) => drop(v),
                Err(e) => eprintln!("soak: a joining participant failed: {e}"),
            }
            joined += 1;
        }
        if last_print.elapsed() >= Duration::from_secs(60) {
            last_print = Instant::now();
            if let Some(p) = diag
                .statuses
                .get("plant_sim: actuator")
                .and_then(|v| v.last())
            {
                eprintln!(
                    "soak {:>4.0} s: plant {} faults {} missed {} of {} periods",
                    t0.elapsed().as_secs_f64(),
                    value(p, "lifecycle_state"),
                    value(p, "faults"),
                    value(p, "missed_periods"),
                    value(p, "periods")
                );
            }
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    let bare = bare.join().map_err(|_| "the bare timer thread panicked")?;
    let end = diag.wait_for("plant_sim: actuator", Duration::from_secs(5), |_| true);
    let position = diag.wait_for("position_controller: loop", Duration::from_secs(5), |_| {
        true
    });
    let torque = diag.wait_for("torque_controller: loop", Duration::from_secs(5), |_| true);
    let _ = source.kill();
    let _ = source.wait();
    graph.check_alive()?;
    let periods = num(&end, "periods").saturating_sub(num(&start_plant, "periods"));
    let missed = num(&end, "missed_periods").saturating_sub(num(&start_plant, "missed_periods"));
    let missed_share = missed as f64 / periods.max(1) as f64;
    let faults = num(&end, "faults");
    println!("soak: {:.0} s realtime cascade, external 100 Hz position reference (separate process, stamps = now), 2 observer processes, {joined} participants joined and left; loop processes pinned to {}", cli.duration_s, loop_cpu.map_or("no CPU (--loop-cpu none)".to_string(), |c| format!("CPU {c}")));
    println!(
        "  latched faults: {faults} (target 0); last fault '{}'",
        value(&end, "last_fault")
    );
    println!(
        "  holds: position controller {} (holding at the end: {}), torque controller {}",
        value(&position, "holds"),
        value(&position, "holding"),
        value(&torque, "holds")
    );
    println!(
        "  missed periods: {missed} of {periods} ({:.3} %); bare 1 kHz timer beside it: {}; ratio {:.2} (target ≤ 2)",
        missed_share * 100.0,
        bare.describe(),
        missed_share / bare.late_share().max(1e-9)
    );
    println!(
        "  missed periods by cause: command late {}, no command {}, timer skipped {} (since start)",
        value(&end, "missed_late_command"),
        value(&end, "missed_no_command"),
        value(&end, "skipped_ticks")
    );
    println!(
        "  plant: dropped commands {}, stale {}, own stalls excused from the command age {}, publish errors {}, latency p99 {} µs (last 1-s window), scheduling {}",
        value(&end, "dropped_commands"),
        value(&end, "dropped_stale"),
        value(&end, "own_stalls_excused"),
        value(&end, "publish_errors"),
        value(&end, "latency_p99_us"),
        value(&end, "scheduling")
    );
    println!(
        "  lifecycle state at the end: {} (target active)",
        value(&end, "lifecycle_state")
    );
    Ok(faults == 0 && value(&end, "lifecycle_state") == "active")
}
