//! The container (`limbact_container`, issue 13 item 4) over DDS in loopback-only namespaces: the
//! hosted nodes are separate ROS 2 nodes (their own parameter services, names from node-prefixed
//! rules), the loop topics between them go in-process, every topic is still on DDS (the probe
//! records `joint_states`, `hydraulic_state` and `valve_command` from DDS), and a lockstep run
//! equals the in-process closed loop bit for bit, exactly as the separate processes do
//! (tests/graph.rs): the container changes the transport, never a number.

use limbact_control::{PositionMode, TorqueMode};
use limbact_experiments::LoopKind;
use limbact_hydraulics::{LoadCondition, Mechanics};
use limbact_node::TimeMode;
use limbact_tests::graph::{container_ros_args, params_file};
use limbact_tests::lockstep::{assert_bit_identical, in_process, reference_setup, torque_step};
use limbact_tests::probe::Reference;
use limbact_tests::{isolate, Graph, Probe};
use std::time::Duration;

const DRIVE_TIMEOUT: Duration = Duration::from_secs(120);

/// One graph at a time: on a 2-core machine several graphs at once starve each other.
static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn serial() -> std::sync::MutexGuard<'static, ()> {
    SERIAL.lock().unwrap_or_else(|e| e.into_inner())
}

/// Waits until the container's log says how `input` of `node` is fed, and returns that.
fn input_path(graph: &Graph, input: &str) -> String {
    let start = std::time::Instant::now();
    loop {
        let logs = graph.logs();
        let line = logs
            .lines()
            .find(|l| l.contains(&format!("input {input}: ")));
        if let Some(l) = line {
            return l.split(&format!("input {input}: ")).nth(1).unwrap().into();
        }
        assert!(
            start.elapsed() < Duration::from_secs(30),
            "no start-up line for {input}:\n{logs}"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
}

#[test]
fn container_lockstep_position_cascade_equals_the_in_process_loop_bit_for_bit() {
    let _serial = serial();
    if !isolate("container_lockstep_position_cascade_equals_the_in_process_loop_bit_for_bit") {
        return;
    }
    let ns = "/t";
    let mut graph = Graph::new("container-pos");
    // node-prefixed rules reach one hosted node each; the torque mode comes over its own
    // parameter service below
    graph.start_container(
        "plant_sim,torque_controller,position_controller",
        ns,
        &[
            "-p",
            "plant_sim:mechanics:=rigid",
            "-p",
            "plant_sim:load:=free",
            "-p",
            "position_controller:mode:=mb_cascade",
        ],
    );
    let mut probe = Probe::new(ns, TimeMode::Lockstep);
    probe.wait_for_plant(Duration::from_secs(30));
    let (ok, reason) = probe.set_string("/t/torque_controller", "mode", "mb");
    assert!(ok, "torque_controller's own parameter service: {reason}");
    // each hosted node answers its own services, and only for its own parameters
    let (ok, reason) = probe.set_double("/t/plant_sim", "lockstep_republish_s", 0.05);
    assert!(ok, "plant_sim's own parameter service: {reason}");
    let (ok, _) = probe.set_double("/t/position_controller", "lockstep_republish_s", 0.05);
    assert!(!ok, "position_controller accepted a parameter of plant_sim");
    for node in [
        "/t/torque_controller",
        "/t/position_controller",
        "/t/plant_sim",
    ] {
        let r = probe.reset(node);
        assert!(r.success, "{node}/reset: {}", r.message);
    }
    // the loop inputs between hosted nodes are in-process only; torque_reference and
    // valve_command also keep DDS (the scenario and diagnostic_controller publish them from
    // their own processes here) without taking the co-located copy
    assert_eq!(input_path(&graph, "/t/valve_command"), "in-process + DDS");
    assert_eq!(input_path(&graph, "/t/joint_states"), "in-process");
    assert_eq!(
        input_path(&graph, "/t/torque_controller/state"),
        "in-process"
    );
    assert_eq!(
        input_path(&graph, "/t/torque_reference"),
        "in-process + DDS"
    );
    assert_eq!(input_path(&graph, "/t/position_reference"), "DDS");

    let step = |k: usize| Reference::Position {
        position_rad: if k >= 5 { 0.05 } else { 0.0 },
    };
    let periods = 800;
    let rec = probe.drive(periods, step, DRIVE_TIMEOUT);
    graph.check_alive().unwrap();
    let mut setup = reference_setup();
    setup.plant.mechanics = Mechanics::Rigid;
    setup.plant.load = LoadCondition::Free;
    setup.torque.mode = TorqueMode::Mb;
    setup.position.mode = PositionMode::MbCascade;
    let expected = in_process(&setup, LoopKind::Position, periods, step);
    assert_bit_identical(&rec, &expected, &graph);
    let q_final = rec.joints.last().unwrap().position[1];
    assert!(
        (q_final - 0.05).abs() < 0.05 * 0.05,
        "q_load after 0.8 s = {q_final}"
    );
}

#[test]
fn container_with_plant_and_torque_controller_equals_the_in_process_torque_loop() {
    let _serial = serial();
    if !isolate("container_with_plant_and_torque_controller_equals_the_in_process_torque_loop") {
        return;
    }
    let ns = "/t";
    let mut graph = Graph::new("container-torque");
    graph.start_container(
        "plant_sim,torque_controller",
        ns,
        &[
            "-p",
            "plant_sim:load:=blocked",
            "-p",
            "plant_sim:mechanics:=seha",
            "-p",
            "torque_controller:mode:=seha_pi",
        ],
    );
    let mut probe = Probe::new(ns, TimeMode::Lockstep);
    probe.wait_for_plant(Duration::from_secs(30));
    // without the position controller, valve_command keeps its DDS reader (another process may
    // publish it) and takes only the other writers' samples from it
    assert_eq!(input_path(&graph, "/t/valve_command"), "in-process + DDS");
    let periods = 300;
    let rec = probe.drive(periods, torque_step, DRIVE_TIMEOUT);
    graph.check_alive().unwrap();
    let mut setup = reference_setup();
    setup.plant.mechanics = Mechanics::Seha;
    setup.plant.load = LoadCondition::Blocked;
    setup.torque.mode = TorqueMode::SehaPi;
    let expected = in_process(&setup, LoopKind::Torque, periods, torque_step);
    assert_bit_identical(&rec, &expected, &graph);
    let torque = rec.hydraulic.last().unwrap().spring_torque_nm;
    assert!(torque > 5.0, "spring torque after 0.3 s: {torque}");
}

/// Half in the container, half a separate process: the position controller's `torque_reference`
/// and the plant's `joint_states` to it cross DDS, the rest stays in-process; still bit-identical.
#[test]
fn container_and_a_separate_position_controller_equal_the_in_process_loop() {
    let _serial = serial();
    if !isolate("container_and_a_separate_position_controller_equal_the_in_process_loop") {
        return;
    }
    let ns = "/t";
    let mut graph = Graph::new("container-mixed");
    graph.start_container(
        "plant_sim,torque_controller",
        ns,
        &[
            "-p",
            "plant_sim:mechanics:=rigid",
            "-p",
            "plant_sim:load:=free",
            "-p",
            "torque_controller:mode:=mb",
        ],
    );
    graph.start_node("position_controller", ns, &[("mode", "mb_cascade")]);
    let mut probe = Probe::new(ns, TimeMode::Lockstep);
    probe.wait_for_plant(Duration::from_secs(30));
    let step = |k: usize| Reference::Position {
        position_rad: if k >= 5 { 0.05 } else { 0.0 },
    };
    let periods = 400;
    let rec = probe.drive(periods, step, DRIVE_TIMEOUT);
    graph.check_alive().unwrap();
    let mut setup = reference_setup();
    setup.plant.mechanics = Mechanics::Rigid;
    setup.plant.load = LoadCondition::Free;
    setup.torque.mode = TorqueMode::Mb;
    setup.position.mode = PositionMode::MbCascade;
    let expected = in_process(&setup, LoopKind::Position, periods, step);
    assert_bit_identical(&rec, &expected, &graph);
}

/// The scenario's options for two short experiments of the quick matrix, results into `out`.
fn scenario_options(out: &std::path::Path) -> Vec<String> {
    let mut v: Vec<String> = vec!["--out".into(), out.display().to_string()];
    for a in [
        "--quick",
        "--only",
        "T-MB-5,P-MB-10",
        "--no-report",
        "--no-diagnostic",
        "--chirp-duration-s",
        "0.3",
        "--step-duration-s",
        "0.2",
    ] {
        v.push(a.into());
    }
    for f in [
        "plant_sim.yaml",
        "torque_controller.yaml",
        "position_controller.yaml",
    ] {
        v.push("--params".into());
        v.push(params_file(f));
    }
    v
}

/// How the scenario runs: as its own process next to the graph `start` brings up, or hosted in a
/// container with every other node (`start` then brings up nothing).
enum ScenarioHosting {
    Alone,
    InContainer,
}

/// Runs the scenario on a graph in `ns`; returns each run's `signals.csv` and the scenario's
/// stderr (with the container's log when it is hosted).
fn scenario_runs(
    label: &str,
    ns: &str,
    hosting: ScenarioHosting,
    start: impl FnOnce(&mut Graph),
) -> (Vec<(String, String)>, String) {
    use limbact_tests::graph::node_exe;
    use std::process::{Command, Stdio};
    let mut graph = Graph::new(label);
    start(&mut graph);
    let out = std::env::temp_dir().join(format!("limbact-{label}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let log = out.with_extension("log");
    let ns_rule = format!("__ns:={ns}");
    let mut cmd = match hosting {
        ScenarioHosting::Alone => {
            let mut c = Command::new(node_exe("scenario"));
            c.args(scenario_options(&out))
                .args(["--ros-args", "-r", &ns_rule]);
            c
        }
        ScenarioHosting::InContainer => {
            let nodes =
                "plant_sim,torque_controller,position_controller,diagnostic_controller,scenario";
            let mut c = Command::new(node_exe("limbact_container"));
            c.args(["--nodes", nodes])
                .args(scenario_options(&out))
                .arg("--ros-args")
                .args(container_ros_args(nodes, ns));
            c
        }
    };
    let status = cmd
        .stdout(Stdio::null())
        .stderr(Stdio::from(std::fs::File::create(&log).expect("log file")))
        .status()
        .expect("cannot run the scenario");
    let stderr = std::fs::read_to_string(&log).unwrap_or_default();
    assert!(
        status.success(),
        "scenario failed ({status}):\n{stderr}\n{}",
        graph.logs()
    );
    graph.check_alive().unwrap();
    let runs = limbact_tests::run_signals(&out, &["T-MB-5", "P-MB-10"]);
    (runs, stderr)
}

/// The scenario drives the matrix (parameters, resets, references) the same way on every graph:
/// separate processes, the three nodes in a container, and the scenario hosted in the container
/// with them (every topic it records in-process but `/clock`). Every recorded signal of every run
/// is the same, byte for byte.
#[test]
fn the_scenario_records_the_same_runs_on_the_container_as_on_separate_processes() {
    let _serial = serial();
    if !isolate("the_scenario_records_the_same_runs_on_the_container_as_on_separate_processes") {
        return;
    }
    let (separate, _) = scenario_runs("scenario-separate", "/s", ScenarioHosting::Alone, |g| {
        for exe in ["plant_sim", "torque_controller", "position_controller"] {
            g.start_node(exe, "/s", &[]);
        }
    });
    let (container, _) = scenario_runs("scenario-container", "/c", ScenarioHosting::Alone, |g| {
        g.start_container("plant_sim,torque_controller,position_controller", "/c", &[]);
    });
    let (hosted, log) = scenario_runs(
        "scenario-hosted",
        "/h",
        ScenarioHosting::InContainer,
        |_| {},
    );
    for topic in [
        "joint_states",
        "chamber_a/pressure",
        "supply/pressure",
        "hydraulic_state",
        "valve_command",
        "torque_reference",
        "torque_controller/state",
        "position_controller/state",
    ] {
        let line = format!("[h.scenario]: input /h/{topic}: in-process\n");
        assert!(
            log.contains(&line),
            "no '{line}' in the container's log:\n{log}"
        );
    }
    assert_eq!(separate.len(), 2);
    for (((id, a), (_, b)), (_, c)) in separate.iter().zip(&container).zip(&hosted) {
        let rows = a.lines().count();
        assert!(rows > 100, "{id}: only {rows} lines recorded");
        assert!(
            a == b,
            "{id}: signals.csv differs between separate processes and the container"
        );
        assert!(
            a == c,
            "{id}: signals.csv differs between separate processes and the container hosting the scenario"
        );
    }
}
