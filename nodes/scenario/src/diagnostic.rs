//! The main job's diagnostic experiments `D-<condition>-<family>` (issue 16): the study of
//! `limbact_experiments::diagnostic` (transparent reach, ramp-and-hold perturbations, identification
//! of the arm's J, B, K and reflex delay) for the three families, after the graph's matrix. With
//! `--diagnostic-graph` the trials run on the node graph (`plant_sim` with `load: arm`,
//! `diagnostic_controller`; [`crate::diagnostic_graph`]); without it in-process (the same plant and
//! control-law code). Lockstep, both give the same numbers bit for bit (tests/tests/diagnostic_graph.rs).
//! `--quick` runs the relaxed arm only; the full job adds the co-contracted arm and doubled sensor
//! noise.

use crate::graph::Graph;
use anyhow::Context;
use limbact_control::DiagnosticFamily;
use limbact_experiments::diagnostic::{run_study, StudyConfig};
use limbact_experiments::Setup;
use limbact_report::diagnostic_study::{summary_entries, write_study, StudyFiles};
use serde_json::Value;
use std::path::Path;
use std::time::{Duration, Instant};

pub struct DiagnosticOutcome {
    /// the `diagnostic` entry of summary.json
    pub summary: Value,
    pub files: StudyFiles,
}

/// What the command line chose for the D-* experiments.
pub struct DiagnosticOptions<'a> {
    pub quick: bool,
    /// `NAME=VALUE` settings of the study (`StudyConfig::apply_set`)
    pub sets: &'a [String],
    /// families (all when empty)
    pub families: Vec<DiagnosticFamily>,
    /// run the trials on the node graph (period, stall timeout) instead of in-process
    pub graph: Option<(&'a mut Graph, u64, Duration)>,
}

/// The families named on the command line (`seha`, `mb`, `mbff`).
pub fn families(names: &[String]) -> anyhow::Result<Vec<DiagnosticFamily>> {
    names
        .iter()
        .map(|n| {
            DiagnosticFamily::ALL
                .into_iter()
                .find(|f| f.name() == n.trim())
                .with_context(|| {
                    format!("--diagnostic-families: unknown family '{n}' (seha, mb, mbff)")
                })
        })
        .collect()
}

/// The study's configuration with the graph's parameters (`setup`) and the command line's settings.
pub fn config(setup: &Setup, sets: &[String]) -> anyhow::Result<StudyConfig> {
    let mut config = StudyConfig::from_setup(setup);
    for s in sets {
        config.apply_set(s).context("--diagnostic-set")?;
    }
    config.validate().context("--diagnostic-set")?;
    Ok(config)
}

/// Runs the study with the graph's parameters (`setup`) and writes it into `dir`.
pub fn run(
    setup: &Setup,
    dir: &Path,
    options: DiagnosticOptions,
) -> anyhow::Result<DiagnosticOutcome> {
    let config = config(setup, options.sets)?;
    let families = if options.families.is_empty() {
        DiagnosticFamily::ALL.to_vec()
    } else {
        options.families
    };
    let started = Instant::now();
    let on_graph = options.graph.is_some();
    let progress = |c: &limbact_experiments::diagnostic::Condition, f: DiagnosticFamily| {
        eprintln!(
            "[D] D-{}-{} ({} / {}, {}) ...",
            c.id,
            f.label().to_uppercase(),
            c.name,
            f.label(),
            if on_graph {
                "on the node graph"
            } else {
                "in-process"
            }
        )
    };
    let runs = match options.graph {
        Some((graph, period_ns, stall)) => crate::diagnostic_graph::run_study_on_graph(
            graph,
            (period_ns, stall),
            setup,
            &config,
            &families,
            options.quick,
            progress,
        ),
        None => run_study(setup, &config, &families, options.quick, progress).map_err(Into::into),
    }
    .context("diagnostic experiments")?;
    let mut config_json = serde_json::to_value(&config)?;
    config_json["ran_on"] = Value::from(if on_graph { "node graph" } else { "in-process" });
    let files = write_study(dir, &config_json, &runs).context("diagnostic experiments")?;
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
