//! `limbact-sim` as a user runs it.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn sim(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_limbact-sim"))
        .args(args)
        .output()
        .expect("limbact-sim runs")
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("limbact-sim-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn params(file: &str) -> String {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../params")
        .join(file)
        .display()
        .to_string()
}

#[test]
fn experiment_writes_signals_and_metrics_and_prints_the_table() {
    let out = tmp("exp");
    let o = sim(&[
        "experiment",
        "--id",
        "P-MB-50",
        "--params",
        &params("plant_sim.yaml"),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        stdout.contains("P-MB-50") && stdout.contains("rise ms"),
        "{stdout}"
    );
    let csv = std::fs::read_to_string(out.join("P-MB-50/signals.csv")).unwrap();
    // one row per controller period (1.55 s at 1 ms) plus the header
    assert_eq!(csv.lines().count(), 1550 + 1);
    let metrics: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("P-MB-50/metrics.json")).unwrap())
            .unwrap();
    assert_eq!(metrics["id"], "P-MB-50");
    assert_eq!(metrics["loop"], "position");
    assert!(metrics["rise_time_s"].as_f64().unwrap() > 0.0);
}

#[test]
fn unknown_ids_and_bad_parameter_files_are_clear_errors() {
    let out = tmp("bad");
    let o = sim(&[
        "experiment",
        "--id",
        "T-MB-51",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        e.contains("unknown experiment id 'T-MB-51'") && e.contains("T-MB-50"),
        "{e}"
    );
    let bad = out.join("bad.yaml");
    std::fs::write(
        &bad,
        "plant_sim:\n  ros__parameters:\n    fluid: {bulk_modulus_pa: -1.0}\n",
    )
    .unwrap();
    let o = sim(&[
        "experiment",
        "--id",
        "T-MB-5",
        "--params",
        bad.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        e.contains("bad.yaml") && e.contains("fluid.bulk_modulus_pa"),
        "{e}"
    );
}

fn write_input(dir: &Path, rows: &[(f64, f64)]) -> PathBuf {
    let p = dir.join("in.csv");
    let mut s = String::from("t,u\n");
    for (t, u) in rows {
        s.push_str(&format!("{t},{u}\n"));
    }
    std::fs::write(&p, s).unwrap();
    p
}

#[test]
fn replay_writes_one_row_per_input_row_and_compares() {
    let dir = tmp("replay");
    let rows: Vec<(f64, f64)> = (0..200)
        .map(|k| (k as f64 * 0.0025, if k < 100 { 1.0 } else { -0.5 }))
        .collect();
    let input = write_input(&dir, &rows);
    let output = dir.join("out.csv");
    let o = sim(&[
        "replay",
        "--params",
        &params("plant_sim.yaml"),
        "--mechanics",
        "rigid",
        "--load",
        "free",
        "--input",
        input.to_str().unwrap(),
        "--output",
        output.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = std::fs::read_to_string(&output).unwrap();
    let mut lines = text.lines();
    assert_eq!(
        lines.next().unwrap(),
        "t,u,x_v,p_a,p_b,q_act,qd_act,q_load,qd_load,torque_act,torque_spring"
    );
    let body: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|c| c.parse().unwrap()).collect())
        .collect();
    assert_eq!(body.len(), rows.len());
    assert_eq!(body[0][3], 3.5e6); // initial null pressure
    assert!(
        body[99][5] > 0.0,
        "1 V should have moved the joint: {:?}",
        body[99]
    );
    // comparing the output with itself: zero error, 100 % VAF
    let measured = dir.join("measured.csv");
    let subset: String = text
        .lines()
        .map(|l| {
            let c: Vec<&str> = l.split(',').collect();
            format!("{},{},{}\n", c[0], c[3], c[7])
        })
        .collect();
    std::fs::write(&measured, subset).unwrap();
    let o = sim(&[
        "replay",
        "--mechanics",
        "rigid",
        "--load",
        "free",
        "--input",
        input.to_str().unwrap(),
        "--output",
        output.to_str().unwrap(),
        "--compare",
        measured.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let report = String::from_utf8_lossy(&o.stdout);
    for signal in ["p_a", "q_load"] {
        let line = report
            .lines()
            .find(|l| l.starts_with(signal))
            .unwrap_or_else(|| panic!("{report}"));
        let cells: Vec<&str> = line.split_whitespace().collect();
        assert_eq!(cells[1].parse::<f64>().unwrap(), 0.0, "{line}");
        assert_eq!(cells[2], "100.00", "{line}");
    }
}

#[test]
fn replay_refuses_bad_files_naming_the_line() {
    let dir = tmp("replay-bad");
    let output = dir.join("out.csv");
    let cases: [(&str, &str); 4] = [
        ("t,v\n0,1\n", "columns 't' and 'u'"),
        (
            "t,u\n0,1\n0.001,abc\n",
            ":3: column 'u': 'abc' is not a number",
        ),
        ("t,u\n0,1\n0.002,1\n0.001,1\n", ":4: time goes backwards"),
        ("t,u\n0,1\n0.001\n", ":3: 1 cells, the header has 2"),
    ];
    for (text, expected) in cases {
        let input = dir.join("in.csv");
        std::fs::write(&input, text).unwrap();
        let o = sim(&[
            "replay",
            "--mechanics",
            "seha",
            "--load",
            "blocked",
            "--input",
            input.to_str().unwrap(),
            "--output",
            output.to_str().unwrap(),
        ]);
        assert!(!o.status.success());
        let e = String::from_utf8_lossy(&o.stderr);
        assert!(e.contains(expected), "expected '{expected}' in: {e}");
    }
    let o = sim(&[
        "replay",
        "--mechanics",
        "springy",
        "--load",
        "blocked",
        "--input",
        "x",
        "--output",
        "y",
    ]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("seha"));
}

#[test]
fn tune_ranks_candidates() {
    let o = sim(&[
        "tune",
        "--id",
        "T-MB-50",
        "--chirp-duration",
        "2",
        "--set",
        "torque.mb.pressure_pi.p=10,40",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s = String::from_utf8_lossy(&o.stdout);
    let ranked: Vec<&str> = s.lines().skip(2).collect();
    assert_eq!(ranked.len(), 2, "{s}");
    // the stiffer loop tracks better, so ranks first
    assert!(ranked[0].split_whitespace().nth(1) == Some("40"), "{s}");
    let o = sim(&["tune", "--id", "T-MB-50", "--set", "torque.mb.nonsense=1"]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("nonsense"));
}
