//! `limbact-sim robustness` and `limbact-sim study`: issue 7 items 3 and 4 for the controller
//! beyond the paper (MBFF), written as markdown, CSV and (study) an SVG plot drawn with plotters.

#[allow(unused_imports)]
use anyhow::{anyhow, Context};
use limbact_experiments::beyond::{
    adapt_to_hardware, family_figures, robustness_variations, FamilyFigures,
};
use limbact_experiments::{run_experiment, ControllerFamily, MatrixConfig, ResultMetrics, Setup};
use plotters::prelude::*;
use std::fmt::Write as _;
use std::path::Path;

fn ms(v: Option<f64>) -> String {
    v.map_or("-".into(), |s| format!("{:.1}", s * 1e3))
}

fn write(path: &Path, text: &str) -> anyhow::Result<()> {
    std::fs::write(path, text).with_context(|| format!("{}", path.display()))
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
pub fn robustness(setup: &Setup, out: &Path) -> anyhow::Result<()> {
    std::fs::create_dir_all(out).with_context(|| format!("{}: cannot create", out.display()))?;
    let matrix = MatrixConfig::default();
    let mut compare = Vec::new();
    for family in [
        ControllerFamily::Seha,
        ControllerFamily::Mb,
        ControllerFamily::Mbff,
    ] {
        let f = family_figures(setup, family, &matrix)?;
        compare.push((family.tag().to_string(), figure_cells(&f)));
    }
    let mut rows = Vec::new();
    for v in robustness_variations(setup) {
        let f = family_figures(&v.setup, ControllerFamily::Mbff, &matrix)
            .with_context(|| v.name.to_string())?;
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
pub fn study(setup: &Setup, out: &Path, hoses: &[f64], supplies: &[f64]) -> anyhow::Result<()> {
    std::fs::create_dir_all(out).with_context(|| format!("{}: cannot create", out.display()))?;
    let matrix = MatrixConfig::default();
    let step = matrix
        .find("P-MBFF-50")
        .context("the matrix has no P-MBFF-50")?;
    let chirp = matrix
        .find("T-MBFF-50")
        .context("the matrix has no T-MBFF-50")?;
    let mut points = Vec::new();
    for &hose_m in hoses {
        for &supply_pa in supplies {
            let mut s = setup.clone();
            s.plant.hose.length_m = hose_m;
            s.plant.supply_pressure_pa = supply_pa;
            let s = adapt_to_hardware(&s);
            let where_ = format!("hose {hose_m} m, P_S {} MPa", supply_pa / 1e6);
            let r = run_experiment(&step, &s, |_, _| {}).with_context(|| where_.to_string())?;
            let ResultMetrics::Position(m) = r.result.metrics else {
                return Err(anyhow!("{where_}: P-MBFF-50 is not a step"));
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
                    run_experiment(&step, &st, |_, _| {}).with_context(|| where_.to_string())?;
                if let ResultMetrics::Position(mt) = r.result.metrics {
                    if let (true, Some(rise)) = (meets(&mt), mt.rise_time_s) {
                        if best.is_none_or(|(_, b)| rise < b) {
                            best = Some((t_min, rise));
                        }
                    }
                }
            }
            let c = run_experiment(&chirp, &s, |_, _| {}).with_context(|| where_.to_string())?;
            let ResultMetrics::Torque { bode, .. } = c.result.metrics else {
                return Err(anyhow!("{where_}: T-MBFF-50 is not a chirp"));
            };
            let b = bode
                .iter()
                .find(|p| (p.freq_hz - 5.0).abs() < 1e-9)
                .copied()
                .ok_or_else(|| anyhow!("{where_}: no 5 Hz point"))?;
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
    write_svg(&out.join("study.svg"), &points, hoses, supplies)?;
    print!("{md}");
    println!("results in {}", out.display());
    Ok(())
}

/// One panel of the study figure: (title, y from, y to, target line, the value of a point).
type Panel = (
    &'static str,
    f64,
    f64,
    f64,
    Box<dyn Fn(&StudyPoint) -> Option<f64>>,
);

/// Line colours, one per supply pressure.
const COLOURS: [RGBColor; 6] = [
    RGBColor(0x1b, 0x9e, 0x77),
    RGBColor(0xd9, 0x5f, 0x02),
    RGBColor(0x75, 0x70, 0xb3),
    RGBColor(0xe7, 0x29, 0x8a),
    RGBColor(0x66, 0xa6, 0x1e),
    RGBColor(0xe6, 0xab, 0x02),
];

fn plot_err<E: std::fmt::Debug>(e: E) -> anyhow::Error {
    anyhow!("study figure: {e:?}")
}

/// Two panels drawn with plotters (as the report's figures): 50 mrad rise time and 5 Hz phase lag
/// against hose length, one line per supply, the requirement as a dashed red line.
fn write_svg(
    path: &Path,
    points: &[StudyPoint],
    hoses: &[f64],
    supplies: &[f64],
) -> anyhow::Result<()> {
    let x_lo = hoses.iter().cloned().fold(f64::INFINITY, f64::min);
    let x_hi = hoses.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    let x_hi = if x_hi > x_lo { x_hi } else { x_lo + 1.0 };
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
    // plotters lays out text with a TrueType font, even for SVG: the report's font lookup
    if !limbact_report::figures::register_font() {
        return Err(anyhow!(
            "study figure: no TrueType font found (apt-get install fonts-dejavu-core, or set LIMBACT_FONT=file.ttf)"
        ));
    }
    let root = SVGBackend::new(path, (720, 290)).into_drawing_area();
    root.fill(&WHITE).map_err(plot_err)?;
    let areas = root.split_evenly((1, 2));
    for (area, (title, y_lo, y_hi, target, value)) in areas.iter().zip(&panels) {
        let mut chart = ChartBuilder::on(area)
            .caption(*title, ("sans-serif", 13))
            .margin(8)
            .x_label_area_size(36)
            .y_label_area_size(40)
            .build_cartesian_2d(x_lo..x_hi, *y_lo..*y_hi)
            .map_err(plot_err)?;
        chart
            .configure_mesh()
            .x_desc("hose length (m)")
            .x_labels(hoses.len().max(2))
            .y_labels(5)
            .label_style(("sans-serif", 11))
            .draw()
            .map_err(plot_err)?;
        chart
            .draw_series(DashedLineSeries::new(
                [(x_lo, *target), (x_hi, *target)],
                4,
                3,
                RED.stroke_width(1),
            ))
            .map_err(plot_err)?;
        for (i, &ps) in supplies.iter().enumerate() {
            let colour = COLOURS[i % COLOURS.len()];
            let line: Vec<(f64, f64)> = points
                .iter()
                .filter(|p| p.supply_pa == ps)
                .filter_map(|p| value(p).map(|v| (p.hose_m, v.clamp(*y_lo, *y_hi))))
                .collect();
            chart
                .draw_series(LineSeries::new(line, colour.stroke_width(2)))
                .map_err(plot_err)?
                .label(format!("{} MPa", ps / 1e6))
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], colour));
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .label_font(("sans-serif", 11))
            .draw()
            .map_err(plot_err)?;
    }
    root.present().map_err(plot_err)?;
    Ok(())
}
