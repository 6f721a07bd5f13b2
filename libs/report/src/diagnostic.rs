//! Figures of the diagnostic measurement (issue 16), as SVG and (with a font) PNG:
//! - `diag_reach`: the transparent reach per family, angle against the arm's equilibrium and the
//!   true interaction torque;
//! - `diag_perturbation`: the first repetition's perturbation per family, Δq and Δτ (perturbed minus
//!   baseline, what the identification sees);
//! - `diag_estimates`: estimate / truth of J, B, K, G_v and τ_d per family and condition, ± sd.

use crate::figures::{register_font, Figure};
use crate::ReportError;
use limbact_experiments::diagnostic::FamilyResult;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

const FONT: &str = "sans-serif";
const COLOURS: [RGBColor; 3] = [
    RGBColor(200, 30, 30),
    RGBColor(30, 90, 200),
    RGBColor(20, 150, 60),
];

fn err<E: std::fmt::Debug>(e: E) -> ReportError {
    ReportError::Draw(format!("{e:?}"))
}

/// One line: label, colour index, dashed (reference), points.
type Line = (String, usize, bool, Vec<(f64, f64)>);

/// One panel of lines: caption, axis names, lines.
struct Panel {
    caption: String,
    x_desc: &'static str,
    y_desc: &'static str,
    series: Vec<Line>,
}

fn bounds(panel: &Panel) -> ((f64, f64), (f64, f64)) {
    let mut x = (f64::INFINITY, f64::NEG_INFINITY);
    let mut y = (f64::INFINITY, f64::NEG_INFINITY);
    for (_, _, _, pts) in &panel.series {
        for &(a, b) in pts.iter().filter(|p| p.0.is_finite() && p.1.is_finite()) {
            x = (x.0.min(a), x.1.max(a));
            y = (y.0.min(b), y.1.max(b));
        }
    }
    if !x.0.is_finite() {
        return ((0.0, 1.0), (-1.0, 1.0));
    }
    let pad = ((y.1 - y.0) * 0.08).max(1e-6);
    ((x.0, x.1.max(x.0 + 1e-6)), (y.0 - pad, y.1 + pad))
}

fn draw_panels<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    panels: &[Panel],
) -> Result<(), ReportError>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE).map_err(err)?;
    let (title_area, body) = root.split_vertically(50);
    title_area.titled(title, (FONT, 24)).map_err(err)?;
    let areas = body.split_evenly((panels.len(), 1));
    for (area, panel) in areas.iter().zip(panels) {
        let ((x0, x1), (y0, y1)) = bounds(panel);
        let mut chart = ChartBuilder::on(area)
            .caption(&panel.caption, (FONT, 18))
            .margin(8)
            .x_label_area_size(36)
            .y_label_area_size(60)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_desc(panel.x_desc)
            .y_desc(panel.y_desc)
            .label_style((FONT, 14))
            .draw()
            .map_err(err)?;
        for (label, c, dashed, pts) in &panel.series {
            let colour = if *dashed {
                BLACK.mix(0.6)
            } else {
                COLOURS[*c % 3].mix(1.0)
            };
            chart
                .draw_series(LineSeries::new(
                    pts.iter().copied().filter(|p| p.1.is_finite()),
                    colour.stroke_width(if *dashed { 1 } else { 2 }),
                ))
                .map_err(err)?
                .label(label.as_str())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], colour));
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .label_font((FONT, 14))
            .draw()
            .map_err(err)?;
    }
    root.present().map_err(err)
}

fn write_panels(
    dir: &Path,
    stem: &str,
    title: &str,
    panels: &[Panel],
    png: bool,
) -> Result<(), ReportError> {
    let size = (1200, 60 + 300 * panels.len() as u32);
    let svg = dir.join(format!("{stem}.svg"));
    draw_panels(
        &SVGBackend::new(&svg, size).into_drawing_area(),
        title,
        panels,
    )?;
    if png {
        let p = dir.join(format!("{stem}.png"));
        draw_panels(
            &BitMapBackend::new(&p, size).into_drawing_area(),
            title,
            panels,
        )?;
    }
    Ok(())
}

/// Writes the three figures into `dir` from the results of one study (the first condition's
/// results are used for the traces).
pub fn write_diagnostic_figures(
    dir: &Path,
    results: &[FamilyResult],
) -> Result<Vec<Figure>, ReportError> {
    std::fs::create_dir_all(dir).map_err(|source| ReportError::Create {
        path: dir.to_path_buf(),
        source,
    })?;
    let png = register_font();
    let Some(first) = results.first() else {
        return Ok(Vec::new());
    };
    let nominal: Vec<&FamilyResult> = results
        .iter()
        .filter(|r| r.condition == first.condition)
        .collect();
    let mut figures = Vec::new();

    // the transparent reach
    let mut angle = Panel {
        caption: format!("{}: load angle and the arm's equilibrium", first.condition),
        x_desc: "time (s)",
        y_desc: "angle (rad)",
        series: Vec::new(),
    };
    let mut torque = Panel {
        caption: "interaction torque τ_int (true), transparent mode".into(),
        x_desc: "time (s)",
        y_desc: "torque (N·m)",
        series: Vec::new(),
    };
    for (i, r) in nominal.iter().enumerate() {
        if i == 0 {
            angle.series.push((
                "equilibrium q_eq".into(),
                0,
                true,
                r.reach.iter().map(|s| (s.t_s, s.equilibrium_rad)).collect(),
            ));
        }
        angle.series.push((
            r.family.label().into(),
            i,
            false,
            r.reach.iter().map(|s| (s.t_s, s.q_rad)).collect(),
        ));
        torque.series.push((
            format!(
                "{} (RMS {:.2}, peak {:.2} N·m)",
                r.family.label(),
                r.transparency.rms_nm,
                r.transparency.peak_nm
            ),
            i,
            false,
            r.reach
                .iter()
                .map(|s| (s.t_s, s.torque_interaction_nm))
                .collect(),
        ));
    }
    write_panels(
        dir,
        "diag_reach",
        "Transparent mode: a 0.5 rad minimum-jerk reach",
        &[angle, torque],
        png,
    )?;
    figures.push(Figure {
        stem: "diag_reach".into(),
        title: "Diagnostic: transparent reach per family".into(),
        png,
    });

    // the perturbation (first repetition minus the first baseline)
    let mut dq = Panel {
        caption: format!(
            "{}: Δq = perturbed − baseline (first repetition)",
            first.condition
        ),
        x_desc: "time after onset (s)",
        y_desc: "Δq (mrad)",
        series: Vec::new(),
    };
    let mut dtau = Panel {
        caption: "Δτ_int = perturbed − baseline (true)".into(),
        x_desc: "time after onset (s)",
        y_desc: "Δτ (N·m)",
        series: Vec::new(),
    };
    for (i, r) in nominal.iter().enumerate() {
        let Some(rep) = r.identification.repetitions.first() else {
            continue;
        };
        let pts = |f: &dyn Fn(usize) -> f64| -> Vec<(f64, f64)> {
            (0..r.perturbed.len().min(r.baseline.len()))
                .filter(|&k| {
                    let t = r.perturbed[k].t_s - rep.onset_s;
                    (-0.05..=0.45).contains(&t)
                })
                .map(|k| (r.perturbed[k].t_s - rep.onset_s, f(k)))
                .collect()
        };
        dq.series.push((
            r.family.label().into(),
            i,
            false,
            pts(&|k| 1e3 * (r.perturbed[k].q_rad - r.baseline[k].q_rad)),
        ));
        dtau.series.push((
            r.family.label().into(),
            i,
            false,
            pts(&|k| r.perturbed[k].torque_interaction_nm - r.baseline[k].torque_interaction_nm),
        ));
    }
    write_panels(
        dir,
        "diag_perturbation",
        "Position perturbation during the reach (ramp-and-hold, 30 mrad)",
        &[dq, dtau],
        png,
    )?;
    figures.push(Figure {
        stem: "diag_perturbation".into(),
        title: "Diagnostic: perturbation responses per family".into(),
        png,
    });

    // estimates against truth
    let stem = "diag_estimates";
    let conditions: Vec<String> = results.iter().fold(Vec::new(), |mut v, r| {
        if !v.contains(&r.condition) {
            v.push(r.condition.clone());
        }
        v
    });
    let draw = |root: &DrawingArea<SVGBackend, Shift>| -> Result<(), ReportError> {
        estimates_chart(root, results, &conditions)
    };
    let size = (1200, 60 + 280 * conditions.len() as u32);
    let svg = dir.join(format!("{stem}.svg"));
    draw(&SVGBackend::new(&svg, size).into_drawing_area())?;
    if png {
        let p = dir.join(format!("{stem}.png"));
        estimates_chart(
            &BitMapBackend::new(&p, size).into_drawing_area(),
            results,
            &conditions,
        )?;
    }
    figures.push(Figure {
        stem: stem.into(),
        title: "Diagnostic: estimates against the model's true values".into(),
        png,
    });
    Ok(figures)
}

fn estimates_chart<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    results: &[FamilyResult],
    conditions: &[String],
) -> Result<(), ReportError>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE).map_err(err)?;
    let (title_area, body) = root.split_vertically(50);
    title_area
        .titled(
            "Identified / true: J, B, K, G_v, τ_d (mean ± sd over the repetitions)",
            (FONT, 24),
        )
        .map_err(err)?;
    let areas = body.split_evenly((conditions.len().max(1), 1));
    for (area, condition) in areas.iter().zip(conditions) {
        let rows: Vec<&FamilyResult> = results
            .iter()
            .filter(|r| &r.condition == condition)
            .collect();
        let ratios = |r: &FamilyResult| {
            let i = &r.identification;
            let t = &r.truth;
            [
                (i.inertia_kg_m2, t.inertia_kg_m2),
                (i.damping_nm_s_per_rad, t.damping_nm_s_per_rad),
                (i.stiffness_nm_per_rad, t.stiffness_nm_per_rad),
                (
                    i.reflex_gain_nm_s_per_rad,
                    t.reflex_velocity_gain_nm_s_per_rad,
                ),
                (i.reflex_delay_s, t.reflex_delay_s),
            ]
            .map(|(s, truth)| (s.mean / truth, s.sd / truth))
        };
        let mut lo: f64 = 0.85;
        let mut hi: f64 = 1.15;
        for r in &rows {
            for (m, sd) in ratios(r) {
                if m.is_finite() {
                    lo = lo.min(m - sd - 0.02);
                    hi = hi.max(m + sd + 0.02);
                }
            }
        }
        let mut chart = ChartBuilder::on(area)
            .caption(
                format!("{condition} (x: 0 J, 1 B, 2 K, 3 G_v, 4 τ_d)"),
                (FONT, 18),
            )
            .margin(8)
            .x_label_area_size(36)
            .y_label_area_size(60)
            .build_cartesian_2d(-0.5..4.5, lo..hi)
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_desc("parameter")
            .y_desc("estimate / truth")
            .label_style((FONT, 14))
            .draw()
            .map_err(err)?;
        chart
            .draw_series(LineSeries::new(
                [(-0.5, 1.0), (4.5, 1.0)],
                BLACK.stroke_width(1),
            ))
            .map_err(err)?;
        for band in [0.9, 1.1] {
            chart
                .draw_series(LineSeries::new([(-0.5, band), (4.5, band)], BLACK.mix(0.3)))
                .map_err(err)?;
        }
        for (fi, r) in rows.iter().enumerate() {
            let colour = COLOURS[fi % 3];
            let dx = (fi as f64 - 1.0) * 0.15;
            let pts: Vec<(f64, f64, f64)> = ratios(r)
                .iter()
                .enumerate()
                .map(|(k, (m, sd))| (k as f64 + dx, *m, *sd))
                .collect();
            for &(x, m, sd) in &pts {
                chart
                    .draw_series(LineSeries::new(
                        [(x, m - sd), (x, m + sd)],
                        colour.stroke_width(2),
                    ))
                    .map_err(err)?;
            }
            chart
                .draw_series(
                    pts.iter()
                        .map(|&(x, m, _)| Circle::new((x, m), 5, colour.filled())),
                )
                .map_err(err)?
                .label(r.family.label())
                .legend(move |(x, y)| Circle::new((x + 10, y), 5, colour.filled()));
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .label_font((FONT, 14))
            .draw()
            .map_err(err)?;
    }
    root.present().map_err(err)
}
