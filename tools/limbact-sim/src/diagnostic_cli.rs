//! `limbact-sim diagnostic`: the diagnostic measurement of issue 16 offline (transparent reach,
//! perturbations, identification) for the three families under the three conditions, with the
//! targets table, the figures (`figures/diag_*.svg`) and `report.md`. The study is
//! `limbact_experiments::diagnostic::run_study`, its files `limbact_report::diagnostic_study` (the
//! main job's `D-*` experiments run the same two). Method: `docs/diagnostic-measurement.md`.

use limbact_control::DiagnosticFamily;
use limbact_experiments::diagnostic::{run_study, StudyConfig};
use limbact_experiments::Setup;
use std::path::Path;

/// Runs the study and writes `DIR/diagnostic.{json,md}`, `report.md`, figures and the trials' CSVs.
pub fn run(
    setup: &Setup,
    out: &Path,
    sets: &[String],
    families: &[DiagnosticFamily],
    nominal_only: bool,
) -> Result<(), String> {
    let mut config = StudyConfig::from_setup(setup);
    for s in sets {
        config.apply_set(s)?;
    }
    let runs = run_study(setup, &config, families, nominal_only, |c, f| {
        eprintln!("diagnostic: {} / {}", c.name, f.label())
    })?;
    let config = serde_json::to_value(&config).map_err(|e| e.to_string())?;
    let files = limbact_report::diagnostic_study::write_study(out, &config, &runs)?;
    println!("{}", files.table);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn set_changes_a_nested_field_and_refuses_unknown_names() {
        let mut c = StudyConfig::from_setup(&Setup::default());
        c.apply_set("arm.stiffness_nm_per_rad=20").unwrap();
        assert_eq!(c.arm.stiffness_nm_per_rad, 20.0);
        let e = c.apply_set("arm.stifness=20").unwrap_err();
        assert!(e.contains("no field 'stifness'"), "{e}");
        let e = c.apply_set("arm.stiffness_nm_per_rad").unwrap_err();
        assert!(e.contains("expected NAME=VALUE"), "{e}");
    }
}
