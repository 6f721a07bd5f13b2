//! The scenario node on `/diagnostics` (issue 12: "the README says /diagnostics comes from every
//! node; scenario publishes none"): a short lockstep matrix of two experiments on the real graph,
//! watched by a `/diagnostics` subscriber; each experiment has its status `scenario: experiment
//! <id>` (running while it runs, then done with the periods, the samples recorded and lost, and its
//! metrics) and `scenario: matrix` counts the experiments done.

use limbact_tests::diagnostics_log::{value, DiagnosticsLog};
use limbact_tests::graph::{node_exe, params_file};
use limbact_tests::{isolate, Graph};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

const NS: &str = "/elbow";
const SCENARIO_TIMEOUT: Duration = Duration::from_secs(180);

#[test]
fn scenario_publishes_a_diagnostic_status_per_experiment() {
    if !isolate("scenario_publishes_a_diagnostic_status_per_experiment") {
        return;
    }
    let mut graph = Graph::new("scenario-diagnostics");
    for exe in ["plant_sim", "torque_controller", "position_controller"] {
        graph.start_node(exe, NS, &[]);
    }
    let mut diag = DiagnosticsLog::new();
    let out = std::env::temp_dir().join(format!("limbact-scenario-diag-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let log = out.with_extension("log");
    let mut scenario = Command::new(node_exe("scenario"))
        .arg("--out")
        .arg(&out)
        .args(["--quick", "--only", "T-MB-5,P-MB-10", "--no-report"])
        .args(["--chirp-duration-s", "0.3", "--step-duration-s", "0.2"])
        .args(["--params", &params_file("plant_sim.yaml")])
        .args(["--params", &params_file("torque_controller.yaml")])
        .args(["--params", &params_file("position_controller.yaml")])
        .args(["--ros-args", "-r", &format!("__ns:={NS}")])
        .stdout(Stdio::null())
        .stderr(Stdio::from(std::fs::File::create(&log).expect("log file")))
        .spawn()
        .expect("cannot start scenario");
    let start = Instant::now();
    let status = loop {
        diag.take();
        if let Some(s) = scenario.try_wait().expect("scenario") {
            break s;
        }
        if start.elapsed() > SCENARIO_TIMEOUT {
            let _ = scenario.kill();
            panic!(
                "scenario did not finish within {SCENARIO_TIMEOUT:?}\n{}\n{}",
                std::fs::read_to_string(&log).unwrap_or_default(),
                graph.logs()
            );
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    let scenario_log = std::fs::read_to_string(&log).unwrap_or_default();
    assert!(
        status.success(),
        "scenario failed ({status}):\n{scenario_log}\n{}",
        graph.logs()
    );
    // the last statuses were published before the process ended
    std::thread::sleep(Duration::from_millis(200));
    diag.take();
    let names: Vec<&String> = diag.statuses.keys().collect();
    for (id, periods) in [("T-MB-5", 300usize), ("P-MB-10", 250)] {
        let name = format!("scenario: experiment {id}");
        let seen = diag
            .statuses
            .get(&name)
            .unwrap_or_else(|| panic!("no '{name}' on /diagnostics; statuses seen: {names:?}"));
        let first = &seen[0];
        assert_eq!(value(first, "state"), "running", "{first:?}");
        assert_eq!(value(first, "experiment"), id, "{first:?}");
        let last = seen.last().expect("a status");
        eprintln!("FIGURE {name}: {} statuses, last {last:?}", seen.len());
        assert_eq!(value(last, "state"), "done", "{last:?}");
        assert_eq!(value(last, "result"), "done", "{last:?}");
        assert_eq!(value(last, "_level"), "0", "level OK: {last:?}");
        assert_eq!(
            value(last, "periods_total"),
            periods.to_string(),
            "{last:?}"
        );
        assert_eq!(value(last, "periods_done"), periods.to_string(), "{last:?}");
        assert_eq!(value(last, "progress_percent"), "100.0", "{last:?}");
        assert_eq!(value(last, "samples_lost"), "0", "{last:?}");
        let recorded: usize = value(last, "samples_recorded").parse().expect("a count");
        // joint_states, 3 pressures, hydraulic_state, valve_command, reference and controller
        // states: at least 8 per period
        assert!(
            recorded >= 8 * periods,
            "{recorded} samples for {periods} periods: {last:?}"
        );
    }
    let t = diag.statuses["scenario: experiment T-MB-5"].last().unwrap();
    assert!(value(t, "rms_error").parse::<f64>().is_ok(), "{t:?}");
    let p = diag.statuses["scenario: experiment P-MB-10"]
        .last()
        .unwrap();
    // (a 10 mrad step of 0.2 s need not rise through stiction: its rise time may be null)
    assert!(
        value(p, "steady_state_error").parse::<f64>().is_ok(),
        "{p:?}"
    );
    assert!(p.contains_key("rise_time_s"), "{p:?}");
    let matrix = diag.statuses["scenario: matrix"].last().unwrap();
    assert_eq!(value(matrix, "experiments_done"), "2", "{matrix:?}");
    assert_eq!(value(matrix, "experiments"), "2", "{matrix:?}");
    let _ = std::fs::remove_dir_all(&out);
    let _ = std::fs::remove_file(&log);
}
