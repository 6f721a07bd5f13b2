//! The joint across two hosts over DDS (issue 28): the robot PC (plant and both controllers) and
//! the lab PC (the probe that sends references and records, as the scenario and recorders do) are
//! two network namespaces joined by a veth pair this test makes (`limbact_tests::hosts`). Lockstep
//! runs equal the in-process closed loop bit for bit, also over a link that loses 1 % of the
//! packets each way and when the cable is pulled for 2 s in the middle of the run.

use limbact_experiments::LoopKind;
use limbact_hydraulics::{LoadCondition, Mechanics};
use limbact_msgs::sensor_msgs::JointState;
use limbact_node::TimeMode;
use limbact_ros::env::DiscoveryRange;
use limbact_tests::diagnostics_log::{value, DiagnosticsLog};
use limbact_tests::hosts::{set_lab_link, with_robot_host, with_robot_host_over, RobotProcess};
use limbact_tests::lockstep::{assert_bit_identical, in_process, reference_setup};
use limbact_tests::probe::Reference;
use limbact_tests::{Graph, Probe};
use std::time::{Duration, Instant};

const NS: &str = "/t";
const PERIODS: usize = 800;

/// One run at a time: on a 2-core machine two graphs at once starve each other.
static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn serial() -> std::sync::MutexGuard<'static, ()> {
    SERIAL.lock().unwrap_or_else(|e| e.into_inner())
}

fn robot_pc() -> Vec<RobotProcess> {
    vec![
        RobotProcess::node("plant_sim", NS, &[("mechanics", "rigid"), ("load", "free")]),
        RobotProcess::node("torque_controller", NS, &[("mode", "mb")]),
        RobotProcess::node("position_controller", NS, &[("mode", "mb_cascade")]),
    ]
}

fn step(k: usize) -> Reference {
    Reference::Position {
        position_rad: if k >= 5 { 0.05 } else { 0.0 },
    }
}

/// On the lab host: drives the position cascade on the robot host in lockstep; `at_period` is
/// called once per period with its index (before its reference is sent).
fn drive_from_the_lab(mut at_period: impl FnMut(usize)) {
    let mut probe = Probe::with_range(NS, TimeMode::Lockstep, DiscoveryRange::Subnet);
    probe.wait_for_plant(Duration::from_secs(60));
    let driving = Instant::now();
    let rec = probe.drive(
        PERIODS,
        |k| {
            at_period(k);
            step(k)
        },
        Duration::from_secs(180),
    );
    let mut setup = reference_setup();
    setup.plant.mechanics = Mechanics::Rigid;
    setup.plant.load = LoadCondition::Free;
    setup.torque.mode = limbact_control::TorqueMode::Mb;
    setup.position.mode = limbact_control::PositionMode::MbCascade;
    println!(
        "FIGURE lockstep across two hosts: {PERIODS} periods in {:?}",
        driving.elapsed()
    );
    let expected = in_process(&setup, LoopKind::Position, PERIODS, step);
    // the robot host's processes are not children of this one: their logs come with a failure
    // from the parent; the graph here is empty
    assert_bit_identical(&rec, &expected, &Graph::new("lab"));
    let q_final = rec.joints.last().expect("recorded").position[1];
    assert!(
        (q_final - 0.05).abs() < 0.05 * 0.05,
        "q_load after 0.8 s = {q_final}"
    );
}

#[test]
fn lockstep_cascade_across_two_hosts_equals_the_in_process_loop_bit_for_bit() {
    let _serial = serial();
    if with_robot_host(
        "lockstep_cascade_across_two_hosts_equals_the_in_process_loop_bit_for_bit",
        &robot_pc(),
    ) {
        drive_from_the_lab(|_| {});
    }
}

/// The cable pulled for 2 s from period 300 on (by a second thread, while the probe goes on
/// sending into the dead link): the lockstep run waits, reliable DDS resends what was lost once
/// the cable is back, and the numbers are the same bit for bit.
#[test]
fn lockstep_across_two_hosts_survives_the_cable_pulled_for_2_s_bit_for_bit() {
    let _serial = serial();
    if with_robot_host(
        "lockstep_across_two_hosts_survives_the_cable_pulled_for_2_s_bit_for_bit",
        &robot_pc(),
    ) {
        let mut cable: Option<std::thread::JoinHandle<Result<Duration, String>>> = None;
        let start = Instant::now();
        drive_from_the_lab(|k| {
            if k == 300 {
                set_lab_link(false).expect("cable down");
                cable = Some(std::thread::spawn(|| {
                    let down = Instant::now();
                    std::thread::sleep(Duration::from_secs(2));
                    set_lab_link(true)?;
                    Ok(down.elapsed())
                }));
            }
        });
        let down = cable
            .expect("the cable was never pulled")
            .join()
            .expect("cable thread")
            .expect("cable up again");
        assert!(down >= Duration::from_secs(2), "cable down for {down:?}");
        println!(
            "cable down for {down:?}; discovery and the 800 periods took {:?}",
            start.elapsed()
        );
    }
}

/// 1 % of the packets lost in each direction (nftables; this kernel has no `netem`, so the 2 ms
/// delay of the issue is not added, decision 0025): reliable DDS resends, the run is slower and
/// the same bit for bit.
#[test]
fn lockstep_across_two_hosts_over_a_link_losing_1_percent_equals_the_in_process_loop() {
    let _serial = serial();
    match with_robot_host_over(
        "lockstep_across_two_hosts_over_a_link_losing_1_percent_equals_the_in_process_loop",
        &robot_pc(),
        1,
    ) {
        None => drive_from_the_lab(|_| {}),
        Some((to_robot, to_lab)) => {
            println!(
                "packets dropped: {to_robot} towards the robot host, {to_lab} towards the lab host"
            );
            assert!(
                to_robot > 0 && to_lab > 0,
                "the link lost nothing ({to_robot}, {to_lab}): the loss rules did not apply"
            );
        }
    }
}

/// The scenario's options for two short experiments of the quick matrix, results into `out`.
fn scenario_options(out: &std::path::Path) -> Vec<String> {
    let mut v: Vec<String> = vec!["--out".into(), out.display().to_string()];
    v.extend(
        [
            "--quick",
            "--only",
            "T-MB-5,P-MB-10",
            "--no-report",
            "--no-diagnostic",
            "--chirp-duration-s",
            "0.3",
            "--step-duration-s",
            "0.2",
        ]
        .map(String::from),
    );
    for f in [
        "plant_sim.yaml",
        "torque_controller.yaml",
        "position_controller.yaml",
    ] {
        v.push("--params".into());
        v.push(limbact_tests::graph::params_file(f));
    }
    v
}

/// Runs the scenario here (the lab host) against the nodes of `/s` on the domain of the process
/// environment; each run's `signals.csv`.
fn scenario_signals(label: &str, graph: &mut Graph) -> Vec<(String, String)> {
    let out = std::env::temp_dir().join(format!("limbact-hosts-{label}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let log = out.with_extension("log");
    let status = std::process::Command::new(limbact_tests::graph::node_exe("scenario"))
        .args(scenario_options(&out))
        .args(["--ros-args", "-r", &format!("__ns:={NS}")])
        .stdout(std::process::Stdio::null())
        .stderr(std::fs::File::create(&log).expect("log file"))
        .status()
        .expect("cannot run the scenario");
    assert!(
        status.success(),
        "scenario ({label}) failed ({status}):\n{}\n{}",
        std::fs::read_to_string(&log).unwrap_or_default(),
        graph.logs()
    );
    graph.check_alive().unwrap();
    let runs = limbact_tests::run_signals(&out, &["T-MB-5", "P-MB-10"]);
    let _ = std::fs::remove_dir_all(&out);
    runs
}

/// The scenario on the lab PC drives the nodes on the robot PC (parameters, resets, references)
/// and records the same signals, byte for byte, as the same scenario with the same nodes on one
/// host (the lab namespace's loopback, another DDS domain so the two graphs cannot meet).
#[test]
fn the_scenario_on_the_lab_host_records_the_same_runs_as_on_one_host() {
    let _serial = serial();
    let robot: Vec<RobotProcess> = ["plant_sim", "torque_controller", "position_controller"]
        .iter()
        .map(|exe| RobotProcess::node(exe, NS, &[]))
        .collect();
    if !with_robot_host(
        "the_scenario_on_the_lab_host_records_the_same_runs_as_on_one_host",
        &robot,
    ) {
        return;
    }
    let across = scenario_signals("across", &mut Graph::new("hosts-across"));
    // one host: the same three nodes here, on loopback, domain 1
    std::env::set_var("ROS_DOMAIN_ID", "1");
    std::env::set_var("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST");
    let mut graph = Graph::new("hosts-one");
    for exe in ["plant_sim", "torque_controller", "position_controller"] {
        graph.start_node(exe, NS, &[]);
    }
    let one = scenario_signals("one", &mut graph);
    assert_eq!(across.len(), 2);
    for ((id, a), (_, b)) in across.iter().zip(&one) {
        let rows = a.lines().count();
        assert!(rows > 100, "{id}: only {rows} lines recorded");
        assert!(
            a == b,
            "{id}: signals.csv differs between the scenario across two hosts and on one host"
        );
    }
}

fn torque(nm: f64) -> Option<Reference> {
    Some(Reference::Torque {
        torque_nm: nm,
        rate_nm_s: 0.0,
    })
}

/// A reference that starts at the measured torque (long enough for a controller still
/// discovering its peers to arm on it) and then asks for `nm`.
fn ramp_in(nm: f64) -> impl FnMut(f64, &JointState) -> Option<Reference> {
    move |t, js| torque(if t < 0.3 { js.effort[1] } else { nm })
}

/// Follows with the measured torque until the controller answers, at most 30 s.
fn warm_up(probe: &mut Probe) {
    for _ in 0..300 {
        let (_, commands) = probe.follow(Duration::from_millis(100), |_, js| torque(js.effort[1]));
        if !commands.is_empty() {
            return;
        }
    }
    panic!("the torque controller never answered across the link");
}

/// The realtime SEHA torque loop on a blocked load: plant and torque controller on the robot PC.
fn realtime_robot_pc() -> Vec<RobotProcess> {
    vec![
        RobotProcess::node(
            "plant_sim",
            NS,
            &[
                ("time_mode", "realtime"),
                ("mechanics", "seha"),
                ("load", "blocked"),
            ],
        ),
        RobotProcess::node(
            "torque_controller",
            NS,
            &[("time_mode", "realtime"), ("mode", "seha_pi")],
        ),
    ]
}

/// Realtime over a link losing 1 % each way: a lost reference sample is replaced by the next one
/// a period (1 ms) later, far inside the controller's 0.1 s reference timeout, so the stop categories see
/// nothing to stop for: no hold, no latch, the loop follows the lab's reference throughout.
#[test]
fn realtime_over_a_link_losing_1_percent_the_loop_follows_without_a_hold_or_a_latch() {
    let _serial = serial();
    match with_robot_host_over(
        "realtime_over_a_link_losing_1_percent_the_loop_follows_without_a_hold_or_a_latch",
        &realtime_robot_pc(),
        1,
    ) {
        Some((to_robot, to_lab)) => {
            println!(
                "packets dropped: {to_robot} towards the robot host, {to_lab} towards the lab host"
            );
            assert!(
                to_robot > 0 && to_lab > 0,
                "the link lost nothing ({to_robot}, {to_lab}): the loss rules did not apply"
            );
        }
        None => {
            let mut probe = Probe::with_range(NS, TimeMode::Realtime, DiscoveryRange::Subnet);
            let mut diag = DiagnosticsLog::with_range(DiscoveryRange::Subnet);
            probe.wait_for_plant(Duration::from_secs(60));
            warm_up(&mut probe);
            let (seen, commands) = probe.follow(Duration::from_secs(3), ramp_in(10.0));
            let moving = seen.iter().filter(|s| s.applied_u_v != 0.0).count();
            let name = "torque_controller: loop";
            let end = diag.wait_for(name, Duration::from_secs(10), |kv| {
                value(kv, "armed") == "true"
            });
            let plant = diag.wait_for("plant_sim: actuator", Duration::from_secs(10), |_| true);
            eprintln!(
                "FIGURE realtime over 1 % loss: {} states and {} commands seen on the lab host in 3 s, {moving} with a non-zero valve command; controller holds {} holding {}; plant {} faults {}",
                seen.len(),
                commands.len(),
                value(&end, "holds"),
                value(&end, "holding"),
                value(&plant, "lifecycle_state"),
                value(&plant, "faults"),
            );
            assert!(
                moving > 1000,
                "the loop did not follow: {moving} periods moving"
            );
            assert_eq!(
                value(&end, "holds"),
                "0",
                "a hold over a lossy link: {end:?}"
            );
            assert_eq!(value(&plant, "lifecycle_state"), "active", "{plant:?}");
            assert_eq!(value(&plant, "faults"), "0", "the plant latched: {plant:?}");
        }
    }
}

/// Realtime, the torque loop on the robot PC (plant and controller on one host), its reference
/// from the lab PC; the cable pulled for 2 s. The stop categories decide (decision 0010): the late
/// reference is a controlled hold (Stop 2) at the controller, not latched; the plant's own
/// controller keeps answering, so nothing latches at the plant. With the cable back and a fresh
/// reference near the measured torque the loop follows again by itself, no reset.
#[test]
fn realtime_the_cable_to_the_lab_pulled_for_2_s_is_a_controlled_hold_not_a_latch() {
    let _serial = serial();
    if !with_robot_host(
        "realtime_the_cable_to_the_lab_pulled_for_2_s_is_a_controlled_hold_not_a_latch",
        &realtime_robot_pc(),
    ) {
        return;
    }
    let mut probe = Probe::with_range(NS, TimeMode::Realtime, DiscoveryRange::Subnet);
    let mut diag = DiagnosticsLog::with_range(DiscoveryRange::Subnet);
    probe.wait_for_plant(Duration::from_secs(60));
    warm_up(&mut probe);
    let (seen, _) = probe.follow(Duration::from_millis(800), ramp_in(10.0));
    assert!(
        seen.iter().rev().take(100).any(|s| s.applied_u_v != 0.0),
        "the loop never ran with the lab's reference"
    );

    set_lab_link(false).expect("cable down");
    std::thread::sleep(Duration::from_secs(2));
    set_lab_link(true).expect("cable up");

    let name = "torque_controller: loop";
    // the lab sends nothing yet: the controller still holds when its diagnostics come through
    let held = diag.wait_for(name, Duration::from_secs(30), |kv| {
        value(kv, "holds") == "1" && value(kv, "holding") == "true"
    });
    assert!(
        value(&held, "_message").contains("controlled hold"),
        "the hold is not told on /diagnostics: {held:?}"
    );
    let plant = diag.wait_for("plant_sim: actuator", Duration::from_secs(30), |_| true);
    assert_eq!(value(&plant, "lifecycle_state"), "active", "{plant:?}");
    assert_eq!(value(&plant, "faults"), "0", "the plant latched: {plant:?}");
    // back: a fresh reference near the measured torque, then the step again; no reset
    let (seen, commands) = probe.follow(Duration::from_millis(1500), ramp_in(10.0));
    assert!(
        !seen.is_empty() && !commands.is_empty(),
        "no traffic after the cable came back"
    );
    let end = diag.wait_for(name, Duration::from_secs(10), |kv| {
        value(kv, "holding") == "false" && value(kv, "armed") == "true"
    });
    assert_eq!(value(&end, "holds"), "1", "one hold for one cut: {end:?}");
    let moving = seen
        .iter()
        .rev()
        .take(200)
        .filter(|s| s.applied_u_v != 0.0)
        .count();
    assert!(moving > 0, "did not follow again after the cable came back");
    let plant = diag.wait_for("plant_sim: actuator", Duration::from_secs(10), |_| true);
    eprintln!(
        "FIGURE cable to the lab pulled 2 s (realtime): controller holds {}, resumed (holding {}, armed {}); {moving} of the last 200 periods with a non-zero valve command; plant {} faults {} missed periods {}",
        value(&end, "holds"),
        value(&end, "holding"),
        value(&end, "armed"),
        value(&plant, "lifecycle_state"),
        value(&plant, "faults"),
        value(&plant, "missed_periods"),
    );
    assert_eq!(value(&plant, "faults"), "0", "the plant latched: {plant:?}");
}

/// `ROS_AUTOMATIC_DISCOVERY_RANGE` decides who sees a node across hosts: of two realtime plants on
/// the robot host, the one with `SUBNET` streams to the lab host, the ones with `LOCALHOST` and
/// `OFF` (treated as LOCALHOST, decision 0005) are never seen there.
#[test]
fn the_discovery_range_decides_which_robot_nodes_the_lab_host_sees() {
    let _serial = serial();
    let plant = |ns: &str, range: &str| {
        RobotProcess::node("plant_sim", ns, &[("time_mode", "realtime")])
            .with_env("ROS_AUTOMATIC_DISCOVERY_RANGE", range)
    };
    let robot = vec![
        plant("/subnet", "SUBNET"),
        plant("/localhost", "LOCALHOST"),
        plant("/off", "OFF"),
    ];
    if !with_robot_host(
        "the_discovery_range_decides_which_robot_nodes_the_lab_host_sees",
        &robot,
    ) {
        return;
    }
    let mut seen_plant = Probe::with_range("/subnet", TimeMode::Realtime, DiscoveryRange::Subnet);
    let mut localhost = Probe::with_range("/localhost", TimeMode::Realtime, DiscoveryRange::Subnet);
    let mut off = Probe::with_range("/off", TimeMode::Realtime, DiscoveryRange::Subnet);
    // the SUBNET plant is seen (so discovery across the cable works in this run) ...
    seen_plant.wait_for_plant(Duration::from_secs(60));
    let (streamed, _) = seen_plant.follow(Duration::from_millis(500), |_, _| None);
    assert!(!streamed.is_empty(), "the SUBNET plant stopped streaming");
    // ... and the other two, started at the same time, not even after 5 s more
    let (from_localhost, _) = localhost.follow(Duration::from_secs(5), |_, _| None);
    let (from_off, _) = off.follow(Duration::from_millis(500), |_, _| None);
    println!(
        "states seen on the lab host: SUBNET plant {} in 0.5 s, LOCALHOST plant {}, OFF plant {} in 5.5 s",
        streamed.len(),
        from_localhost.len(),
        from_off.len()
    );
    assert!(
        from_localhost.is_empty(),
        "a LOCALHOST node was seen across the cable"
    );
    assert!(from_off.is_empty(), "an OFF node was seen across the cable");
}

/// The two-host benchmark program (`examples/across_hosts_bench.rs`) runs and prints its table
/// (a short run: the figures themselves are judged in docs/across-machines.md, never here).
#[test]
fn the_across_hosts_benchmark_runs_and_prints_its_table() {
    let _serial = serial();
    let exe = limbact_tests::graph::bin_dir().join("examples/across_hosts_bench");
    assert!(
        exe.exists(),
        "{} not built: `cargo build --release --workspace --examples` (scripts/build.sh)",
        exe.display()
    );
    let done = limbact_tests::deadline::run_with_deadline(
        std::process::Command::new(&exe).args(["--periods", "200"]),
        // beyond the program's own bounds (2 × 2 × (30 s discovery + 60 s drive)): it fails and
        // cleans up by itself first
        Duration::from_secs(480),
    )
    .unwrap_or_else(|e| panic!("across_hosts_bench: {e}"));
    assert!(
        done.status.success(),
        "across_hosts_bench failed ({}):\n{}\n{}",
        done.status,
        done.stdout,
        done.stderr
    );
    for row in ["| veth | ", "| veth, 1 % loss each way | "] {
        assert!(
            done.stdout.lines().any(|l| l.starts_with(row)),
            "no '{row}…' row in:\n{}",
            done.stdout
        );
    }
    print!("{}", done.stdout);
}
