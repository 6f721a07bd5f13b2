//! Lockstep across two hosts against one host, in the same run (issue 28, item 6, DDS only):
//! the torque loop (plant + torque controller) driven in lockstep by the probe, with the nodes on
//! the robot host and the probe on the lab host (two namespaces joined by a veth pair,
//! `limbact_tests::hosts`), against the same nodes and probe on one host (the lab namespace's
//! loopback, another ROS namespace). Once over a plain link and once over a link losing 1 % each
//! way. Figures: lockstep rate (periods per second of wall time) and start-up to first sample
//! (robot processes started → first `joint_states` at the probe), each with the one-host
//! baseline of the same run and the ratio.
//!
//! ```sh
//! scripts/build.sh && target/release/examples/across_hosts_bench [--periods N]
//! ```
//! Needs root (network namespaces) and `nft` for the lossy link. Not a test: nothing is asserted.

use limbact_node::TimeMode;
use limbact_ros::env::DiscoveryRange;
use limbact_tests::hosts::{on_lab_host, run_on_two_hosts, wall_ns, RobotProcess};
use limbact_tests::lockstep::torque_step;
use limbact_tests::{Graph, Probe};
use std::process::ExitCode;
use std::time::{Duration, Instant};

const NS: &str = "/b";
/// The one-host baseline's ROS namespace (loopback only; another name, so that it could not be
/// confused with the robot host's nodes even if a sample crossed)
const NS_ONE: &str = "/b1";

fn robot_pc(ns: &str) -> Vec<RobotProcess> {
    vec![
        RobotProcess::node(
            "plant_sim",
            ns,
            &[("mechanics", "rigid"), ("load", "blocked")],
        ),
        RobotProcess::node("torque_controller", ns, &[("mode", "mb")]),
    ]
}

fn periods_from_args() -> Result<usize, String> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    match args.as_slice() {
        [] => Ok(2000),
        [flag, n] if flag == "--periods" => n
            .parse::<usize>()
            .ok()
            .filter(|n| *n > 0)
            .ok_or_else(|| format!("--periods '{n}': must be a whole number above 0")),
        other => Err(format!(
            "unknown arguments {other:?}; usage: across_hosts_bench [--periods N]"
        )),
    }
}

/// Start-up to first sample (s) and the lockstep rate (periods per second) of one run.
fn drive(probe: &mut Probe, started_ns: u64, periods: usize) -> (f64, f64) {
    probe.wait_for_plant(Duration::from_secs(30));
    let first = (wall_ns().saturating_sub(started_ns)) as f64 * 1e-9;
    let t = Instant::now();
    // bounded well inside the smoke test's deadline: a stall panics here, with the periods done,
    // and the parent still tears the namespaces down
    let rec = probe.drive(periods, torque_step, Duration::from_secs(60));
    assert_eq!(rec.valve_v.len(), periods, "the drive recorded a short run");
    (first, periods as f64 / t.elapsed().as_secs_f64())
}

/// The lab host's part: across the link first, then the one-host baseline here.
fn lab_main(periods: usize) -> Result<(), String> {
    let started_ns: u64 = std::env::var("LIMBACT_ROBOT_STARTED_NS")
        .ok()
        .and_then(|v| v.parse().ok())
        .ok_or("LIMBACT_ROBOT_STARTED_NS not set by the parent")?;
    let mut probe = Probe::with_range(NS, TimeMode::Lockstep, DiscoveryRange::Subnet);
    let (first_across, rate_across) = drive(&mut probe, started_ns, periods);
    drop(probe);
    std::env::set_var("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST");
    let mut graph = Graph::new("across-hosts-bench");
    let started_ns = wall_ns();
    for p in robot_pc(NS_ONE) {
        let refs: Vec<&str> = p.ros_args.iter().map(String::as_str).collect();
        graph.start(&p.exe, &refs);
    }
    let mut probe = Probe::new(NS_ONE, TimeMode::Lockstep);
    let (first_one, rate_one) = drive(&mut probe, started_ns, periods);
    graph.check_alive()?;
    println!("RESULT rate_across {rate_across:.1} rate_one {rate_one:.1} first_across {first_across:.3} first_one {first_one:.3}");
    Ok(())
}

fn main() -> ExitCode {
    let periods = match periods_from_args() {
        Ok(p) => p,
        Err(e) => {
            eprintln!("across_hosts_bench: {e}");
            return ExitCode::from(2);
        }
    };
    if on_lab_host() {
        return match lab_main(periods) {
            Ok(()) => ExitCode::SUCCESS,
            Err(e) => {
                eprintln!("across_hosts_bench (lab host): {e}");
                ExitCode::FAILURE
            }
        };
    }
    let args: Vec<String> = std::env::args().skip(1).collect();
    println!(
        "across_hosts_bench: lockstep torque loop, {periods} periods; robot host (plant + torque controller) ↔ lab host (probe) vs one host, same run"
    );
    let mut rows = Vec::new();
    for loss in [0, 1] {
        let run = match run_on_two_hosts(&args, &robot_pc(NS), loss) {
            Ok(r) => r,
            Err(e) => {
                eprintln!("across_hosts_bench: {e}");
                return ExitCode::FAILURE;
            }
        };
        let Some(line) = run
            .lab_stdout
            .lines()
            .find_map(|l| l.strip_prefix("RESULT "))
        else {
            eprintln!("across_hosts_bench: no RESULT line from the lab host");
            return ExitCode::FAILURE;
        };
        let v: Vec<f64> = line
            .split_whitespace()
            .skip(1)
            .step_by(2)
            .filter_map(|x| x.parse().ok())
            .collect();
        let [rate_across, rate_one, first_across, first_one] = v[..] else {
            eprintln!("across_hosts_bench: cannot read '{line}'");
            return ExitCode::FAILURE;
        };
        rows.push((
            loss,
            rate_across,
            rate_one,
            first_across,
            first_one,
            run.dropped,
        ));
    }
    println!(
        "| link | lockstep rate across / one host (periods/s) | ratio | start-up to first sample across / one host (s) | ratio | packets dropped (to robot, to lab) |"
    );
    println!("|---|---|---|---|---|---|");
    for (loss, ra, ro, fa, fo, (dr, dl)) in rows {
        println!(
            "| {} | {ra:.0} / {ro:.0} | {:.2} | {fa:.2} / {fo:.2} | {:.2} | {dr}, {dl} |",
            if loss == 0 {
                "veth".to_string()
            } else {
                format!("veth, {loss} % loss each way")
            },
            ra / ro,
            fa / fo
        );
    }
    ExitCode::SUCCESS
}
