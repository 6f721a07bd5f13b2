//! The 60 s version of the realtime soak (`scripts/soak.sh`, `examples/soak.rs`): the cascade with
//! an external 100 Hz reference process, two observer processes and a participant joining and
//! leaving every 5 s must end with no latched fault and the plant active. Prints the soak's figures
//! (missed periods next to a bare 1 kHz timer of the same run).

use limbact_tests::graph::bin_dir;
use std::process::Command;

#[test]
fn a_60_s_soak_ends_with_no_fault_and_the_plant_active() {
    let exe = bin_dir().join("examples").join("soak");
    assert!(
        exe.exists(),
        "{} not built (scripts/test.sh builds the examples)",
        exe.display()
    );
    let out = Command::new(&exe)
        .args(["--duration-s", "60"])
        .output()
        .expect("run the soak");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    eprintln!("FIGURE soak 60 s:\n{stdout}");
    assert!(
        stdout.contains("latched faults: 0 ")
            && stdout.contains("lifecycle state at the end: active"),
        "soak failed ({}):\n{stdout}\n{}",
        out.status,
        &stderr[stderr.len().saturating_sub(4000)..]
    );
    assert!(out.status.success(), "soak exit {}", out.status);
}
