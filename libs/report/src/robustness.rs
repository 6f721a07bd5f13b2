//! The paper's MB gains beside the shipped ones, and the gain-change robustness sweep of issue 23,
//! in the report. The sweep: every family on the reference plant,
//! the supply pressure ±20 %, the hose ×1.5 and the friction ×1.5 (plant only; controllers keep
//! their gains and model). Run in-process on the cores the graph runs (the graph and the in-process
//! loop give the same numbers), with the setup the graph ran.

use crate::{ReportError, Table};
use limbact_experiments::beyond::{gain_change_sweep, SweepRow, LONG_HOLD_S};
use limbact_experiments::{run_experiment, ControllerFamily, MatrixConfig, ResultMetrics, Setup};
use std::path::Path;

fn ms(v: Option<f64>) -> String {
    v.map_or("–".into(), |s| format!("{:.1}", s * 1e3))
}

/// One row per (variation, family): rise per step size, the largest overshoot, 50 N·m at 5 Hz,
/// stability.
pub fn sweep_table(rows: &[SweepRow], matrix: &MatrixConfig) -> Table {
    let mut header: Vec<String> = vec!["plant".into(), "family".into()];
    for a in &matrix.step_amplitudes_rad {
        header.push(format!("rise {} mrad (ms)", crate::figures::trim(a * 1e3)));
    }
    header.extend(["max overshoot", "50 N·m at 5 Hz: gain / phase", "stable"].map(String::from));
    let body = rows
        .iter()
        .map(|r| {
            let f = &r.figures;
            let mut cells = vec![r.variation.clone(), f.family.tag().to_string()];
            for a in &matrix.step_amplitudes_rad {
                cells.push(ms(f.step(*a).and_then(|s| s.metrics.rise_time_s)));
            }
            cells.push(format!("{:.3}", f.max_overshoot_ratio()));
            let top = matrix
                .chirp_amplitudes_nm
                .iter()
                .cloned()
                .fold(f64::NEG_INFINITY, f64::max);
            cells.push(f.chirp(top).map_or("–".into(), |c| {
                format!(
                    "{:+.2} dB / {:+.1}°",
                    c.at_5_hz.gain_db, c.at_5_hz.phase_deg
                )
            }));
            let rejudged = f.steps.iter().any(|s| s.long_hold_tail.is_some());
            cells.push(match (r.stable(), rejudged) {
                (true, false) => "yes".to_string(),
                // the record's tail looked like a cycle; the long-hold record shows it decays
                (true, true) => format!("yes (settles in a {LONG_HOLD_S} s hold)"),
                (false, _) => "**no**".to_string(),
            });
            cells
        })
        .collect();
    Table { header, rows: body }
}

/// The MB column's steps of `matrix` run in-process twice: with `setup` (the gains the graph ran)
/// and with the paper's MB cascade ([`limbact_control::PositionControllerParams::with_paper_mb_cascade`],
/// `params/position_controller_paper_mb.yaml`), side by side, with the paper's figures.
pub fn paper_mb_table(setup: &Setup, matrix: &MatrixConfig) -> Result<Table, ReportError> {
    let mut paper = setup.clone();
    paper.position = paper.position.with_paper_mb_cascade();
    let m = MatrixConfig {
        controllers: vec![ControllerFamily::Mb],
        ..matrix.clone()
    };
    let mut rows = Vec::new();
    for spec in m
        .experiments()
        .into_iter()
        .filter(|s| s.loop_kind == limbact_experiments::LoopKind::Position)
    {
        let mut cells = vec![spec.id.clone()];
        for s in [setup, &paper] {
            let r = run_experiment(&spec, s, |_, _| {})
                .map_err(|e| ReportError::Sweep(format!("{}: {e}", spec.id)))?;
            if let ResultMetrics::Position(p) = r.result.metrics {
                cells.push(format!(
                    "{} / {:.3} / {}",
                    ms(p.rise_time_s),
                    p.overshoot_ratio,
                    ms(p.settling_time_s)
                ));
            }
        }
        rows.push(cells);
    }
    Ok(Table {
        header: [
            "id",
            "shipped gains (issue 23): rise ms / overshoot / settling ms",
            "the paper's MB gains: rise ms / overshoot / settling ms",
        ]
        .map(String::from)
        .to_vec(),
        rows,
    })
}

/// Runs the sweep for `setup` over `matrix` and appends it to `report.md` and `index.html` in
/// `out` (before the figure check script); writes `robustness.json` with every figure.
pub fn add_to_report(out: &Path, setup: &Setup, matrix: &MatrixConfig) -> Result<(), ReportError> {
    let rows = gain_change_sweep(setup, matrix).map_err(|e| ReportError::Sweep(e.to_string()))?;
    let table = sweep_table(&rows, matrix);
    let intro = "Issue 23 item 4: every family with the shipped gains on plants that differ from the reference (supply pressure ±20 %, hose length ×1.5, every friction torque ×1.5); the controllers keep their own model. Run in-process on the same cores as the graph (`robustness.json`). Stable: no step moves 4 encoder counts or more and reverses its motion twice over its last 0.5 s (the last third of a shorter record), and no 5 Hz chirp gain exceeds +6 dB.";
    let paper = paper_mb_table(setup, matrix)?;
    let paper_intro = "The MB position steps with the shipped gains (error-driven friction compensation, tuned on every step size; docs/tuning.md) and with the paper's MB gains (`params/position_controller_paper_mb.yaml`), in-process on the graph's setup; the paper reports 81 ± 13 ms rise and 1.11 ± 0.10 overshoot for its MB controller.";
    let md = format!(
        "\n## The paper's MB gains beside the shipped ones\n\n{paper_intro}\n\n{}\n## Robustness of the gains (supply, hose, friction)\n\n{intro}\n\n{}\n",
        paper.markdown(),
        table.markdown()
    );
    let html = format!(
        "<h2>The paper's MB gains beside the shipped ones</h2>\n<p>{}</p>\n{}<h2>Robustness of the gains (supply, hose, friction)</h2>\n<p>{}</p>\n{}",
        paper_intro.replace('`', "").replace('<', "&lt;"),
        paper.html(),
        intro.replace('`', "").replace('<', "&lt;"),
        table.html()
    );
    let json = serde_json::to_string_pretty(&rows).map_err(ReportError::Json)?;
    let path = out.join("robustness.json");
    std::fs::write(&path, json + "\n").map_err(|source| ReportError::Write { path, source })?;
    let report = out.join("report.md");
    let mut text = std::fs::read_to_string(&report).map_err(|source| ReportError::Read {
        path: report.clone(),
        source,
    })?;
    text.push_str(&md);
    std::fs::write(&report, text).map_err(|source| ReportError::Write {
        path: report.clone(),
        source,
    })?;
    let index = out.join("index.html");
    let text = std::fs::read_to_string(&index).map_err(|source| ReportError::Read {
        path: index.clone(),
        source,
    })?;
    let at = text
        .find("<script>")
        .or_else(|| text.find("</body>"))
        .ok_or_else(|| ReportError::NoInsertionPoint(index.clone()))?;
    let text = format!("{}{html}{}", &text[..at], &text[at..]);
    std::fs::write(&index, text).map_err(|source| ReportError::Write {
        path: index.clone(),
        source,
    })
}
