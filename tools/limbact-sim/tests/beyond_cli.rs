//! `limbact-sim robustness` and `limbact-sim study` (issue 7 items 3 and 4) as a user runs them.

use std::path::PathBuf;
use std::process::{Command, Output};

fn sim(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_limbact-sim"))
        .args(args)
        .output()
        .expect("limbact-sim runs")
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("limbact-sim-beyond-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn study_writes_table_csv_and_svg_for_the_asked_grid() {
    let out = tmp("study");
    let o = sim(&[
        "study",
        "--hose-lengths",
        "2,4",
        "--supply-mpa",
        "7",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        stdout.contains("| hose_m | supply_mpa | rise_50_ms"),
        "{stdout}"
    );
    let csv = std::fs::read_to_string(out.join("study.csv")).unwrap();
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(lines.len(), 1 + 2, "{csv}");
    assert!(lines[0].starts_with("hose_m,supply_mpa,rise_50_ms"));
    // the reference hardware row: 4 m, 7 MPa rises within the 20 ms requirement
    let row: Vec<&str> = lines[2].split(',').collect();
    assert_eq!((row[0], row[1]), ("4", "7"));
    let rise_ms: f64 = row[2].parse().unwrap();
    assert!(rise_ms <= 20.0, "{rise_ms}");
    let svg = std::fs::read_to_string(out.join("study.svg")).unwrap();
    assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"));
    // drawn by plotters (issue 12): one line of the one supply in each of the two panels, the
    // requirement dashed in red, axis titles
    let supply_line = svg
        .lines()
        .filter(|l| {
            l.starts_with("<polyline") && l.contains("stroke=\"#1B9E77\" stroke-width=\"2\"")
        })
        .count();
    assert_eq!(supply_line, 2, "{svg}");
    assert!(svg.contains("hose length (m)") && svg.contains("7 MPa"));
    assert!(svg.contains("stroke=\"#FF0000\""), "target line");
    assert!(out.join("study.md").exists());
}

#[test]
fn study_refuses_a_bad_grid() {
    let out = tmp("bad");
    let o = sim(&[
        "study",
        "--hose-lengths",
        "0",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("--hose-lengths"));
}

#[test]
fn robustness_compares_the_three_controllers_and_varies_the_plant() {
    let out = tmp("rob");
    let o = sim(&["robustness", "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let cmp = std::fs::read_to_string(out.join("comparison.csv")).unwrap();
    for family in ["SEHA,", "MB,", "MBFF,"] {
        assert!(cmp.lines().any(|l| l.starts_with(family)), "{cmp}");
    }
    let rob = std::fs::read_to_string(out.join("robustness.csv")).unwrap();
    assert_eq!(rob.lines().count(), 1 + 11, "{rob}");
    for case in [
        "reference,",
        "beta_eff -20%,",
        "friction +20%,",
        "J_load -20%,",
        "P_S +20%,",
        "sensor noise on,",
    ] {
        assert!(rob.lines().any(|l| l.starts_with(case)), "{case} in {rob}");
    }
}
