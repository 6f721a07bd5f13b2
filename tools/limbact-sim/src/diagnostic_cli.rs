//! `limbact-sim diagnostic`: the diagnostic measurement of issue 16 offline (transparent reach,
//! perturbations, identification) for the three families under the three conditions, with the
//! targets table, the figures (`figures/diag_*.svg`) and `report.md`. Method:
//! `docs/diagnostic-measurement.md`.

#[allow(unused_imports)]
use anyhow::{anyhow, Context};
use limbact_control::{DiagnosticFamily, DiagnosticGains};
use limbact_experiments::diagnostic::{run_family, Condition, FamilyResult, Protocol, TrialSample};
use limbact_experiments::Setup;
use limbact_hydraulics::ArmParams;
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;
use std::path::Path;

/// Everything `--set` can change.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct DiagnosticConfig {
    pub gains: DiagnosticGains,
    pub protocol: Protocol,
    pub arm: ArmParams,
    /// the families' torque loops (from `--params`, section torque_controller)
    pub torque: limbact_control::TorqueControllerParams,
}

/// Sets `path=value` (dotted, JSON value or number) in `config`.
pub fn apply_set(config: &mut DiagnosticConfig, set: &str) -> anyhow::Result<()> {
    let (path, value) = set
        .split_once('=')
        .ok_or_else(|| anyhow!("--set '{set}': expected NAME=VALUE"))?;
    let mut root = serde_json::to_value(&*config)?;
    let mut node = &mut root;
    for part in path.split('.') {
        node = node
            .get_mut(part)
            .ok_or_else(|| anyhow!("--set '{set}': no field '{part}' in '{path}'"))?;
    }
    *node = serde_json::from_str(value)
        .with_context(|| format!("--set '{set}': value '{value}' is not a number/JSON"))?;
    *config = serde_json::from_value(root).with_context(|| format!("--set '{set}'"))?;
    Ok(())
}

pub struct Targets;
impl Targets {
    pub const TRANSPARENT_RMS_NM: f64 = 0.5;
    pub const STIFFNESS_DAMPING_ERROR: f64 = 0.10;
    pub const INERTIA_ERROR: f64 = 0.20;
    pub const DELAY_ERROR_S: f64 = 0.005;
}

fn yes(ok: bool) -> &'static str {
    if ok {
        "yes"
    } else {
        "**no**"
    }
}

/// The targets table (markdown) of the results.
pub fn table(results: &[FamilyResult]) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "| condition | family | transparent RMS / peak τ_int (N·m) | perturbation peak (mrad) / rise (ms) | J (kg·m²) | B (N·m·s/rad) | K (N·m/rad) | G_v (N·m·s/rad) | τ_d (ms) | VAF % | RMS ≤ 0.5 | K, B ≤ 10 % | J ≤ 20 % | τ_d ± 5 ms |"
    );
    let _ = writeln!(s, "|{}", " --- |".repeat(14));
    let mut last_condition = String::new();
    for r in results {
        let i = &r.identification;
        let t = &r.truth;
        if r.condition != last_condition {
            let _ = writeln!(
                s,
                "| *{}: truth* | | | | {:.4} | {:.3} | {:.2} | {:.3} | {:.1} | | | | | |",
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
        let _ = writeln!(
            s,
            "| {} | {} | {:.3} / {:.3} | {:.1} ± {:.1} / {:.1} ± {:.1} | {:.4} ± {:.4} ({}) | {:.3} ± {:.3} ({}) | {:.2} ± {:.2} ({}) | {:.3} ± {:.3} | {:.1} ± {:.1} | {:.1} | {} | {} | {} | {} |",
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
            yes(r.transparency.rms_nm <= Targets::TRANSPARENT_RMS_NM),
            yes(i.stiffness_error.abs() <= Targets::STIFFNESS_DAMPING_ERROR
                && i.damping_error.abs() <= Targets::STIFFNESS_DAMPING_ERROR),
            yes(i.inertia_error.abs() <= Targets::INERTIA_ERROR),
            yes(i.delay_error_s.abs() <= Targets::DELAY_ERROR_S),
        );
    }
    s
}

fn write_trial(path: &Path, samples: &[TrialSample]) -> anyhow::Result<()> {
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
    std::fs::write(path, s).with_context(|| format!("{}", path.display()))
}

fn slug(s: &str) -> String {
    s.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() {
                c.to_ascii_lowercase()
            } else {
                '_'
            }
        })
        .collect::<String>()
        .split('_')
        .filter(|p| !p.is_empty())
        .collect::<Vec<_>>()
        .join("_")
}

/// Runs the study and writes `DIR/diagnostic.{json,md}` and the trials' CSVs.
pub fn run(
    setup: &Setup,
    out: &Path,
    sets: &[String],
    families: &[DiagnosticFamily],
    nominal_only: bool,
) -> anyhow::Result<()> {
    let mut config = DiagnosticConfig {
        gains: DiagnosticGains::default(),
        protocol: Protocol::default(),
        arm: setup.plant.arm.clone(),
        torque: setup.torque.clone(),
    };
    for s in sets {
        apply_set(&mut config, s)?;
    }
    let mut setup = setup.clone();
    setup.torque = config.torque.clone();
    setup.torque.validate()?;
    let setup = &setup;
    config.gains.validate()?;
    config.arm.validate()?;
    config.protocol.validate()?;
    let mut conditions = Condition::study(&config.arm);
    if nominal_only {
        conditions.truncate(1);
    }
    std::fs::create_dir_all(out).with_context(|| format!("{}", out.display()))?;
    let mut results = Vec::new();
    for c in &conditions {
        for &f in families {
            eprintln!("diagnostic: {} / {}", c.name, f.label());
            let r = run_family(setup, &config.gains, f, c, &config.protocol)
                .with_context(|| format!("{} / {}", c.name, f.label()))?;
            let dir = out.join(slug(&c.name)).join(f.label().to_lowercase());
            std::fs::create_dir_all(&dir).with_context(|| format!("{}", dir.display()))?;
            write_trial(&dir.join("reach.csv"), &r.reach)?;
            write_trial(&dir.join("perturbed.csv"), &r.perturbed)?;
            write_trial(&dir.join("baseline.csv"), &r.baseline)?;
            results.push(r);
        }
    }
    let md = table(&results);
    println!("{md}");
    let figures =
        limbact_report::diagnostic::write_diagnostic_figures(&out.join("figures"), &results)?;
    let mut report = format!("# Diagnostic measurement (issue 16)\n\n{md}\n");
    for f in &figures {
        report.push_str(&format!(
            "## {}\n\n![{}](figures/{}.svg)\n\n",
            f.title, f.title, f.stem
        ));
    }
    std::fs::write(out.join("report.md"), report).with_context(|| format!("{}", out.display()))?;
    std::fs::write(out.join("diagnostic.md"), &md).with_context(|| format!("{}", out.display()))?;
    let json = serde_json::json!({ "config": config, "results": results });
    std::fs::write(
        out.join("diagnostic.json"),
        serde_json::to_string_pretty(&json)?,
    )
    .with_context(|| format!("{}", out.display()))?;
    Ok(())
}
