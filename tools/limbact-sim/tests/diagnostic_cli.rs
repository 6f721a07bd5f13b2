//! `limbact-sim diagnostic`: writes the table, the JSON and the trials; refuses bad `--set`s.

use std::process::Command;

fn sim() -> Command {
    Command::new(env!("CARGO_BIN_EXE_limbact-sim"))
}

fn out_dir(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!(
        "limbact-sim-diagnostic-{}-{name}",
        std::process::id()
    ));
    let _ = std::fs::remove_dir_all(&d);
    d
}

#[test]
fn diagnostic_writes_the_targets_table_and_the_trials() {
    let out = out_dir("run");
    let o = sim()
        .args(["diagnostic", "--nominal-only", "--families", "seha,mb"])
        .args([
            "--set",
            "protocol.repetitions=2",
            "--set",
            "protocol.baselines=1",
        ])
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let table = String::from_utf8_lossy(&o.stdout);
    println!("{table}");
    assert!(table.contains("| relaxed | SEHA |") && table.contains("| relaxed | MB |"));
    assert_eq!(
        std::fs::read_to_string(out.join("diagnostic.md")).unwrap(),
        table.trim_end_matches('\n').to_string() + "\n"
    );
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("diagnostic.json")).unwrap())
            .unwrap();
    let results = json["results"].as_array().unwrap();
    assert_eq!(results.len(), 2);
    assert_eq!(
        results[0]["identification"]["repetitions"]
            .as_array()
            .unwrap()
            .len(),
        2
    );
    for f in ["reach", "perturbed", "baseline"] {
        let csv =
            std::fs::read_to_string(out.join("relaxed").join("seha").join(format!("{f}.csv")))
                .unwrap();
        assert!(csv.lines().count() > 1000, "{f}");
    }
}

#[test]
fn bad_sets_and_families_are_refused_with_the_name() {
    let out = out_dir("bad");
    let o = sim()
        .args(["diagnostic", "--set", "gains.seha.nonsense=1", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("nonsense"));
    let o = sim()
        .args(["diagnostic", "--set", "arm.reflex_delay_s=0.5", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("arm.reflex_delay_s"));
    let o = sim()
        .args(["diagnostic", "--families", "pid", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("pid"));
}
