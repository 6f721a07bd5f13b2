//! The figures, each as SVG and (when a TrueType font is found) PNG:
//! - `fig8_torque_<TAG>`: torque chirps of one controller, one panel per amplitude, reference and
//!   judged output against time (like the paper's Fig. 8);
//! - `fig9_steps_<TAG>`: step responses of one controller, q_load in mrad and normalised by the step
//!   (like Fig. 9);
//! - `bode_<A>Nm`: gain and phase against frequency, one line per controller, at one amplitude.

use crate::ReportError;
use crate::RunTrace;
use limbact_experiments::{ExperimentResult, LoopKind, ResultMetrics};
use plotters::prelude::*;
use std::path::Path;

/// One written figure.
#[derive(Debug, Clone)]
pub struct Figure {
    /// file name without extension
    pub stem: String,
    pub title: String,
    pub png: bool,
}

const FONT: &str = "sans-serif";

/// Registers a system TrueType font for the PNG backend; false when none is found.
pub fn register_font() -> bool {
    use std::sync::OnceLock;
    static FOUND: OnceLock<bool> = OnceLock::new();
    *FOUND.get_or_init(|| {
        let mut candidates: Vec<std::path::PathBuf> = Vec::new();
        if let Some(p) = std::env::var_os("LIMBACT_FONT") {
            candidates.push(p.into());
        }
        for p in [
            "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
            "/usr/share/fonts/TTF/DejaVuSans.ttf",
            "/usr/share/fonts/dejavu/DejaVuSans.ttf",
            "/usr/share/fonts/truetype/liberation/LiberationSans-Regular.ttf",
        ] {
            candidates.push(p.into());
        }
        for c in candidates {
            if let Ok(bytes) = std::fs::read(&c) {
                let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
                if plotters::style::register_font(FONT, FontStyle::Normal, bytes).is_ok() {
                    return true;
                }
            }
        }
        false
    })
}

fn err<E: std::fmt::Debug>(e: E) -> ReportError {
    ReportError::Draw(format!("{e:?}"))
}

/// Draws with `draw_svg`/`draw_png` (the same plotting code instantiated for both backends).
macro_rules! both {
    ($dir:expr, $stem:expr, $size:expr, $png:expr, |$root:ident| $body:block) => {{
        let svg_path = $dir.join(format!("{}.svg", $stem));
        {
            let $root = SVGBackend::new(&svg_path, $size).into_drawing_area();
            $root.fill(&WHITE).map_err(err)?;
            $body
            $root.present().map_err(err)?;
        }
        if $png {
            let png_path = $dir.join(format!("{}.png", $stem));
            let $root = BitMapBackend::new(&png_path, $size).into_drawing_area();
            $root.fill(&WHITE).map_err(err)?;
            $body
            $root.present().map_err(err)?;
        }
        Ok::<(), ReportError>(())
    }};
}

fn range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values.filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return (-1.0, 1.0);
    }
    let pad = ((hi - lo) * 0.08).max(1e-9);
    (lo - pad, hi + pad)
}

fn tags(traces: &[RunTrace], kind: LoopKind) -> Vec<&'static str> {
    let mut out: Vec<&'static str> = Vec::new();
    for t in traces.iter().filter(|t| t.spec.loop_kind == kind) {
        let tag = t.spec.controller.tag();
        if !out.contains(&tag) {
            out.push(tag);
        }
    }
    out
}

/// One controller's Bode points: (tag, [(frequency Hz, gain dB, phase deg)]).
type BodeSeries = (&'static str, Vec<(f64, f64, f64)>);

/// Writes every figure into `dir`; returns what was written.
pub fn write_all(
    dir: &Path,
    traces: &[RunTrace],
    results: &[ExperimentResult],
) -> Result<Vec<Figure>, ReportError> {
    std::fs::create_dir_all(dir).map_err(|source| ReportError::Create {
        path: dir.to_path_buf(),
        source,
    })?;
    let png = register_font();
    let mut figures = Vec::new();

    for tag in tags(traces, LoopKind::Torque) {
        let runs: Vec<&RunTrace> = traces
            .iter()
            .filter(|t| t.spec.loop_kind == LoopKind::Torque && t.spec.controller.tag() == tag)
            .collect();
        let stem = format!("fig8_torque_{tag}");
        let height = 60 + 260 * runs.len() as u32;
        both!(dir, stem, (1200, height), png, |root| {
            let (title_area, body) = root.split_vertically(50);
            title_area
                .titled(
                    &format!(
                        "{tag} torque loop: linear chirp {}–{} Hz, reference and output",
                        chirp_f(runs[0]).0,
                        chirp_f(runs[0]).1
                    ),
                    (FONT, 24),
                )
                .map_err(err)?;
            let panels = body.split_evenly((runs.len(), 1));
            for (panel, run) in panels.iter().zip(&runs) {
                let (lo, hi) = range(run.reference.iter().chain(&run.output).copied());
                let t_end = run.time_s.last().copied().unwrap_or(1.0).max(1e-3);
                let mut chart = ChartBuilder::on(panel)
                    .caption(
                        format!("{}: amplitude {} N·m", run.spec.id, run.spec.amplitude),
                        (FONT, 18),
                    )
                    .margin(8)
                    .x_label_area_size(36)
                    .y_label_area_size(60)
                    .build_cartesian_2d(0.0..t_end, lo..hi)
                    .map_err(err)?;
                chart
                    .configure_mesh()
                    .x_desc("time (s)")
                    .y_desc("torque (N·m)")
                    .label_style((FONT, 14))
                    .draw()
                    .map_err(err)?;
                chart
                    .draw_series(LineSeries::new(
                        run.time_s
                            .iter()
                            .copied()
                            .zip(run.reference.iter().copied()),
                        BLACK.stroke_width(1),
                    ))
                    .map_err(err)?
                    .label("reference")
                    .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK));
                chart
                    .draw_series(LineSeries::new(
                        run.time_s.iter().copied().zip(run.output.iter().copied()),
                        RED.stroke_width(1),
                    ))
                    .map_err(err)?
                    .label(output_label(run))
                    .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], RED));
                chart
                    .configure_series_labels()
                    .background_style(WHITE.mix(0.8))
                    .border_style(BLACK)
                    .label_font((FONT, 14))
                    .draw()
                    .map_err(err)?;
            }
        })?;
        figures.push(Figure {
            stem,
            title: format!("Torque chirps, {tag} (Fig. 8)"),
            png,
        });
    }

    for tag in tags(traces, LoopKind::Position) {
        let runs: Vec<&RunTrace> = traces
            .iter()
            .filter(|t| t.spec.loop_kind == LoopKind::Position && t.spec.controller.tag() == tag)
            .collect();
        let stem = format!("fig9_steps_{tag}");
        both!(dir, stem, (1200, 500), png, |root| {
            let (title_area, body) = root.split_vertically(50);
            title_area
                .titled(&format!("{tag} position loop: steps of q_load"), (FONT, 24))
                .map_err(err)?;
            let (left, right) = body.split_horizontally(600);
            let t_end = runs
                .iter()
                .filter_map(|r| r.time_s.last().copied())
                .fold(1e-3, f64::max);
            for (area, normalised) in [(&left, false), (&right, true)] {
                let ys = |r: &RunTrace| -> Vec<f64> {
                    r.output
                        .iter()
                        .map(|y| {
                            if normalised {
                                y / r.spec.amplitude
                            } else {
                                y * 1e3
                            }
                        })
                        .collect()
                };
                let (lo, hi) = range(runs.iter().flat_map(|r| ys(r)).chain(std::iter::once(0.0)));
                let mut chart = ChartBuilder::on(area)
                    .caption(
                        if normalised {
                            "normalised: q_load / step"
                        } else {
                            "q_load (mrad)"
                        },
                        (FONT, 18),
                    )
                    .margin(8)
                    .x_label_area_size(36)
                    .y_label_area_size(60)
                    .build_cartesian_2d(0.0..t_end, lo..hi)
                    .map_err(err)?;
                chart
                    .configure_mesh()
                    .x_desc("time (s)")
                    .y_desc(if normalised { "ratio" } else { "mrad" })
                    .label_style((FONT, 14))
                    .draw()
                    .map_err(err)?;
                for (i, r) in runs.iter().enumerate() {
                    let color = Palette99::pick(i).to_rgba();
                    let reference: Vec<(f64, f64)> = r
                        .time_s
                        .iter()
                        .zip(&r.reference)
                        .map(|(t, v)| {
                            (
                                *t,
                                if normalised {
                                    v / r.spec.amplitude
                                } else {
                                    v * 1e3
                                },
                            )
                        })
                        .collect();
                    chart
                        .draw_series(LineSeries::new(reference, color.mix(0.5).stroke_width(1)))
                        .map_err(err)?;
                    chart
                        .draw_series(LineSeries::new(
                            r.time_s.iter().copied().zip(ys(r)),
                            color.stroke_width(2),
                        ))
                        .map_err(err)?
                        .label(format!("{} mrad", (r.spec.amplitude * 1e3).round()))
                        .legend(move |(x, y)| {
                            PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
                        });
                }
                chart
                    .configure_series_labels()
                    .position(SeriesLabelPosition::LowerRight)
                    .background_style(WHITE.mix(0.8))
                    .border_style(BLACK)
                    .label_font((FONT, 14))
                    .draw()
                    .map_err(err)?;
            }
        })?;
        figures.push(Figure {
            stem,
            title: format!("Step responses, {tag} (Fig. 9)"),
            png,
        });
    }

    // Bode per amplitude: every torque result at that amplitude
    let mut amplitudes: Vec<f64> = results
        .iter()
        .filter(|r| r.loop_kind == LoopKind::Torque)
        .map(|r| r.amplitude)
        .collect();
    amplitudes.sort_by(f64::total_cmp);
    amplitudes.dedup();
    for a in amplitudes {
        let series: Vec<BodeSeries> = results
            .iter()
            .filter(|r| r.loop_kind == LoopKind::Torque && r.amplitude == a)
            .filter_map(|r| match &r.metrics {
                ResultMetrics::Torque { bode, .. } => Some((
                    r.controller.tag(),
                    bode.iter()
                        .map(|b| (b.freq_hz, b.gain_db, b.phase_deg))
                        .collect(),
                )),
                _ => None,
            })
            .collect();
        if series.iter().all(|(_, s)| s.is_empty()) {
            continue;
        }
        let stem = format!("bode_{}Nm", trim(a));
        both!(dir, stem, (900, 700), png, |root| {
            let (title_area, body) = root.split_vertically(50);
            title_area
                .titled(
                    &format!(
                        "Chirp tracking at {} N·m: gain and phase of output / reference",
                        trim(a)
                    ),
                    (FONT, 22),
                )
                .map_err(err)?;
            let (top, bottom) = body.split_vertically(325);
            let (f_lo, f_hi) = range(series.iter().flat_map(|(_, s)| s.iter().map(|p| p.0)));
            for (area, gain) in [(&top, true), (&bottom, false)] {
                let (lo, hi) = range(
                    series
                        .iter()
                        .flat_map(|(_, s)| s.iter().map(|p| if gain { p.1 } else { p.2 }))
                        .chain([0.0]),
                );
                let mut chart = ChartBuilder::on(area)
                    .margin(8)
                    .x_label_area_size(36)
                    .y_label_area_size(60)
                    .build_cartesian_2d(f_lo..f_hi, lo..hi)
                    .map_err(err)?;
                chart
                    .configure_mesh()
                    .x_desc("frequency (Hz)")
                    .y_desc(if gain { "gain (dB)" } else { "phase (deg)" })
                    .label_style((FONT, 14))
                    .draw()
                    .map_err(err)?;
                for (i, (tag, s)) in series.iter().enumerate() {
                    let color = Palette99::pick(i).to_rgba();
                    let pts: Vec<(f64, f64)> = s
                        .iter()
                        .map(|p| (p.0, if gain { p.1 } else { p.2 }))
                        .collect();
                    chart
                        .draw_series(LineSeries::new(pts.clone(), color.stroke_width(2)))
                        .map_err(err)?
                        .label(tag.to_string())
                        .legend(move |(x, y)| {
                            PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
                        });
                    chart
                        .draw_series(pts.iter().map(|p| Circle::new(*p, 3, color.filled())))
                        .map_err(err)?;
                }
                chart
                    .configure_series_labels()
                    .position(SeriesLabelPosition::LowerLeft)
                    .background_style(WHITE.mix(0.8))
                    .border_style(BLACK)
                    .label_font((FONT, 14))
                    .draw()
                    .map_err(err)?;
            }
        })?;
        figures.push(Figure {
            stem,
            title: format!("Bode-style tracking at {} N·m", trim(a)),
            png,
        });
    }
    Ok(figures)
}

fn chirp_f(run: &RunTrace) -> (f64, f64) {
    match run.spec.reference {
        limbact_experiments::reference::Reference::Chirp(c) => {
            (c.start_frequency_hz, c.end_frequency_hz)
        }
        _ => (0.0, 0.0),
    }
}

fn output_label(run: &RunTrace) -> &'static str {
    match run.spec.controller {
        limbact_experiments::ControllerFamily::Seha => "spring torque k·(q_act − q_load)",
        _ => "actuator torque V_r·ΔP",
    }
}

/// `50`, `2.5`
pub fn trim(x: f64) -> String {
    let r = (x * 1000.0).round() / 1000.0;
    if r.fract() == 0.0 {
        format!("{}", r as i64)
    } else {
        format!("{r}")
    }
}
