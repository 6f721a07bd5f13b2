//! The scenario refuses nonsensical matrices before it starts any DDS participant, with a message
//! that names the limit.

use std::process::Command;

fn scenario(args: &[&str]) -> (bool, String) {
    let params = concat!(env!("CARGO_MANIFEST_DIR"), "/../../params");
    let out = std::env::temp_dir().join(format!("limbact-scenario-refusal-{}", std::process::id()));
    let o = Command::new(env!("CARGO_BIN_EXE_scenario"))
        .args(["--out", &out.display().to_string()])
        .args([
            "--params",
            &format!("{params}/plant_sim.yaml"),
            "--params",
            &format!("{params}/torque_controller.yaml"),
            "--params",
            &format!("{params}/position_controller.yaml"),
        ])
        .args(args)
        .output()
        .expect("run scenario");
    let _ = std::fs::remove_dir_all(&out);
    (
        o.status.success(),
        String::from_utf8_lossy(&o.stderr).to_string(),
    )
}

#[test]
fn a_chirp_above_the_nyquist_rate_is_refused() {
    let (ok, err) = scenario(&["--chirp-end-frequency-hz", "600"]);
    assert!(!ok);
    assert!(err.contains("refused") && err.contains("Nyquist"), "{err}");
}

#[test]
fn a_torque_beyond_the_actuator_is_refused() {
    let (ok, err) = scenario(&["--chirp-amplitudes-nm", "5000"]);
    assert!(!ok);
    assert!(err.contains("V_r·(P_S − P_T)"), "{err}");
}

#[test]
fn a_step_beyond_the_stroke_is_refused() {
    let (ok, err) = scenario(&["--step-amplitudes-mrad", "3000"]);
    assert!(!ok);
    assert!(err.contains("stroke"), "{err}");
}

#[test]
fn unknown_ids_and_families_are_refused() {
    let (ok, err) = scenario(&["--only", "T-XX-1"]);
    assert!(!ok && err.contains("unknown experiment id"), "{err}");
    let (ok, err) = scenario(&["--controllers", "pid"]);
    assert!(!ok && err.contains("unknown controller family"), "{err}");
}

#[test]
fn a_stall_timeout_that_is_not_a_positive_duration_is_refused_naming_the_option() {
    for bad in [
        "--stall-timeout-s=-1",
        "--stall-timeout-s=nan",
        "--stall-timeout-s=0",
        "--stall-timeout-s=inf",
    ] {
        let (ok, err) = scenario(&[bad]);
        assert!(!ok, "{bad} was accepted");
        assert!(
            err.contains("--stall-timeout-s") && !err.contains("panicked"),
            "{bad}: {err}"
        );
    }
}
