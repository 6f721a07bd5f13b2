//! The gain-change sweep section of the report: run for the setup and matrix the summary carries,
//! appended to report.md and index.html (before the figure check), every figure in robustness.json.

use limbact_experiments::{ControllerFamily, MatrixConfig, Setup};
use limbact_report::robustness::add_to_report;

#[test]
fn the_sweep_is_run_for_the_graphs_setup_and_lands_in_both_pages() {
    let matrix = MatrixConfig {
        chirp_amplitudes_nm: vec![50.0],
        chirp_duration_s: 1.0,
        step_amplitudes_rad: vec![0.01],
        step_duration_s: 0.3,
        controllers: vec![ControllerFamily::Mb],
        ..MatrixConfig::default()
    };
    let out = std::env::temp_dir().join(format!("limbact-robustness-test-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(out.join("report.md"), "# report\n").unwrap();
    std::fs::write(
        out.join("index.html"),
        "<html><body><p>x</p><script>check()</script></body></html>",
    )
    .unwrap();
    add_to_report(&out, &Setup::default(), &matrix).unwrap();
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    for plant in [
        "reference",
        "P_S -20%",
        "P_S +20%",
        "hose x1.5",
        "friction x1.5",
    ] {
        assert!(md.contains(&format!("| {plant} | MB |")), "{plant}: {md}");
    }
    assert!(
        md.contains("rise 10 mrad (ms)") && md.contains("50 N·m at 5 Hz"),
        "{md}"
    );
    // the paper's MB row beside the shipped one: P-MB-10 waits for the integrator with the paper's
    // gains (590.2 ms; the 0.3 s record of this matrix ends before it rises: "–")
    let row = md
        .lines()
        .find(|l| l.starts_with("| P-MB-10 |"))
        .expect("P-MB-10 row");
    assert!(row.contains("| – / "), "{row}");
    let html = std::fs::read_to_string(out.join("index.html")).unwrap();
    let table = html
        .find("Robustness of the gains")
        .expect("section in index.html");
    assert!(
        table < html.find("<script>").unwrap(),
        "before the figure check"
    );
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("robustness.json")).unwrap())
            .unwrap();
    assert_eq!(json.as_array().unwrap().len(), 5);
    let _ = std::fs::remove_dir_all(&out);
}
