//! The diagnostic measurement on the node graph (issue 16): the scenario runs a `D-*` experiment
//! over DDS (`plant_sim` with `load: arm` publishing `interaction_torque` and `arm_state`,
//! `diagnostic_controller` in transparent mode and tracking the perturbations, lockstep, in a
//! loopback-only namespace) and the result equals the in-process study bit for bit: the same
//! trials (every sample of the reach, the first baseline and the first perturbed trial: encoder
//! angle, cuff sensor, true arm signals, torque reference, valve command) and the same
//! identification of every repetition, for the three families (SEHA on `mechanics: seha`, MB and
//! MBFF on `rigid`). The relaxed arm and a short protocol (1 baseline, 2 repetitions, 1 s trials:
//! 4000 controller periods per family) keep it within the suite's time.

use limbact_control::DiagnosticFamily;
use limbact_experiments::diagnostic::{run_study, StudyConfig, TrialSample};
use limbact_experiments::Setup;
use limbact_tests::graph::{node_exe, params_file};
use limbact_tests::{isolate, Graph};
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

const NS: &str = "/elbow";
const SCENARIO_TIMEOUT: Duration = Duration::from_secs(300);
const SETS: [&str; 3] = [
    "protocol.baselines=1",
    "protocol.repetitions=2",
    "protocol.trial_s=1.0",
];

fn reference_setup() -> Setup {
    let files: Vec<_> = [
        "plant_sim.yaml",
        "torque_controller.yaml",
        "position_controller.yaml",
    ]
    .iter()
    .map(|f| limbact_params::ParamsFile::load(params_file(f)).unwrap())
    .collect();
    Setup::load(&files).unwrap()
}

/// A trial CSV of the results folder (every f64 written in its shortest exact form).
fn read_trial(path: &Path) -> Vec<Vec<f64>> {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    text.lines()
        .skip(1)
        .map(|l| {
            l.split(',')
                .map(|c| {
                    c.parse::<f64>()
                        .unwrap_or_else(|e| panic!("{}: '{c}': {e}", path.display()))
                })
                .collect()
        })
        .collect()
}

fn row(s: &TrialSample) -> [f64; 10] {
    [
        s.t_s,
        s.q_measured_rad,
        s.torque_interaction_measured_nm,
        s.q_rad,
        s.torque_interaction_nm,
        s.equilibrium_rad,
        s.q_reference_rad,
        f64::from(u8::from(s.tracking)),
        s.torque_reference_nm,
        s.u_v,
    ]
}

const COLUMNS: [&str; 10] = [
    "t_s",
    "q_measured_rad",
    "torque_interaction_measured_nm",
    "q_rad",
    "torque_interaction_nm",
    "equilibrium_rad",
    "q_reference_rad",
    "tracking",
    "torque_reference_nm",
    "u_v",
];

fn assert_same_trial(what: &str, graph: &[Vec<f64>], in_process: &[TrialSample]) {
    assert_eq!(graph.len(), in_process.len(), "{what}: periods");
    for (k, (g, s)) in graph.iter().zip(in_process).enumerate() {
        for (c, (a, b)) in g.iter().zip(row(s)).enumerate() {
            let same = a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan());
            assert!(
                same,
                "{what}: {} differs at period {k}: graph {a} vs in-process {b}",
                COLUMNS[c]
            );
        }
    }
}

/// Runs the scenario's D-RELAXED-MB with the short protocol, on the graph or in-process; returns
/// its wall time.
fn run_scenario(graph: &Graph, out: &Path, on_graph: bool) -> Duration {
    let _ = std::fs::remove_dir_all(out);
    let log = out.with_extension("log");
    let mut cmd = Command::new(node_exe("scenario"));
    cmd.arg("--out")
        .arg(out)
        .args(["--quick", "--diagnostic-only"])
        .args(["--diagnostic-families", "seha,mb,mbff"]);
    if on_graph {
        cmd.arg("--diagnostic-graph");
    }
    for s in SETS {
        cmd.args(["--diagnostic-set", s]);
    }
    let mut scenario = cmd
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
        std::thread::sleep(Duration::from_millis(50));
    };
    let wall = start.elapsed();
    let scenario_log = std::fs::read_to_string(&log).unwrap_or_default();
    assert!(
        status.success(),
        "scenario (on the graph: {on_graph}) failed ({status}):\n{scenario_log}\n{}",
        graph.logs()
    );
    let _ = std::fs::remove_file(&log);
    wall
}

fn results_json(out: &Path) -> serde_json::Value {
    serde_json::from_str(
        &std::fs::read_to_string(out.join("diagnostic").join("diagnostic.json")).unwrap(),
    )
    .unwrap()
}

/// Largest relative difference between the numbers of two JSON values of the same shape.
fn max_relative_difference(a: &serde_json::Value, b: &serde_json::Value, path: &str) -> f64 {
    use serde_json::Value;
    match (a, b) {
        (Value::Object(x), Value::Object(y)) => {
            assert_eq!(x.len(), y.len(), "{path}: fields");
            x.iter()
                .map(|(k, v)| max_relative_difference(v, &y[k], &format!("{path}.{k}")))
                .fold(0.0, f64::max)
        }
        (Value::Array(x), Value::Array(y)) => {
            assert_eq!(x.len(), y.len(), "{path}: length");
            x.iter()
                .zip(y)
                .enumerate()
                .map(|(i, (v, w))| max_relative_difference(v, w, &format!("{path}[{i}]")))
                .fold(0.0, f64::max)
        }
        (Value::Number(x), Value::Number(y)) => {
            let (x, y) = (x.as_f64().unwrap(), y.as_f64().unwrap());
            if x == y {
                0.0
            } else {
                (x - y).abs() / x.abs().max(y.abs())
            }
        }
        _ => {
            assert_eq!(a, b, "{path}");
            0.0
        }
    }
}

#[test]
fn lockstep_diagnostic_experiment_on_the_graph_equals_the_in_process_study_bit_for_bit() {
    if !isolate(
        "lockstep_diagnostic_experiment_on_the_graph_equals_the_in_process_study_bit_for_bit",
    ) {
        return;
    }
    let mut graph = Graph::new("diagnostic-graph");
    // the torque controller runs idle next to the diagnostic controller, as in the main job
    for exe in ["plant_sim", "torque_controller", "diagnostic_controller"] {
        graph.start_node(exe, NS, &[]);
    }
    let out = std::env::temp_dir().join(format!("limbact-diag-graph-{}", std::process::id()));
    let wall = run_scenario(&graph, &out, true);
    let out_in_process =
        std::env::temp_dir().join(format!("limbact-diag-inproc-{}", std::process::id()));
    let wall_in_process = run_scenario(&graph, &out_in_process, false);
    graph.check_alive().unwrap();

    // the same study in-process, in this test
    let setup = reference_setup();
    let mut config = StudyConfig::from_setup(&setup);
    for s in SETS {
        config.apply_set(s).unwrap();
    }
    let started = Instant::now();
    let runs = run_study(&setup, &config, &DiagnosticFamily::ALL, true, |_, _| {}).unwrap();
    let in_process_s = started.elapsed().as_secs_f64();
    assert_eq!(runs.len(), 3);
    eprintln!(
        "FIGURE D-RELAXED-* in-process in this test: {in_process_s:.2} s (3 families × 4 trials, 12 000 periods)"
    );

    for run in &runs {
        let expected = &run.result;
        let dir = out
            .join("diagnostic")
            .join("relaxed")
            .join(expected.family.label().to_lowercase());
        assert_same_trial(
            &format!("{} reach", expected.family.label()),
            &read_trial(&dir.join("reach.csv")),
            &expected.reach,
        );
        assert_same_trial(
            &format!("{} baseline", expected.family.label()),
            &read_trial(&dir.join("baseline.csv")),
            &expected.baseline,
        );
        assert_same_trial(
            &format!("{} perturbed", expected.family.label()),
            &read_trial(&dir.join("perturbed.csv")),
            &expected.perturbed,
        );
        // it did what the measurement is for: the perturbation moved the arm, both repetitions were
        // identified
        assert!(expected.perturbed.iter().any(|s| s.tracking));
        assert!(expected.reach.iter().all(|s| !s.tracking));
        let reps = &expected.identification.repetitions;
        assert_eq!(reps.len(), 2);
        assert!(reps.iter().all(|r| r.estimate.is_some()), "{reps:?}");
    }
    // the whole result (transparency, every repetition's estimate): the graph's run equals the
    // scenario's own in-process run to the bit (the same binary, the same analysis code)
    let json = results_json(&out);
    let json_in_process = results_json(&out_in_process);
    assert_eq!(json["config"]["ran_on"], "node graph");
    assert_eq!(json_in_process["config"]["ran_on"], "in-process");
    assert_eq!(
        json["results"], json_in_process["results"],
        "transparency and identification (every repetition) on the graph differ from the scenario's in-process study"
    );
    for family in ["seha", "mb", "mbff"] {
        for file in ["reach.csv", "baseline.csv", "perturbed.csv"] {
            let sub = Path::new("diagnostic")
                .join("relaxed")
                .join(family)
                .join(file);
            assert_eq!(
                std::fs::read(out.join(&sub)).unwrap(),
                std::fs::read(out_in_process.join(&sub)).unwrap(),
                "{family} {file}"
            );
        }
    }
    // against this test's own build of the study: the trials are equal to the bit (above); the
    // least-squares estimates may differ in the last digits, since this binary and the scenario's
    // compile the identification separately (see docs/diagnostic-measurement.md, "Where it runs")
    let results: Vec<_> = runs.iter().map(|r| r.result.clone()).collect();
    let rel = max_relative_difference(
        &json["results"],
        &serde_json::to_value(&results).unwrap(),
        "results",
    );
    eprintln!("FIGURE largest relative difference of the result against this test's in-process build: {rel:e}");
    assert!(rel <= 1e-12, "{rel:e}");
    eprintln!(
        "FIGURE wall time: scenario on the graph {:.1} s, scenario in-process {:.1} s (both with DDS start-up)",
        wall.as_secs_f64(),
        wall_in_process.as_secs_f64()
    );
    for expected in &results {
        eprintln!(
            "FIGURE D-RELAXED-{} identification (graph = in-process): K {:.3} N·m/rad (true {}), B {:.3} N·m·s/rad (true {}), J {:.4} kg·m² (true {}), transparent RMS {:.3} N·m",
            expected.family.label().to_uppercase(),
            expected.identification.stiffness_nm_per_rad.mean,
            expected.truth.stiffness_nm_per_rad,
            expected.identification.damping_nm_s_per_rad.mean,
            expected.truth.damping_nm_s_per_rad,
            expected.identification.inertia_kg_m2.mean,
            expected.truth.inertia_kg_m2,
            expected.transparency.rms_nm
        );
    }
    let _ = std::fs::remove_dir_all(&out);
    let _ = std::fs::remove_dir_all(&out_in_process);
}
