//! The figures README.md and docs/beyond-the-paper.md quote are what the code computes: the whole
//! matrix runs in-process (as `limbact-sim experiment --id all`) and every row of the results block
//! in docs/beyond-the-paper.md, its target table and the README's MBFF sentence are compared with
//! it at the precision they are printed with. A physics or control change that moves a figure fails
//! here until the documents are regenerated.

use limbact_experiments::metrics::StepMetrics;
use limbact_experiments::{run_experiment, ExperimentResult, MatrixConfig, ResultMetrics, Setup};
use std::collections::BTreeMap;

fn doc(path: &str) -> String {
    let p = format!("{}/../../{path}", env!("CARGO_MANIFEST_DIR"));
    std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("{p}: {e}"))
}

fn matrix_results() -> BTreeMap<String, ExperimentResult> {
    let setup = Setup::default();
    MatrixConfig::default()
        .experiments()
        .iter()
        .map(|spec| {
            let r = run_experiment(spec, &setup, |_, _| {}).unwrap().result;
            (r.id.clone(), r)
        })
        .collect()
}

/// `quoted` (as printed, `decimals` after the point) against `computed`.
fn same_as_printed(what: &str, quoted: f64, computed: f64, decimals: i32) {
    let half_unit = 0.5 * 10f64.powi(-decimals) + 1e-9;
    assert!(
        (quoted - computed).abs() <= half_unit,
        "{what}: the documents quote {quoted}, the code gives {computed}"
    );
}

fn decimals(cell: &str) -> i32 {
    cell.split('.').nth(1).map_or(0, |d| d.len() as i32)
}

fn step(r: &ExperimentResult) -> StepMetrics {
    match r.metrics {
        ResultMetrics::Position(m) => m,
        _ => panic!("{} is not a step", r.id),
    }
}

fn bode(r: &ExperimentResult, f: f64) -> (f64, f64) {
    match &r.metrics {
        ResultMetrics::Torque { bode, .. } => bode
            .iter()
            .find(|b| (b.freq_hz - f).abs() < 1e-9)
            .map(|b| (b.gain_db, b.phase_deg))
            .unwrap_or_else(|| panic!("{}: no Bode point at {f} Hz", r.id)),
        _ => panic!("{} is not a chirp", r.id),
    }
}

#[test]
fn the_quoted_results_are_what_the_matrix_gives() {
    let results = matrix_results();
    let beyond = doc("docs/beyond-the-paper.md");
    let mut rows = 0;
    // the results block: "T-… rms g/p g/p g/p g/p" and "P-… rise overshoot settling sse"
    for line in beyond.lines() {
        let cells: Vec<&str> = line.split_whitespace().collect();
        let Some(id) = cells.first() else { continue };
        let Some(r) = results.get(*id) else { continue };
        if id.starts_with("T-") && cells.len() == 6 {
            let ResultMetrics::Torque { rms_error, .. } = r.metrics else {
                panic!("{id}")
            };
            same_as_printed(
                &format!("{id} rms"),
                cells[1].parse().unwrap(),
                rms_error,
                decimals(cells[1]),
            );
            for (cell, f) in cells[2..].iter().zip([1.0, 2.0, 5.0, 10.0]) {
                let (g, p) = cell.split_once('/').unwrap();
                let (gain, phase) = bode(r, f);
                same_as_printed(
                    &format!("{id} gain {f} Hz"),
                    g.parse().unwrap(),
                    gain,
                    decimals(g),
                );
                same_as_printed(&format!("{id} phase {f} Hz"), p.parse().unwrap(), phase, 0);
            }
            rows += 1;
        } else if id.starts_with("P-") && cells.len() == 5 {
            let m = step(r);
            let rise_ms = m.rise_time_s.map(|t| t * 1e3);
            same_as_printed(
                &format!("{id} rise"),
                cells[1].parse().unwrap(),
                rise_ms.unwrap_or(f64::NAN),
                1,
            );
            same_as_printed(
                &format!("{id} overshoot"),
                cells[2].parse().unwrap(),
                m.overshoot_ratio,
                3,
            );
            match (cells[3], m.settling_time_s) {
                ("-", None) => {}
                (c, Some(t)) => {
                    same_as_printed(&format!("{id} settling"), c.parse().unwrap(), t * 1e3, 1)
                }
                (c, None) => panic!("{id}: settling quoted {c}, the code gives none"),
            }
            same_as_printed(
                &format!("{id} sse"),
                cells[4].parse().unwrap(),
                m.steady_state_error * 1e3,
                3,
            );
            rows += 1;
        }
    }
    assert_eq!(
        rows,
        results.len(),
        "every run of the matrix has its row in docs/beyond-the-paper.md"
    );

    // the MBFF figures of the target table and of the README, formatted as they are printed
    let p50 = step(&results["P-MBFF-50"]);
    let (g5, p5) = bode(&results["T-MBFF-50"], 5.0);
    let rise = format!("{:.1} ms", p50.rise_time_s.unwrap() * 1e3);
    let settling = format!("{:.0} ms", p50.settling_time_s.unwrap() * 1e3);
    let tracking = format!("{g5:+.2} dB / {p5:+.1}°").replace('-', "−");
    let readme = doc("README.md");
    let sentence = format!(
        "(50 mrad step: {rise} rise, overshoot {:.3}, {settling} settling; 50 N·m at 5 Hz: {tracking};",
        p50.overshoot_ratio
    );
    let flat: String = readme.split_whitespace().collect::<Vec<_>>().join(" ");
    assert!(flat.contains(&sentence), "README.md lacks: {sentence}");
    for cell in [
        format!("| {rise} |"),
        format!("| {settling} (all sizes"),
        format!("| {} |", tracking.replace(" /", ",")),
    ] {
        assert!(
            beyond.contains(&cell),
            "docs/beyond-the-paper.md lacks {cell}"
        );
    }
    println!("checked {rows} rows; README: {sentence}");
}
