//! The human side of a scenario run: figures ([`figures`]), `report.md` with our metrics next to
//! the paper's and a verdict per finding of the paper, and `index.html` that shows it all (and
//! checks in the browser that every figure loaded). No DDS.

pub mod diagnostic;
pub mod diagnostic_study;
pub mod figures;
pub mod robustness;

use figures::{trim, Figure};
use limbact_experiments::{ExperimentResult, ExperimentSpec, LoopKind, ResultMetrics};
use serde_json::Value;
use std::path::{Path, PathBuf};

/// Writing the figures or the report: the file, or what plotters said while drawing.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    #[error("cannot create {}: {source}", path.display())]
    Create {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("cannot write {}: {source}", path.display())]
    Write {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("cannot read {}: {source}", path.display())]
    Read {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{}: no <script> or </body> to insert at", .0.display())]
    NoInsertionPoint(PathBuf),
    #[error("diagnostic.json: {0}")]
    Json(#[source] serde_json::Error),
    /// the in-process robustness sweep failed
    #[error("robustness sweep: {0}")]
    Sweep(String),
    /// plotters' drawing error (its debug text: the backend error types carry no `Display`).
    #[error("drawing a figure: {0}")]
    Draw(String),
}

/// One run's signals for the figures: time from the run's start (s), reference and judged output
/// (N·m for torque runs, rad for steps).
#[derive(Debug, Clone)]
pub struct RunTrace {
    pub spec: ExperimentSpec,
    pub time_s: Vec<f64>,
    pub reference: Vec<f64>,
    pub output: Vec<f64>,
}

/// The project's one table printer (Markdown for `report.md`, HTML for `index.html`).
pub use limbact_table::Table;

fn ms(v: Option<f64>) -> String {
    v.map_or("–".into(), |s| format!("{:.1}", s * 1e3))
}

fn bode_at(r: &ExperimentResult, f: f64) -> Option<(f64, f64)> {
    match &r.metrics {
        ResultMetrics::Torque { bode, .. } => bode
            .iter()
            .find(|b| (b.freq_hz - f).abs() < 1e-9)
            .map(|b| (b.gain_db, b.phase_deg)),
        _ => None,
    }
}

/// Torque runs: RMS error, gain and phase at 1, 5 and 10 Hz.
pub fn torque_table(results: &[ExperimentResult]) -> Table {
    let mut rows = Vec::new();
    for r in results {
        if let ResultMetrics::Torque { rms_error, .. } = &r.metrics {
            let cell = |f: f64| {
                bode_at(r, f).map_or("–".into(), |(g, p)| format!("{g:+.2} dB / {p:+.1}°"))
            };
            rows.push(vec![
                r.id.clone(),
                format!("{}", trim(r.amplitude)),
                format!("{rms_error:.3}"),
                format!("{:.1}", 100.0 * rms_error / r.amplitude.abs()),
                cell(1.0),
                cell(5.0),
                cell(10.0),
            ]);
        }
    }
    Table {
        header: [
            "id",
            "amplitude (N·m)",
            "RMS error (N·m)",
            "RMS error (% of amplitude)",
            "1 Hz gain / phase",
            "5 Hz gain / phase",
            "10 Hz gain / phase",
        ]
        .map(String::from)
        .to_vec(),
        rows,
    }
}

/// Position runs: rise time, overshoot, settling time, steady-state error.
pub fn position_table(results: &[ExperimentResult]) -> Table {
    let mut rows = Vec::new();
    for r in results {
        if let ResultMetrics::Position(m) = &r.metrics {
            rows.push(vec![
                r.id.clone(),
                format!("{}", trim(r.amplitude * 1e3)),
                ms(m.rise_time_s),
                format!("{:.3}", m.overshoot_ratio),
                ms(m.settling_time_s),
                format!("{:.3}", m.steady_state_error * 1e3),
            ]);
        }
    }
    Table {
        header: [
            "id",
            "step (mrad)",
            "rise time (ms)",
            "overshoot ratio",
            "settling time (ms)",
            "steady-state error (mrad)",
        ]
        .map(String::from)
        .to_vec(),
        rows,
    }
}

/// Both tables as markdown (what the scenario prints at the end).
pub fn metrics_table(results: &[ExperimentResult]) -> String {
    format!(
        "{}\n{}",
        torque_table(results).markdown(),
        position_table(results).markdown()
    )
}

fn stat_ms(v: &Value) -> String {
    match (v["mean"].as_f64(), v["sd"].as_f64()) {
        (Some(m), Some(s)) => format!("{:.0} ± {:.0} ms", m * 1e3, s * 1e3),
        _ => "–".into(),
    }
}

fn stat_ratio(v: &Value) -> String {
    match (v["mean"].as_f64(), v["sd"].as_f64()) {
        (Some(m), Some(s)) => format!("{m:.2} ± {s:.2}"),
        _ => "–".into(),
    }
}

/// Ours next to the paper's, per controller of the summary's aggregates.
pub fn comparison_table(summary: &Value) -> Table {
    let mut rows = Vec::new();
    if let Some(aggs) = summary["aggregates"].as_object() {
        for (tag, a) in aggs {
            let steps = &a["position_steps"];
            if steps.is_null() {
                continue;
            }
            let paper = &summary["paper"]["position_steps"][tag];
            let (pr, po) = if paper.is_null() {
                ("not in the paper".to_string(), "–".to_string())
            } else {
                (
                    stat_ms(&paper["rise_time_s"]),
                    stat_ratio(&paper["overshoot_ratio"]),
                )
            };
            rows.push(vec![
                tag.clone(),
                stat_ms(&steps["rise_time_s"]),
                pr,
                stat_ratio(&steps["overshoot_ratio"]),
                po,
            ]);
        }
    }
    Table {
        header: [
            "controller",
            "rise time, ours",
            "rise time, paper",
            "overshoot ratio, ours",
            "overshoot ratio, paper",
        ]
        .map(String::from)
        .to_vec(),
        rows,
    }
}

fn find<'a>(
    results: &'a [ExperimentResult],
    tag: &str,
    kind: LoopKind,
) -> Vec<&'a ExperimentResult> {
    let mut v: Vec<&ExperimentResult> = results
        .iter()
        .filter(|r| r.controller.tag() == tag && r.loop_kind == kind)
        .collect();
    v.sort_by(|a, b| a.amplitude.total_cmp(&b.amplitude));
    v
}

/// Largest spread of the gain across amplitudes at any Bode frequency, dB.
fn max_gain_spread_db(runs: &[&ExperimentResult]) -> f64 {
    let mut freqs: Vec<f64> = runs
        .iter()
        .flat_map(|r| {
            if let ResultMetrics::Torque { bode, .. } = &r.metrics {
                bode.iter().map(|b| b.freq_hz).collect()
            } else {
                vec![]
            }
        })
        .collect();
    freqs.sort_by(f64::total_cmp);
    freqs.dedup();
    freqs
        .iter()
        .map(|f| {
            let gains: Vec<f64> = runs
                .iter()
                .filter_map(|r| bode_at(r, *f).map(|(g, _)| g))
                .collect();
            limbact_experiments::metrics::amplitude_spread_db(&gains)
        })
        .fold(0.0, f64::max)
}

/// Peak of |dq/dt| over 5 ms differences, divided by the step size (1/s).
fn normalised_peak_speed(t: &RunTrace) -> f64 {
    const LAG: usize = 5;
    let mut peak: f64 = 0.0;
    for i in LAG..t.output.len().min(t.time_s.len()) {
        let dt = t.time_s[i] - t.time_s[i - LAG];
        if dt > 0.0 {
            peak = peak.max(((t.output[i] - t.output[i - LAG]) / dt).abs());
        }
    }
    peak / t.spec.amplitude.abs()
}

fn relative_rms(r: &ExperimentResult) -> Option<f64> {
    match &r.metrics {
        ResultMetrics::Torque { rms_error, .. } => Some(rms_error / r.amplitude.abs()),
        _ => None,
    }
}

/// One paragraph per finding of the paper: what we measured and whether it is reproduced.
pub fn findings(results: &[ExperimentResult], traces: &[RunTrace]) -> Vec<(String, String)> {
    let mut out = Vec::new();
    // 1. torque tracking against amplitude: relative RMS error and the gain spread across
    //    amplitudes (the linearity metric of experiments.md)
    let growth = |tag: &str| -> Option<(f64, f64, f64, f64, f64)> {
        let runs = find(results, tag, LoopKind::Torque);
        if runs.len() < 2 {
            return None;
        }
        let (lo, hi) = (runs.first()?, runs.last()?);
        Some((
            lo.amplitude,
            relative_rms(lo)?,
            hi.amplitude,
            relative_rms(hi)?,
            max_gain_spread_db(&runs),
        ))
    };
    let text = match (growth("SEHA"), growth("MB")) {
        (Some(s), Some(m)) => {
            let (sr, mr) = (s.3 / s.1, m.3 / m.1);
            let seha_degrades = s.4 > 1.0 || sr > 1.1;
            let mb_holds = m.4 <= 1.0 && mr < sr;
            let verdict = if seha_degrades && mb_holds {
                "**Reproduced.**"
            } else {
                "**Not reproduced.**"
            };
            format!(
                "{verdict} Largest gain spread across the amplitudes (at one Bode frequency): SEHA-PI {:.2} dB, MB {:.2} dB (target ≤ 1 dB). Relative RMS error SEHA-PI {:.1} % at {} N·m → {:.1} % at {} N·m (×{sr:.2}); MB {:.1} % → {:.1} % (×{mr:.2}).",
                s.4,
                m.4,
                100.0 * s.1,
                trim(s.0),
                100.0 * s.3,
                trim(s.2),
                100.0 * m.1,
                100.0 * m.3
            )
        }
        _ => "**Not tested** (needs SEHA and MB chirps at two amplitudes or more).".into(),
    };
    out.push((
        "SEHA-PI torque tracking degrades with amplitude, MB does not".into(),
        text,
    ));

    // 2. static error (smallest step) and saturation: a linear loop moves every step at the same
    //    normalised speed; a saturated one (valve, supply pressure) is slower at large steps
    let mut parts = Vec::new();
    let mut all = true;
    let mut any = false;
    for tag in ["SEHA", "MB"] {
        let mut steps: Vec<(&RunTrace, limbact_experiments::metrics::StepMetrics)> = traces
            .iter()
            .filter(|t| t.spec.loop_kind == LoopKind::Position && t.spec.controller.tag() == tag)
            .filter_map(|t| {
                results.iter().find(|r| r.id == t.spec.id).and_then(|r| {
                    if let ResultMetrics::Position(m) = r.metrics {
                        Some((t, m))
                    } else {
                        None
                    }
                })
            })
            .collect();
        steps.sort_by(|a, b| a.0.spec.amplitude.total_cmp(&b.0.spec.amplitude));
        if steps.len() < 2 {
            continue;
        }
        any = true;
        let (small, m_small) = steps[0];
        let mid = steps
            .iter()
            .min_by(|a, b| {
                (a.0.spec.amplitude - 0.05)
                    .abs()
                    .total_cmp(&(b.0.spec.amplitude - 0.05).abs())
            })
            .map(|s| s.0)
            .unwrap_or(small);
        let large = steps[steps.len() - 1].0;
        let static_error = m_small.steady_state_error / small.spec.amplitude.abs();
        let speed_ratio = normalised_peak_speed(large) / normalised_peak_speed(mid);
        let saturates = large.spec.amplitude > mid.spec.amplitude && speed_ratio < 0.8;
        all &= static_error > 0.005 && saturates;
        parts.push(format!(
            "{tag}: steady-state error {:.1} % of the {} mrad step; peak speed per rad of step at {} mrad is ×{speed_ratio:.2} that at {} mrad",
            100.0 * static_error,
            trim(small.spec.amplitude * 1e3),
            trim(large.spec.amplitude * 1e3),
            trim(mid.spec.amplitude * 1e3)
        ));
    }
    let text = if any {
        format!(
            "{} {}. (A static error above 0.5 % of the smallest step counts as friction-induced; a normalised peak speed below ×0.8 at the largest step as saturation.)",
            if all { "**Reproduced.**" } else { "**Not (fully) reproduced.**" },
            parts.join("; ")
        )
    } else {
        "**Not tested** (needs two step sizes or more per controller).".into()
    };
    out.push((
        "Both position loops show friction-induced static error and saturate at large steps".into(),
        text,
    ));

    // 3. SEHA oscillates
    let mean_overshoot = |tag: &str| -> Option<f64> {
        let v: Vec<f64> = find(results, tag, LoopKind::Position)
            .iter()
            .filter_map(|r| {
                if let ResultMetrics::Position(m) = r.metrics {
                    Some(m.overshoot_ratio)
                } else {
                    None
                }
            })
            .collect();
        (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
    };
    let text = match (mean_overshoot("SEHA"), mean_overshoot("MB")) {
        (Some(s), Some(m)) => format!(
            "{} Mean overshoot ratio SEHA {s:.3} against MB {m:.3}.",
            if s > m && s > 1.05 {
                "**Reproduced.**"
            } else {
                "**Not reproduced.**"
            }
        ),
        _ => "**Not tested.**".into(),
    };
    out.push((
        "SEHA position control oscillates (soft spring)".into(),
        text,
    ));

    // 4. the 20 ms requirement
    let mut parts = Vec::new();
    let mut neither = true;
    let mut any = false;
    for tag in ["SEHA", "MB", "MBFF"] {
        if let Some(r) = find(results, tag, LoopKind::Position)
            .into_iter()
            .min_by(|a, b| {
                (a.amplitude - 0.05)
                    .abs()
                    .total_cmp(&(b.amplitude - 0.05).abs())
            })
        {
            if let ResultMetrics::Position(m) = r.metrics {
                let meets = m.rise_time_s.is_some_and(|t| t <= 0.020);
                if tag != "MBFF" {
                    any = true;
                    neither &= !meets;
                }
                parts.push(format!(
                    "{} {} ms ({})",
                    r.id,
                    ms(m.rise_time_s),
                    if meets { "meets" } else { "misses" }
                ));
            }
        }
    }
    let text = if any {
        format!(
            "{} Rise time at the step closest to 50 mrad: {}. The paper's two controllers are judged; MBFF (beyond the paper) is listed for comparison.",
            if neither { "**Reproduced.**" } else { "**Not reproduced.**" },
            parts.join("; ")
        )
    } else {
        "**Not tested.**".into()
    };
    out.push((
        "Neither of the paper's controllers meets the 20 ms rise-time requirement".into(),
        text,
    ));
    out
}

fn figure_files(f: &Figure) -> Vec<String> {
    let mut v = vec![format!("figures/{}.svg", f.stem)];
    if f.png {
        v.push(format!("figures/{}.png", f.stem));
    }
    v
}

/// Writes `figures/`, `report.md` and `index.html` into `out`; when the summary carries the setup and
/// matrix the graph ran (`params.setup`, `params.matrix`, as the scenario writes them), the
/// gain-change robustness sweep ([`robustness`]) is run for them and appended.
pub fn write_report(
    out: &Path,
    summary: &Value,
    results: &[ExperimentResult],
    traces: &[RunTrace],
) -> Result<Vec<Figure>, ReportError> {
    let write = |name: &str, text: String| {
        let path = out.join(name);
        std::fs::write(&path, text).map_err(|source| ReportError::Write { path, source })
    };
    let figs = figures::write_all(&out.join("figures"), traces, results)?;
    let torque = torque_table(results);
    let position = position_table(results);
    let comparison = comparison_table(summary);
    let finds = findings(results, traces);
    let mode = summary["params"]["time_mode"].as_str().unwrap_or("?");
    let commit = summary["git"]["commit"].as_str().unwrap_or("?");

    let mut md = String::new();
    md.push_str("# limbact: the paper's experiments on the node graph\n\n");
    md.push_str(&format!("{} runs, time mode {mode}, code {commit}. Raw data: `runs/<id>/bag/` (rosbag2, MCAP) and `runs/<id>/signals.csv`; all numbers in `summary.json`.\n\n", results.len()));
    md.push_str("## Step responses against the paper (mean ± sd over the step amplitudes)\n\n");
    md.push_str(&comparison.markdown());
    md.push_str("\n## Torque chirps\n\n");
    md.push_str(&torque.markdown());
    md.push_str("\n## Position steps\n\n");
    md.push_str(&position.markdown());
    md.push_str("\n## The paper's findings\n\n");
    for (title, text) in &finds {
        md.push_str(&format!("**{title}.** {text}\n\n"));
    }
    md.push_str("## Figures\n\n");
    for f in &figs {
        md.push_str(&format!(
            "### {}\n\n![{}](figures/{}.svg)\n\n",
            f.title, f.title, f.stem
        ));
        if f.png {
            md.push_str(&format!(
                "PNG: [figures/{}.png](figures/{}.png)\n\n",
                f.stem, f.stem
            ));
        }
    }
    if figs.iter().any(|f| !f.png) {
        md.push_str("PNG figures were not drawn: no TrueType font found (install `fonts-dejavu-core` or set `LIMBACT_FONT`).\n");
    }
    write("report.md", md)?;

    let mut html = String::new();
    html.push_str("<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<title>limbact experiments</title>\n<style>\nbody{font-family:sans-serif;max-width:1250px;margin:auto;padding:1em}\ntable{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #bbb;padding:3px 8px;text-align:right}\nth{background:#eee}img{max-width:100%;border:1px solid #ddd;margin:4px 0}\n</style>\n</head>\n<body>\n");
    html.push_str("<h1>limbact: the paper's experiments on the node graph</h1>\n");
    html.push_str(&format!("<p>{} runs, time mode {mode}, code {commit}. Details: <a href=\"report.md\">report.md</a>, <a href=\"summary.json\">summary.json</a>.</p>\n", results.len()));
    html.push_str("<p id=\"figure-check\">figures: not checked (scripts disabled?)</p>\n");
    html.push_str("<h2>Step responses against the paper</h2>\n");
    html.push_str(&comparison.html());
    html.push_str("<h2>Torque chirps</h2>\n");
    html.push_str(&torque.html());
    html.push_str("<h2>Position steps</h2>\n");
    html.push_str(&position.html());
    html.push_str("<h2>The paper's findings</h2>\n");
    for (title, text) in &finds {
        let text = text.replace("**", "");
        html.push_str(&format!(
            "<p><b>{title}.</b> {}</p>\n",
            text.replace('<', "&lt;")
        ));
    }
    html.push_str("<h2>Figures</h2>\n");
    for f in &figs {
        html.push_str(&format!("<h3>{}</h3>\n", f.title));
        for file in figure_files(f) {
            html.push_str(&format!("<p><a href=\"{file}\">{file}</a><br><img class=\"figure\" src=\"{file}\" alt=\"{}\"></p>\n", f.title));
        }
    }
    html.push_str(
        "<script>\nwindow.addEventListener('load', function () {\n  var imgs = Array.prototype.slice.call(document.querySelectorAll('img.figure'));\n  var ok = imgs.filter(function (i) { return i.complete && i.naturalWidth > 0; });\n  var bad = imgs.filter(function (i) { return !(i.complete && i.naturalWidth > 0); }).map(function (i) { return i.getAttribute('src'); });\n  document.getElementById('figure-check').textContent = 'figures loaded: ' + ok.length + ' of ' + imgs.length + (bad.length ? ' (failed: ' + bad.join(', ') + ')' : '');\n});\n</script>\n",
    );
    html.push_str("</body>\n</html>\n");
    write("index.html", html)?;
    // the gain-change sweep of issue 23, for the setup and matrix the graph ran
    let setup =
        serde_json::from_value::<limbact_experiments::Setup>(summary["params"]["setup"].clone());
    let matrix = serde_json::from_value::<limbact_experiments::MatrixConfig>(
        summary["params"]["matrix"].clone(),
    );
    if let (Ok(setup), Ok(matrix)) = (setup, matrix) {
        robustness::add_to_report(out, &setup, &matrix)?;
    }
    Ok(figs)
}
