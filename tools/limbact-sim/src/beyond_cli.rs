//! `limbact-sim robustness` and `limbact-sim study`: issue 7 items 3 and 4 for the controller
//! beyond the paper (MBFF), written as markdown, CSV and (study) a hand-written SVG plot.

use limbact_experiments::beyond::{
    adapt_to_hardware, family_figures, robustness_variations, FamilyFigures,
};
use limbact_experiments::{run_experiment, ControllerFamily, MatrixConfig, ResultMetrics, Setup};
use std::fmt::Write as _;
use std::path::Path;

fn ms(v: Option<f64>) -> String {
    v.map_or("-".into(), |s| format!("{:.1}", s * 1e3))
}

fn write(path: &Path, text: &str) -> Result<(), String> {
    std::fs::write(path, text).map_err(|e| format!("{}: {e}", path.display()))
}

const FIGURE_HEADER: [&str; 12] = [
    "rise_50_ms",
    "overshoot_50",
    "settling_50_ms",
    "sse_50_mrad",
    "max_overshoot_all_steps",
    "max_rise_all_steps_ms",
    "max_tail_p2p_mrad",
    "gain_5hz_50nm_db",
    "phase_5hz_50nm_deg",
    "spread_5hz_db",
    "resolution_max_err_nm",
    "checks_met_of_11",
];

/// The eleven checks of issue 7 (see docs/beyond-the-paper.md): 50 mrad rise ≤ 20 ms, overshoot
/// ≤ 1.05, settling ≤ 100 ms, sse ≤ 0.5 mrad; every step overshoot ≤ 1.05, every step rises, no step
/// moves 4 encoder counts or more in its last 0.5 s; 50 N·m at 5 Hz within ±1 dB and ≤ 30° lag,
/// spread ≤ 1 dB; 0.5 N·m held within ±0.5 N·m.
fn checks_met(f: &FamilyFigures) -> usize {
    let s50 = f.step(0.050).map(|s| s.metrics);
    let c50 = f.chirp(50.0).map(|c| c.at_5_hz);
    let four_counts = 4.0 * 2.0 * std::f64::consts::PI / 65536.0;
    [
        s50.and_then(|m| m.rise_time_s).is_some_and(|r| r <= 0.020),
        s50.is_some_and(|m| m.overshoot_ratio <= 1.05),
        s50.and_then(|m| m.settling_time_s)
            .is_some_and(|t| t <= 0.100),
        s50.is_some_and(|m| m.steady_state_error <= 0.5e-3),
        f.max_overshoot_ratio() <= 1.05,
        f.steps.iter().all(|s| s.metrics.rise_time_s.is_some()),
        f.steps
            .iter()
            .all(|s| s.tail_peak_to_peak_rad < four_counts),
        c50.is_some_and(|b| b.gain_db.abs() <= 1.0),
        c50.is_some_and(|b| b.phase_deg >= -30.0),
        f.spread_5_hz_db <= 1.0,
        f.resolution_max_error_nm <= 0.5,
    ]
    .iter()
    .filter(|ok| **ok)
    .count()
}

fn figure_cells(f: &FamilyFigures) -> Vec<String> {
    let s50 = f.step(0.050).map(|s| s.metrics);
    let c50 = f.chirp(50.0).map(|c| c.at_5_hz);
    let max_rise = f
        .steps
        .iter()
        .map(|s| s.metrics.rise_time_s.unwrap_or(f64::INFINITY))
        .fold(0.0, f64::max);
    let max_p2p = f
        .steps
        .iter()
        .map(|s| s.tail_peak_to_peak_rad)
        .fold(0.0, f64::max);
    vec![
        ms(s50.and_then(|m| m.rise_time_s)),
        s50.map_or("-".into(), |m| format!("{:.3}", m.overshoot_ratio)),
        ms(s50.and_then(|m| m.settling_time_s)),
        s50.map_or("-".into(), |m| format!("{:.3}", m.steady_state_error * 1e3)),
        format!("{:.3}", f.max_overshoot_ratio()),
        if max_rise.is_finite() {
            format!("{:.1}", max_rise * 1e3)
        } else {
            "-".into()
        },
        format!("{:.3}", max_p2p * 1e3),
        c50.map_or("-".into(), |b| format!("{:+.2}", b.gain_db)),
        c50.map_or("-".into(), |b| format!("{:+.1}", b.phase_deg)),
        format!("{:.2}", f.spread_5_hz_db),
        format!("{:.3}", f.resolution_max_error_nm),
        format!("{}", checks_met(f)),
    ]
}

fn markdown_table(first: &str, rows: &[(String, Vec<String>)], header: &[&str]) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "| {first} | {} |", header.join(" | "));
    let _ = writeln!(
        s,
        "|{}",
        std::iter::repeat_n(" --- |", header.len() + 1).collect::<String>()
    );
    for (name, cells) in rows {
        let _ = writeln!(s, "| {name} | {} |", cells.join(" | "));
    }
    s
}

fn csv_table(first: &str, rows: &[(String, Vec<String>)], header: &[&str]) -> String {
    let mut s = format!("{first},{}\n", header.join(","));
    for (name, cells) in rows {
        let _ = writeln!(s, "{name},{}", cells.join(","));
    }
    s
}

/// Issue 7 item 3 (and the comparison on the reference plant).
pub fn robustness(setup: &Setup, out: &Path) -> Result<(), String> {
    std::fs::create_dir_all(out).map_err(|e| format!("{}: cannot create: {e}", out.display()))?;
    let matrix = MatrixConfig::default();
    let mut compare = Vec::new();
    for family in [
        ControllerFamily::Seha,
        ControllerFamily::Mb,
        ControllerFamily::Mbff,
    ] {
        let f = family_figures(setup, family, &matrix).map_err(|e| e.to_string())?;
        compare.push((family.tag().to_string(), figure_cells(&f)));
    }
    let mut rows = Vec::new();
    for v in robustness_variations(setup) {
        let f = family_figures(&v.setup, ControllerFamily::Mbff, &matrix)
            .map_err(|e| format!("{}: {e}", v.name))?;
        rows.push((v.name, figure_cells(&f)));
    }
    let md = format!(
        "comparison on the reference plant (same plant, gains of params/)\n\n{}\n\
         robustness of MBFF (same gains and controller model; plant varied)\n\n{}",
        markdown_table("controller", &compare, &FIGURE_HEADER),
        markdown_table("plant", &rows, &FIGURE_HEADER)
    );
    write(
        &out.join("comparison.csv"),
        &csv_table("controller", &compare, &FIGURE_HEADER),
    )?;
    write(
        &out.join("robustness.csv"),
        &csv_table("plant", &rows, &FIGURE_HEADER),
    )?;
    write(&out.join("robustness.md"), &md)?;
    print!("{md}");
    println!("results in {}", out.display());
    Ok(())
}

/// Hose lengths and supply pressures of the design study.
pub const STUDY_HOSE_LENGTHS_M: [f64; 4] = [1.0, 2.0, 3.0, 4.0];
pub const STUDY_SUPPLY_PRESSURES_PA: [f64; 4] = [5.0e6, 7.0e6, 10.0e6, 14.0e6];
/// trajectory durations tried for the "fastest" column (the shipped value is 40 ms)
pub const STUDY_TRAJECTORY_DURATIONS_S: [f64; 5] = [0.020, 0.025, 0.030, 0.035, 0.040];

#[derive(Debug, Clone, Copy)]
struct StudyPoint {
    hose_m: f64,
    supply_pa: f64,
    rise_s: Option<f64>,
    overshoot: f64,
    settling_s: Option<f64>,
    /// fastest trajectory (min_duration_s) that still meets overshoot ≤ 1.05 and settling ≤ 100 ms
    best_min_duration_s: Option<f64>,
    best_rise_s: Option<f64>,
    gain_db: f64,
    phase_deg: f64,
}

/// Issue 7 item 4: rise time and 5 Hz tracking of MBFF against hose length and supply pressure.
pub fn study(setup: &Setup, out: &Path, hoses: &[f64], supplies: &[f64]) -> Result<(), String> {
    std::fs::create_dir_all(out).map_err(|e| format!("{}: cannot create: {e}", out.display()))?;
    let matrix = MatrixConfig::default();
    let step = matrix
        .find("P-MBFF-50")
        .ok_or("the matrix has no P-MBFF-50")?;
    let chirp = matrix
        .find("T-MBFF-50")
        .ok_or("the matrix has no T-MBFF-50")?;
    let mut points = Vec::new();
    for &hose_m in hoses {
        for &supply_pa in supplies {
            let mut s = setup.clone();
            s.plant.hose.length_m = hose_m;
            s.plant.supply_pressure_pa = supply_pa;
            let s = adapt_to_hardware(&s);
            let where_ = format!("hose {hose_m} m, P_S {} MPa", supply_pa / 1e6);
            let r = run_experiment(&step, &s, |_, _| {}).map_err(|e| format!("{where_}: {e}"))?;
            let ResultMetrics::Position(m) = r.result.metrics else {
                return Err(format!("{where_}: P-MBFF-50 is not a step"));
            };
            // the hardware's own limit: the shortest trajectory the same gains still follow
            let meets = |m: &limbact_experiments::metrics::StepMetrics| {
                m.overshoot_ratio <= 1.05 && m.settling_time_s.is_some_and(|t| t <= 0.100)
            };
            let mut best: Option<(f64, f64)> = None;
            for t_min in STUDY_TRAJECTORY_DURATIONS_S {
                let mut st = s.clone();
                st.position.mb_trajectory.trajectory.min_duration_s = t_min;
                let r =
                    run_experiment(&step, &st, |_, _| {}).map_err(|e| format!("{where_}: {e}"))?;
                if let ResultMetrics::Position(mt) = r.result.metrics {
                    if let (true, Some(rise)) = (meets(&mt), mt.rise_time_s) {
                        if best.is_none_or(|(_, b)| rise < b) {
                            best = Some((t_min, rise));
                        }
                    }
                }
            }
            let c = run_experiment(&chirp, &s, |_, _| {}).map_err(|e| format!("{where_}: {e}"))?;
            let ResultMetrics::Torque { bode, .. } = c.result.metrics else {
                return Err(format!("{where_}: T-MBFF-50 is not a chirp"));
            };
            let b = bode
                .iter()
                .find(|p| (p.freq_hz - 5.0).abs() < 1e-9)
                .copied()
                .ok_or_else(|| format!("{where_}: no 5 Hz point"))?;
            points.push(StudyPoint {
                hose_m,
                supply_pa,
                rise_s: m.rise_time_s,
                overshoot: m.overshoot_ratio,
                settling_s: m.settling_time_s,
                best_min_duration_s: best.map(|b| b.0),
                best_rise_s: best.map(|b| b.1),
                gain_db: b.gain_db,
                phase_deg: b.phase_deg,
            });
        }
    }
    let header = [
        "supply_mpa",
        "rise_50_ms",
        "overshoot_50",
        "settling_50_ms",
        "fastest_traj_ms",
        "fastest_rise_50_ms",
        "gain_5hz_50nm_db",
        "phase_5hz_50nm_deg",
    ];
    let rows: Vec<(String, Vec<String>)> = points
        .iter()
        .map(|p| {
            (
                format!("{}", p.hose_m),
                vec![
                    format!("{}", p.supply_pa / 1e6),
                    ms(p.rise_s),
                    format!("{:.3}", p.overshoot),
                    ms(p.settling_s),
                    ms(p.best_min_duration_s),
                    ms(p.best_rise_s),
                    format!("{:+.2}", p.gain_db),
                    format!("{:+.1}", p.phase_deg),
                ],
            )
        })
        .collect();
    let md = format!(
        "design study, MBFF (gains of params/, controller model set to the hardware)\n\n{}",
        markdown_table("hose_m", &rows, &header)
    );
    write(&out.join("study.csv"), &csv_table("hose_m", &rows, &header))?;
    write(&out.join("study.md"), &md)?;
    write(&out.join("study.svg"), &svg(&points, hoses, supplies))?;
    print!("{md}");
    println!("results in {}", out.display());
    Ok(())
}

/// Two panels: 50 mrad rise time and 5 Hz phase lag against hose length, one line per supply.
/// One panel of the study figure: (title, y from, y to, target line, the value of a point).
type Panel = (
    &'static str,
    f64,
    f64,
    f64,
    Box<dyn Fn(&StudyPoint) -> Option<f64>>,
);

fn svg(points: &[StudyPoint], hoses: &[f64], supplies: &[f64]) -> String {
    let colours = [
        "#1b9e77", "#d95f02", "#7570b3", "#e7298a", "#66a61e", "#e6ab02",
    ];
    let (w, h) = (360.0, 260.0);
    let (ml, mr, mt, mb) = (55.0, 15.0, 30.0, 45.0);
    let x_lo = hoses.iter().cloned().fold(f64::INFINITY, f64::min);
    let x_hi = hoses.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    let mut s = String::new();
    let _ = writeln!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{}" height="{}" font-family="sans-serif" font-size="11">"#,
        2.0 * w,
        h + 30.0
    );
    let _ = writeln!(s, r#"<rect width="100%" height="100%" fill="white"/>"#);
    let panels: [Panel; 2] = [
        (
            "50 mrad step: 10-90 % rise (ms); target ≤ 20",
            0.0,
            40.0,
            20.0,
            Box::new(|p: &StudyPoint| p.rise_s.map(|r| r * 1e3)),
        ),
        (
            "50 N·m at 5 Hz: phase lag (deg); target ≤ 30",
            0.0,
            40.0,
            30.0,
            Box::new(|p: &StudyPoint| Some(-p.phase_deg)),
        ),
    ];
    for (k, (title, y_lo, y_hi, target, value)) in panels.iter().enumerate() {
        let ox = k as f64 * w;
        let px = |x: f64| ox + ml + (x - x_lo) / (x_hi - x_lo).max(1e-9) * (w - ml - mr);
        let py =
            |y: f64| mt + (1.0 - (y.clamp(*y_lo, *y_hi) - y_lo) / (y_hi - y_lo)) * (h - mt - mb);
        let _ = writeln!(s, r#"<text x="{}" y="18">{title}</text>"#, ox + ml);
        // axes, ticks
        let _ = writeln!(
            s,
            r#"<line x1="{0}" y1="{1}" x2="{0}" y2="{2}" stroke="black"/><line x1="{0}" y1="{2}" x2="{3}" y2="{2}" stroke="black"/>"#,
            px(x_lo),
            py(*y_hi),
            py(*y_lo),
            px(x_hi)
        );
        for &x in hoses {
            let _ = writeln!(
                s,
                r#"<text x="{}" y="{}" text-anchor="middle">{x}</text>"#,
                px(x),
                py(*y_lo) + 15.0
            );
        }
        let _ = writeln!(
            s,
            r#"<text x="{}" y="{}" text-anchor="middle">hose length (m)</text>"#,
            ox + ml + (w - ml - mr) / 2.0,
            py(*y_lo) + 32.0
        );
        let mut y = *y_lo;
        while y <= *y_hi + 1e-9 {
            let _ = writeln!(
                s,
                r##"<text x="{0}" y="{1}" text-anchor="end">{y}</text><line x1="{2}" y1="{4}" x2="{3}" y2="{4}" stroke="#ddd"/>"##,
                px(x_lo) - 4.0,
                py(y) + 4.0,
                px(x_lo),
                px(x_hi),
                py(y)
            );
            y += 10.0;
        }
        let _ = writeln!(
            s,
            r#"<line x1="{0}" y1="{2}" x2="{1}" y2="{2}" stroke="red" stroke-dasharray="4,3"/>"#,
            px(x_lo),
            px(x_hi),
            py(*target)
        );
        for (i, &ps) in supplies.iter().enumerate() {
            let c = colours[i % colours.len()];
            let pts: Vec<String> = points
                .iter()
                .filter(|p| p.supply_pa == ps)
                .filter_map(|p| value(p).map(|v| format!("{:.1},{:.1}", px(p.hose_m), py(v))))
                .collect();
            let _ = writeln!(
                s,
                r#"<polyline fill="none" stroke="{c}" stroke-width="2" points="{}"/>"#,
                pts.join(" ")
            );
            let _ = writeln!(
                s,
                r#"<text x="{}" y="{}" fill="{c}">{} MPa</text>"#,
                ox + w - mr - 50.0,
                mt + 12.0 + 13.0 * i as f64,
                ps / 1e6
            );
        }
    }
    s.push_str("</svg>\n");
    s
}
