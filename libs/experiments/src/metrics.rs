//! The metrics of `shared/design/experiments.md`.

use crate::reference::LinearChirp;
use nalgebra::{SMatrix, SVector};
use serde::{Deserialize, Serialize};

/// Step-response figures; `None` where the response never got there (serialised as `null`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StepMetrics {
    /// 10 % → 90 % of the step, s
    pub rise_time_s: Option<f64>,
    /// peak / step (1.0 = no overshoot)
    pub overshoot_ratio: f64,
    /// from the step instant to the last exit from the ±5 % band, s
    pub settling_time_s: Option<f64>,
    /// mean |y − step| over the last 10 % of the record, in the units of y
    pub steady_state_error: f64,
}

/// Linear interpolation of the first time `y` reaches `level` (crossing in the step's direction).
fn first_reach(t: &[f64], y: &[f64], level: f64, sign: f64, from: usize) -> Option<(usize, f64)> {
    for i in from.max(1)..y.len() {
        if sign * y[i] >= sign * level {
            if i == from.max(1) && sign * y[i - 1] >= sign * level {
                return Some((i - 1, t[i - 1]));
            }
            let f = (level - y[i - 1]) / (y[i] - y[i - 1]);
            return Some((i, t[i - 1] + f * (t[i] - t[i - 1])));
        }
    }
    None
}

/// Rise time, overshoot ratio, 5 % settling time and steady-state error of `y` answering a step of
/// size `step` (≠ 0) applied at `step_time_s`. Samples before the step instant are ignored.
pub fn step_metrics(t: &[f64], y: &[f64], step: f64, step_time_s: f64) -> StepMetrics {
    assert_eq!(t.len(), y.len(), "time and signal lengths differ");
    let start = t
        .iter()
        .position(|&ti| ti >= step_time_s)
        .unwrap_or(t.len());
    let (t, y) = (&t[start..], &y[start..]);
    let sign = step.signum();
    let rise_time_s = match (
        first_reach(t, y, 0.1 * step, sign, 0),
        first_reach(t, y, 0.9 * step, sign, 0),
    ) {
        (Some((_, t10)), Some((_, t90))) => Some(t90 - t10),
        _ => None,
    };
    let peak = y.iter().map(|v| v / step).fold(f64::NEG_INFINITY, f64::max);
    let band = 0.05 * step.abs();
    let settling_time_s = match y.iter().rposition(|v| (v - step).abs() > band) {
        None => Some(0.0),
        Some(i) if i + 1 < y.len() => Some(t[i + 1] - step_time_s),
        Some(_) => None,
    };
    let tail = (y.len() / 10).max(1);
    let steady_state_error = y[y.len() - tail..]
        .iter()
        .map(|v| (v - step).abs())
        .sum::<f64>()
        / tail as f64;
    StepMetrics {
        rise_time_s,
        overshoot_ratio: if peak.is_finite() { peak } else { 0.0 },
        settling_time_s,
        steady_state_error,
    }
}

/// One point of a chirp's frequency response.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BodePoint {
    pub freq_hz: f64,
    /// 20·log10 |Y/R|
    pub gain_db: f64,
    /// ∠Y − ∠R in degrees, in (−180, 180]; negative is a lag
    pub phase_deg: f64,
}

/// Least-squares fit on the samples in [t0, t1] of a sinusoid at the chirp's phase φ(t) whose
/// phasor may drift linearly in time around `tc`:
/// `(a + a₁·(t − tc))·sin φ + (b + b₁·(t − tc))·cos φ + c`. Returns the phasor (a, b) at `tc`, so the
/// estimate belongs to the frequency at `tc` even where the window is clipped by the record's ends.
fn fit_sinusoid(
    t: &[f64],
    y: &[f64],
    chirp: &LinearChirp,
    t0: f64,
    t1: f64,
    tc: f64,
) -> Option<(f64, f64)> {
    let mut ata = SMatrix::<f64, 5, 5>::zeros();
    let mut aty = SVector::<f64, 5>::zeros();
    let mut n = 0;
    for (ti, yi) in t.iter().zip(y) {
        if *ti < t0 || *ti > t1 {
            continue;
        }
        let phi = chirp.phase_rad(*ti);
        let dt = *ti - tc;
        let row =
            SVector::<f64, 5>::from([phi.sin(), phi.cos(), dt * phi.sin(), dt * phi.cos(), 1.0]);
        ata += row * row.transpose();
        aty += row * *yi;
        n += 1;
    }
    if n < 16 {
        return None;
    }
    let x = ata.lu().solve(&aty)?;
    Some((x[0], x[1]))
}

/// Gain and phase of `y` against the chirp reference `r` at each frequency in `freqs_hz`, each
/// estimated on a window of ±1 period around the instant the chirp passes that frequency (clipped to
/// the record) by a least-squares fit of a sinusoid at the chirp's instantaneous phase (see
/// `fit_sinusoid`).
pub fn chirp_bode(
    t: &[f64],
    r: &[f64],
    y: &[f64],
    chirp: &LinearChirp,
    freqs_hz: &[f64],
) -> Vec<BodePoint> {
    let mut out = Vec::new();
    for &f in freqs_hz {
        let tc = chirp.time_at_frequency_s(f);
        let half = 1.0 / f;
        let t0 = (tc - half).max(0.0);
        let t1 = (tc + half).min(chirp.duration_s);
        let (Some((ar, br)), Some((ay, by))) = (
            fit_sinusoid(t, r, chirp, t0, t1, tc),
            fit_sinusoid(t, y, chirp, t0, t1, tc),
        ) else {
            continue;
        };
        let gain = (ay * ay + by * by).sqrt() / (ar * ar + br * br).sqrt();
        // y ≈ |Y|·sin(φ + θ) with a = |Y|cos θ, b = |Y| sin θ
        let mut phase = (by.atan2(ay) - br.atan2(ar)).to_degrees();
        while phase > 180.0 {
            phase -= 360.0;
        }
        while phase <= -180.0 {
            phase += 360.0;
        }
        out.push(BodePoint {
            freq_hz: f,
            gain_db: 20.0 * gain.log10(),
            phase_deg: phase,
        });
    }
    out
}

/// √(mean (y − r)²)
pub fn rms_error(r: &[f64], y: &[f64]) -> f64 {
    assert_eq!(r.len(), y.len(), "signal lengths differ");
    if r.is_empty() {
        return 0.0;
    }
    (r.iter().zip(y).map(|(a, b)| (b - a).powi(2)).sum::<f64>() / r.len() as f64).sqrt()
}

/// Spread of gains (dB) across amplitudes at one frequency: max − min.
pub fn amplitude_spread_db(gains_db: &[f64]) -> f64 {
    let max = gains_db.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    let min = gains_db.iter().cloned().fold(f64::INFINITY, f64::min);
    if gains_db.is_empty() {
        0.0
    } else {
        max - min
    }
}

/// Variance accounted for, % : (1 − var(measured − model)/var(measured))·100.
pub fn variance_accounted_for_pct(measured: &[f64], model: &[f64]) -> f64 {
    let var = |x: &mut dyn Iterator<Item = f64>| {
        let v: Vec<f64> = x.collect();
        let mean = v.iter().sum::<f64>() / v.len().max(1) as f64;
        v.iter().map(|a| (a - mean).powi(2)).sum::<f64>() / v.len().max(1) as f64
    };
    let vm = var(&mut measured.iter().cloned());
    let ve = var(&mut measured.iter().zip(model).map(|(a, b)| a - b));
    if vm == 0.0 {
        if ve == 0.0 {
            100.0
        } else {
            f64::NEG_INFINITY
        }
    } else {
        (1.0 - ve / vm) * 100.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn time(n: usize, dt: f64) -> Vec<f64> {
        (0..n).map(|k| k as f64 * dt).collect()
    }

    #[test]
    fn first_order_step_response_has_the_textbook_figures() {
        let tau = 0.02;
        let a = 0.05;
        let t = time(1001, 1e-3);
        let y: Vec<f64> = t.iter().map(|t| a * (1.0 - (-t / tau).exp())).collect();
        let m = step_metrics(&t, &y, a, 0.0);
        assert!(
            (m.rise_time_s.unwrap() - tau * 9.0_f64.ln()).abs() < 2e-5,
            "{m:?}"
        );
        assert!(
            (m.settling_time_s.unwrap() - tau * 20.0_f64.ln()).abs() < 1.1e-3,
            "{m:?}"
        );
        assert!(m.overshoot_ratio <= 1.0 && m.overshoot_ratio > 0.999);
        assert!(m.steady_state_error < 1e-12);
    }

    #[test]
    fn overshoot_and_negative_steps() {
        let t = time(2001, 1e-3);
        // 2nd-order underdamped: ζ = 0.3, ωn = 50 rad/s → peak 1 + exp(−πζ/√(1−ζ²))
        let (z, wn) = (0.3_f64, 50.0_f64);
        let wd = wn * (1.0 - z * z).sqrt();
        let resp = |t: f64| {
            1.0 - (-z * wn * t).exp() * ((wd * t).cos() + z / (1.0 - z * z).sqrt() * (wd * t).sin())
        };
        for a in [0.1, -0.1] {
            let y: Vec<f64> = t.iter().map(|&t| a * resp(t)).collect();
            let m = step_metrics(&t, &y, a, 0.0);
            let expected = 1.0 + (-std::f64::consts::PI * z / (1.0 - z * z).sqrt()).exp();
            assert!(
                (m.overshoot_ratio - expected).abs() < 1e-3,
                "{m:?} vs {expected}"
            );
            assert!(m.settling_time_s.unwrap() > 0.1 && m.settling_time_s.unwrap() < 0.3);
        }
    }

    #[test]
    fn a_response_that_never_rises_has_no_rise_time() {
        let t = time(100, 1e-3);
        let y = vec![0.0; 100];
        let m = step_metrics(&t, &y, 1.0, 0.0);
        assert_eq!(m.rise_time_s, None);
        assert_eq!(m.settling_time_s, None);
        assert_eq!(m.steady_state_error, 1.0);
    }

    fn chirp() -> LinearChirp {
        LinearChirp {
            amplitude: 50.0,
            start_frequency_hz: 1.0,
            end_frequency_hz: 10.0,
            duration_s: 10.0,
        }
    }

    #[test]
    fn sinusoid_of_known_gain_and_phase() {
        let c = chirp();
        let t = time(10_001, 1e-3);
        let r: Vec<f64> = t.iter().map(|&t| c.value(t)).collect();
        let y: Vec<f64> = t
            .iter()
            .map(|&t| 0.5 * 50.0 * (c.phase_rad(t) - 0.6).sin() + 3.0)
            .collect();
        let points = chirp_bode(&t, &r, &y, &c, &[1.0, 2.0, 5.0, 10.0]);
        // one point per asked frequency: an empty answer must not pass the loop below
        assert_eq!(
            points.iter().map(|p| p.freq_hz).collect::<Vec<_>>(),
            [1.0, 2.0, 5.0, 10.0]
        );
        for p in points {
            assert!((p.gain_db - 20.0 * 0.5_f64.log10()).abs() < 1e-6, "{p:?}");
            assert!((p.phase_deg + 0.6_f64.to_degrees()).abs() < 1e-6, "{p:?}");
        }
    }

    #[test]
    fn pure_delay_gives_unit_gain_and_linear_phase() {
        let c = chirp();
        let tau = 0.008;
        let t = time(10_001, 1e-3);
        let r: Vec<f64> = t.iter().map(|&t| c.value(t)).collect();
        let y: Vec<f64> = t.iter().map(|&t| c.value(t - tau)).collect();
        let points = chirp_bode(&t, &r, &y, &c, &[1.0, 2.0, 5.0, 10.0]);
        assert_eq!(
            points.iter().map(|p| p.freq_hz).collect::<Vec<_>>(),
            [1.0, 2.0, 5.0, 10.0]
        );
        for p in points {
            let expected = -360.0 * p.freq_hz * tau;
            assert!(p.gain_db.abs() < 0.05, "{p:?}");
            assert!(
                (p.phase_deg - expected).abs() < 1.0,
                "{p:?} expected {expected}"
            );
        }
    }

    #[test]
    fn rms_spread_and_vaf() {
        assert!((rms_error(&[0.0, 0.0], &[3.0, -3.0]) - 3.0).abs() < 1e-12);
        assert_eq!(amplitude_spread_db(&[-1.0, 0.5, 0.0]), 1.5);
        let m = [1.0, 2.0, 3.0, 4.0];
        assert_eq!(variance_accounted_for_pct(&m, &m), 100.0);
        assert!((variance_accounted_for_pct(&m, &[2.5; 4]) - 0.0).abs() < 1e-12);
    }
}
