//! The main job's diagnostic experiments `D-<condition>-<family>` (issue 16): the study of
//! `limbact_experiments::diagnostic` (transparent reach, ramp-and-hold perturbations, identification
//! of the arm's J, B, K and reflex delay) for the three families, run in-process after the graph's
//! matrix — the plant and the control laws are the same code as the nodes', but the node graph has
//! no arm and no interaction-torque topic yet, so these runs do not go over DDS. `--quick` runs the
//! relaxed arm only; the full job adds the co-contracted arm and doubled sensor noise.

use limbact_control::DiagnosticFamily;
use limbact_experiments::diagnostic::{run_study, StudyConfig};
use limbact_experiments::Setup;
use limbact_report::diagnostic_study::{summary_entries, write_study, StudyFiles};
use serde_json::Value;
use std::path::Path;
use std::time::Instant;

pub struct DiagnosticOutcome {
    /// the `diagnostic` entry of summary.json
    pub summary: Value,
    pub files: StudyFiles,
}

/// Runs the study with the graph's parameters (`setup`) and writes it into `dir`.
pub fn run(setup: &Setup, dir: &Path, quick: bool) -> Result<DiagnosticOutcome, String> {
    let config = StudyConfig::from_setup(setup);
    let started = Instant::now();
    let runs = run_study(setup, &config, &DiagnosticFamily::ALL, quick, |c, f| {
        eprintln!(
            "[D] D-{}-{} ({} / {}, in-process) ...",
            c.id,
            f.label().to_uppercase(),
            c.name,
            f.label()
        )
    })
    .map_err(|e| format!("diagnostic experiments: {e}"))?;
    let config_json = serde_json::to_value(&config).map_err(|e| e.to_string())?;
    let files = write_study(dir, &config_json, &runs)
        .map_err(|e| format!("diagnostic experiments: {e}"))?;
    eprintln!(
        "[D] {} diagnostic experiments in {:.1} s; results in {}",
        runs.len(),
        started.elapsed().as_secs_f64(),
        dir.display()
    );
    Ok(DiagnosticOutcome {
        summary: summary_entries(&runs),
        files,
    })
}
