//! The report of a small synthetic matrix: every figure in SVG (and PNG when a font is found), a
//! table per loop, the paper's numbers, a verdict per finding, and an index.html that shows them all.

use limbact_experiments::{evaluate, MatrixConfig};
use limbact_report::{findings, write_report, RunTrace};

fn traces() -> Vec<RunTrace> {
    let matrix = MatrixConfig {
        chirp_duration_s: 1.0,
        step_amplitudes_rad: vec![0.01, 0.05],
        step_duration_s: 0.2,
        ..MatrixConfig::default()
    };
    matrix
        .experiments()
        .into_iter()
        .map(|spec| {
            let n = (spec.duration_s / 1e-3).round() as usize;
            let time_s: Vec<f64> = (0..n).map(|k| k as f64 * 1e-3).collect();
            let reference: Vec<f64> = time_s.iter().map(|t| spec.reference.value(*t)).collect();
            // a first-order lag of 10 ms as the "plant"
            let mut y = 0.0;
            let output = reference
                .iter()
                .map(|r| {
                    y += (r - y) * 0.1;
                    y
                })
                .collect();
            RunTrace {
                spec,
                time_s,
                reference,
                output,
            }
        })
        .collect()
}

#[test]
fn a_report_with_every_figure_table_and_finding() {
    let traces = traces();
    let results: Vec<_> = traces
        .iter()
        .map(|t| evaluate(&t.spec, &t.time_s, &t.reference, &t.output))
        .collect();
    let summary = limbact_recording_like_summary(&results);
    let out = std::env::temp_dir().join(format!("limbact-report-test-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    std::fs::create_dir_all(&out).unwrap();
    let figures = write_report(&out, &summary, &results, &traces).unwrap();
    let stems: Vec<&str> = figures.iter().map(|f| f.stem.as_str()).collect();
    for s in [
        "fig8_torque_SEHA",
        "fig8_torque_MB",
        "fig9_steps_SEHA",
        "fig9_steps_MBFF",
        "bode_5Nm",
        "bode_50Nm",
    ] {
        assert!(stems.contains(&s), "{stems:?}");
        assert!(
            std::fs::read_to_string(out.join(format!("figures/{s}.svg")))
                .unwrap()
                .contains("<svg")
        );
    }
    let index = std::fs::read_to_string(out.join("index.html")).unwrap();
    assert!(index.contains("figures loaded: ") && index.contains("figures/bode_50Nm.svg"));
    let report = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(
        report.contains("| P-MB-50 |") && report.contains("163 ± 117 ms"),
        "{report}"
    );
    assert_eq!(findings(&results, &traces).len(), 4);
    let _ = std::fs::remove_dir_all(&out);
}

/// The parts of summary.json the report reads.
fn limbact_recording_like_summary(
    results: &[limbact_experiments::ExperimentResult],
) -> serde_json::Value {
    serde_json::json!({
        "git": {"commit": "test"},
        "params": {"time_mode": "lockstep"},
        "experiments": results,
        "paper": {"position_steps": {"SEHA": {"rise_time_s": {"mean": 0.163, "sd": 0.117}, "overshoot_ratio": {"mean": 1.19, "sd": 0.17}}}},
        "aggregates": {"SEHA": {"position_steps": {"rise_time_s": {"mean": 0.01, "sd": 0.001}, "overshoot_ratio": {"mean": 1.0, "sd": 0.0}}}}
    })
}
