//! Closed-loop checks on the reference plant: the parameter files, determinism, numerical
//! convergence, and the paper's qualitative findings.

use limbact_experiments::metrics::BodePoint;
use limbact_experiments::{run_experiment, ExperimentResult, MatrixConfig, ResultMetrics, Setup};

fn params_files() -> Vec<limbact_params::ParamsFile> {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../../params");
    [
        "plant_sim.yaml",
        "torque_controller.yaml",
        "position_controller.yaml",
    ]
    .iter()
    .map(|f| limbact_params::ParamsFile::load(format!("{dir}/{f}")).unwrap())
    .collect()
}

fn run(id: &str, setup: &Setup, matrix: &MatrixConfig) -> ExperimentResult {
    run_experiment(&matrix.find(id).unwrap(), setup, |_, _| {})
        .unwrap()
        .result
}

fn bode_at(r: &ExperimentResult, f: f64) -> BodePoint {
    match &r.metrics {
        ResultMetrics::Torque { bode, .. } => {
            *bode.iter().find(|p| (p.freq_hz - f).abs() < 1e-9).unwrap()
        }
        _ => panic!("{} is not a torque experiment", r.id),
    }
}

fn rise(r: &ExperimentResult) -> f64 {
    match &r.metrics {
        ResultMetrics::Position(m) => m
            .rise_time_s
            .unwrap_or_else(|| panic!("{} never rose", r.id)),
        _ => panic!("{} is not a step", r.id),
    }
}

#[test]
fn the_parameter_files_are_the_built_in_reference_values() {
    let setup = Setup::load(&params_files()).unwrap();
    assert_eq!(setup, Setup::default());
}

#[test]
fn a_bad_parameter_file_is_refused_with_file_node_and_field() {
    let f = limbact_params::ParamsFile::parse(
        "torque_controller:\n  ros__parameters:\n    seha_pi: {p: -1.0}\n",
        "gains.yaml",
    )
    .unwrap();
    let e = Setup::load(&[f]).unwrap_err().to_string();
    assert!(
        e.contains("gains.yaml") && e.contains("torque_controller") && e.contains("seha_pi.p"),
        "{e}"
    );
    let f = limbact_params::ParamsFile::parse(
        "position_controller:\n  ros__parameters:\n    mode: fast\n",
        "gains.yaml",
    )
    .unwrap();
    let e = Setup::load(&[f]).unwrap_err().to_string();
    assert!(e.contains("mode"), "{e}");
}

#[test]
fn runs_are_bit_identical() {
    let setup = Setup::default();
    let matrix = MatrixConfig {
        chirp_duration_s: 2.0,
        ..MatrixConfig::default()
    };
    for id in ["T-MB-15", "P-SEHA-50"] {
        let spec = matrix.find(id).unwrap();
        let a = run_experiment(&spec, &setup, |_, _| {}).unwrap();
        let b = run_experiment(&spec, &setup, |_, _| {}).unwrap();
        assert_eq!(a.samples.len(), b.samples.len());
        for (x, y) in a.samples.iter().zip(&b.samples) {
            assert_eq!(x.u_v.to_bits(), y.u_v.to_bits());
            assert_eq!(x.truth.q_load_rad.to_bits(), y.truth.q_load_rad.to_bits());
            assert_eq!(
                x.truth.chamber_pressure_a_pa.to_bits(),
                y.truth.chamber_pressure_a_pa.to_bits()
            );
        }
        assert_eq!(
            serde_json::to_string(&a.result).unwrap(),
            serde_json::to_string(&b.result).unwrap()
        );
    }
}

fn relative_change(a: f64, b: f64) -> f64 {
    (a - b).abs() / a.abs()
}

#[test]
fn results_converge_in_segments_and_step_size() {
    // each refinement alone: the step halved at 8 segments, then the segments doubled at that
    // step (16 segments need the smaller step: the RK4 check refuses them at 1e-4 s)
    let matrix = MatrixConfig::default();
    let base = Setup::default();
    assert_eq!(
        (base.plant.hose.segments, base.plant.integration.step_s),
        (8, 1.0e-4)
    );
    let mut fine_step = base.clone();
    fine_step.plant.integration.step_s = 5.0e-5;
    let mut more_segments = fine_step.clone();
    more_segments.plant.hose.segments = 16;
    let mut coarse_16 = base.clone();
    coarse_16.plant.hose.segments = 16;
    assert!(
        coarse_16.plant.validate().is_err(),
        "16 segments at 1e-4 s would be the segments-alone case at the base step"
    );
    // a chirp result: linear gain at 5 Hz; a step result: the rise time
    let gain = |s: &Setup| 10f64.powf(bode_at(&run("T-MB-50", s, &matrix), 5.0).gain_db / 20.0);
    let rise_of = |s: &Setup| rise(&run("P-MB-50", s, &matrix));
    let (g8, g8h, g16h) = (gain(&base), gain(&fine_step), gain(&more_segments));
    let (r8, r8h, r16h) = (rise_of(&base), rise_of(&fine_step), rise_of(&more_segments));
    for (what, a, b) in [
        ("gain: h/2 alone (8 segments)", g8, g8h),
        ("gain: 16 segments alone (h = 5e-5 s)", g8h, g16h),
        ("rise: h/2 alone (8 segments)", r8, r8h),
        ("rise: 16 segments alone (h = 5e-5 s)", r8h, r16h),
    ] {
        println!(
            "{what}: {a} vs {b} ({:.3} %)",
            100.0 * relative_change(a, b)
        );
        assert!(
            relative_change(a, b) < 0.005,
            "{what}: {a} vs {b} ({:.3} %)",
            100.0 * relative_change(a, b)
        );
    }
}

#[test]
fn mb_torque_gain_at_5_hz_is_independent_of_amplitude_and_seha_is_not() {
    let setup = Setup::default();
    let matrix = MatrixConfig::default();
    let spread = |family: &str| {
        let g: Vec<f64> = [5, 15, 50]
            .iter()
            .map(|a| bode_at(&run(&format!("T-{family}-{a}"), &setup, &matrix), 5.0).gain_db)
            .collect();
        limbact_experiments::metrics::amplitude_spread_db(&g)
    };
    let mb = spread("MB");
    let seha = spread("SEHA");
    assert!(mb < 1.0, "MB spread at 5 Hz {mb} dB");
    assert!(seha > 1.0, "SEHA spread at 5 Hz {seha} dB");
    // and at 10 Hz the SEHA falls apart at 50 N·m (flow limit), the MB does not
    let g10 = |id: &str| bode_at(&run(id, &setup, &matrix), 10.0).gain_db;
    assert!(g10("T-SEHA-5") - g10("T-SEHA-50") > 3.0);
    assert!((g10("T-MB-5") - g10("T-MB-50")).abs() < 1.0);
}

#[test]
fn seha_pi_position_control_is_much_slower_than_mb() {
    let setup = Setup::default();
    let matrix = MatrixConfig::default();
    for a in [50, 100, 200] {
        let seha = rise(&run(&format!("P-SEHA-{a}"), &setup, &matrix));
        let mb = rise(&run(&format!("P-MB-{a}"), &setup, &matrix));
        assert!(seha > 2.0 * mb, "{a} mrad: SEHA {seha} s vs MB {mb} s");
    }
}
