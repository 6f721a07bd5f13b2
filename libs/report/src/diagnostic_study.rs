//! The diagnostic study's files (issue 16), written by `limbact-sim diagnostic` and by the main
//! job's `D-*` experiments into one folder: `diagnostic.md` (the targets table), `diagnostic.json`
//! (the configuration and every repetition), `report.md`, `figures/diag_*.{svg,png}` and
//! `<condition>/<family>/{reach,perturbed,baseline}.csv`; and the `D-*` entries of `summary.json`.

use crate::diagnostic::write_diagnostic_figures;
use crate::figures::Figure;
use crate::ReportError;
use limbact_experiments::diagnostic::{StudyRun, Targets, TrialSample};
use serde_json::{json, Value};
use std::fmt::Write as _;
use std::path::Path;

fn yes(ok: bool) -> &'static str {
    if ok {
        "yes"
    } else {
        "**no**"
    }
}

/// The targets table (markdown), every family under every condition, with the truth per condition.
pub fn table(runs: &[StudyRun]) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "| experiment | condition | family | transparent RMS / peak τ_int (N·m) | perturbation peak (mrad) / rise (ms) | J (kg·m²) | B (N·m·s/rad) | K (N·m/rad) | G_v (N·m·s/rad) | τ_d (ms) | VAF % | RMS ≤ {} | K, B ≤ {} % | J ≤ {} % | τ_d ± {} ms |",
        Targets::TRANSPARENT_RMS_NM,
        100.0 * Targets::STIFFNESS_DAMPING_ERROR,
        100.0 * Targets::INERTIA_ERROR,
        1e3 * Targets::DELAY_ERROR_S
    );
    let _ = writeln!(s, "|{}", " --- |".repeat(15));
    let mut last_condition = String::new();
    for run in runs {
        let r = &run.result;
        let i = &r.identification;
        let t = &r.truth;
        if r.condition != last_condition {
            let _ = writeln!(
                s,
                "| | *{}: truth* | | | | {:.4} | {:.3} | {:.2} | {:.3} | {:.1} | | | | | |",
                r.condition,
                t.inertia_kg_m2,
                t.damping_nm_s_per_rad,
                t.stiffness_nm_per_rad,
                t.reflex_velocity_gain_nm_s_per_rad,
                t.reflex_delay_s * 1e3
            );
            last_condition = r.condition.clone();
        }
        let pct = |e: f64| format!("{:+.1} %", 100.0 * e);
        let met = r.targets_met();
        let _ = writeln!(
            s,
            "| {} | {} | {} | {:.3} / {:.3} | {:.1} ± {:.1} / {:.1} ± {:.1} | {:.4} ± {:.4} ({}) | {:.3} ± {:.3} ({}) | {:.2} ± {:.2} ({}) | {:.3} ± {:.3} | {:.1} ± {:.1} | {:.1} | {} | {} | {} | {} |",
            run.experiment_id(),
            r.condition,
            r.family.label(),
            r.transparency.rms_nm,
            r.transparency.peak_nm,
            1e3 * i.peak_rad.mean,
            1e3 * i.peak_rad.sd,
            1e3 * i.rise_s.mean,
            1e3 * i.rise_s.sd,
            i.inertia_kg_m2.mean,
            i.inertia_kg_m2.sd,
            pct(i.inertia_error),
            i.damping_nm_s_per_rad.mean,
            i.damping_nm_s_per_rad.sd,
            pct(i.damping_error),
            i.stiffness_nm_per_rad.mean,
            i.stiffness_nm_per_rad.sd,
            pct(i.stiffness_error),
            i.reflex_gain_nm_s_per_rad.mean,
            i.reflex_gain_nm_s_per_rad.sd,
            1e3 * i.reflex_delay_s.mean,
            1e3 * i.reflex_delay_s.sd,
            i.vaf_percent.mean,
            yes(met.transparent_rms),
            yes(met.stiffness_and_damping),
            yes(met.inertia),
            yes(met.delay),
        );
    }
    s
}

/// The `D-*` entries of `summary.json`: per experiment its condition, family, transparency,
/// identification against the truth and the targets it meets.
pub fn summary_entries(runs: &[StudyRun]) -> Value {
    let experiments: Vec<Value> = runs
        .iter()
        .map(|run| {
            let r = &run.result;
            json!({
                "id": run.experiment_id(),
                "condition": run.condition.name,
                "family": r.family.label(),
                "transparency": r.transparency,
                "identification": r.identification,
                "truth": r.truth,
                "targets_met": r.targets_met(),
            })
        })
        .collect();
    json!({
        "where": "in-process (the same plant, arm and control-law code as limbact-sim; the node graph has no arm yet)",
        "targets": {
            "transparent_rms_nm": Targets::TRANSPARENT_RMS_NM,
            "stiffness_damping_error": Targets::STIFFNESS_DAMPING_ERROR,
            "inertia_error": Targets::INERTIA_ERROR,
            "delay_error_s": Targets::DELAY_ERROR_S,
        },
        "experiments": experiments,
    })
}

fn write_trial(path: &Path, samples: &[TrialSample]) -> Result<(), ReportError> {
    let mut s = String::from("t_s,q_measured_rad,torque_interaction_measured_nm,q_rad,torque_interaction_nm,equilibrium_rad,q_reference_rad,tracking,torque_reference_nm,u_v\n");
    for x in samples {
        let _ = writeln!(
            s,
            "{},{},{},{},{},{},{},{},{},{}",
            x.t_s,
            x.q_measured_rad,
            x.torque_interaction_measured_nm,
            x.q_rad,
            x.torque_interaction_nm,
            x.equilibrium_rad,
            x.q_reference_rad,
            u8::from(x.tracking),
            x.torque_reference_nm,
            x.u_v
        );
    }
    std::fs::write(path, s).map_err(|source| ReportError::Write {
        path: path.to_path_buf(),
        source,
    })
}

/// What [`write_study`] wrote.
pub struct StudyFiles {
    /// the targets table (markdown)
    pub table: String,
    /// figures in `<dir>/figures/`
    pub figures: Vec<Figure>,
}

/// Writes the study into `dir` (created): the traces, the figures, `diagnostic.md`,
/// `diagnostic.json` (with `config`) and `report.md`.
pub fn write_study(
    dir: &Path,
    config: &Value,
    runs: &[StudyRun],
) -> Result<StudyFiles, ReportError> {
    std::fs::create_dir_all(dir).map_err(|source| ReportError::Create {
        path: dir.to_path_buf(),
        source,
    })?;
    for run in runs {
        let sub = dir
            .join(run.condition.id.to_lowercase())
            .join(run.result.family.label().to_lowercase());
        std::fs::create_dir_all(&sub).map_err(|source| ReportError::Create {
            path: sub.to_path_buf(),
            source,
        })?;
        write_trial(&sub.join("reach.csv"), &run.result.reach)?;
        write_trial(&sub.join("perturbed.csv"), &run.result.perturbed)?;
        write_trial(&sub.join("baseline.csv"), &run.result.baseline)?;
    }
    let md = table(runs);
    let results: Vec<_> = runs.iter().map(|r| r.result.clone()).collect();
    let figures = write_diagnostic_figures(&dir.join("figures"), &results)?;
    let mut report = format!("# Diagnostic measurement (issue 16)\n\n{md}\n");
    for f in &figures {
        let _ = write!(
            report,
            "## {}\n\n![{}](figures/{}.svg)\n\n",
            f.title, f.title, f.stem
        );
    }
    let write = |name: &str, text: &str| {
        std::fs::write(dir.join(name), text).map_err(|source| ReportError::Write {
            path: dir.join(name),
            source,
        })
    };
    write("report.md", &report)?;
    write("diagnostic.md", &md)?;
    let json = json!({ "config": config, "results": results });
    write(
        "diagnostic.json",
        &(serde_json::to_string_pretty(&json).map_err(ReportError::Json)? + "\n"),
    )?;
    Ok(StudyFiles { table: md, figures })
}

/// Adds the study (written by [`write_study`] into `out/<sub>`) to the main job's `report.md` and
/// `index.html` in `out`: the targets table and the figures.
pub fn add_to_report(out: &Path, sub: &str, files: &StudyFiles) -> Result<(), ReportError> {
    let intro = "Diagnostic experiments `D-<condition>-<family>` (issue 16; method in `docs/diagnostic-measurement.md`): a simulated forearm reaches while the exoskeleton is transparent, then ramp-and-hold perturbations in position control, and the arm's impedance identified from the interaction torque and angle. Run with the graph's parameters, in-process or on the node graph (`diagnostic.json`, `config.ran_on`; the two give the same numbers); every number is in `summary.json` under `diagnostic`.";
    let mut md = format!(
        "\n## Diagnostic measurement (D-*)\n\n{intro}\n\n{}\n",
        files.table
    );
    let mut html = format!(
        "<h2>Diagnostic measurement (D-*)</h2>\n<p>{}</p>\n<p>Targets table: <a href=\"{sub}/diagnostic.md\">{sub}/diagnostic.md</a>; all repetitions: <a href=\"{sub}/diagnostic.json\">{sub}/diagnostic.json</a>.</p>\n",
        intro.replace('`', "").replace('<', "&lt;")
    );
    for f in &files.figures {
        let svg = format!("{sub}/figures/{}.svg", f.stem);
        let _ = write!(md, "### {}\n\n![{}]({svg})\n\n", f.title, f.title);
        let _ = writeln!(
            html,
            "<h3>{}</h3>\n<p><a href=\"{svg}\">{svg}</a><br><img class=\"figure\" src=\"{svg}\" alt=\"{}\"></p>",
            f.title, f.title
        );
    }
    let report = out.join("report.md");
    let mut text = std::fs::read_to_string(&report).map_err(|source| ReportError::Read {
        path: report.to_path_buf(),
        source,
    })?;
    text.push_str(&md);
    std::fs::write(&report, text).map_err(|source| ReportError::Write {
        path: report.to_path_buf(),
        source,
    })?;
    let index = out.join("index.html");
    let text = std::fs::read_to_string(&index).map_err(|source| ReportError::Read {
        path: index.to_path_buf(),
        source,
    })?;
    // before the figure check script, so the check counts these figures too
    let at = text
        .find("<script>")
        .or_else(|| text.find("</body>"))
        .ok_or_else(|| ReportError::NoInsertionPoint(index.clone()))?;
    let text = format!("{}{html}{}", &text[..at], &text[at..]);
    std::fs::write(&index, text).map_err(|source| ReportError::Write {
        path: index.to_path_buf(),
        source,
    })
}
