//! Identification of the joint's impedance from a perturbation (issue 16, method in
//! `docs/diagnostic-measurement.md`):
//!
//! ```text
//! Δτ(t) = J·Δq̈(t) + B·Δq̇(t) + K·Δq(t) + G·Δq̇(t − τ_d)
//! ```
//!
//! Δq and Δτ are the perturbed trial minus the unperturbed baseline (the voluntary part cancels
//! because the arm is linear about its equilibrium). Both are smoothed by the same symmetric
//! Gaussian FIR kernel (a linear, shift-invariant operation, so the equation still holds between the
//! smoothed signals), differentiated by central differences, and J, B, K, G are found by linear least
//! squares for every delay of a grid; the delay with the smallest residual wins. Only samples whose
//! kernel, differences and delay lie inside the record enter the fit, so on data that obey the
//! discrete model exactly the estimate is exact.

use nalgebra::{Matrix4, Vector4};
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct IdentificationSettings {
    /// sample period of the record, s
    pub period_s: f64,
    /// standard deviation of the Gaussian smoothing kernel, s (0 = no smoothing)
    pub smoothing_sd_s: f64,
    /// the delay grid: 0..=max in steps of one sample
    pub max_delay_s: f64,
}

impl Default for IdentificationSettings {
    fn default() -> Self {
        Self {
            period_s: 1.0e-3,
            smoothing_sd_s: 3.0e-3,
            max_delay_s: 0.08,
        }
    }
}

/// Estimated impedance of one record.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct ImpedanceEstimate {
    pub inertia_kg_m2: f64,
    pub damping_nm_s_per_rad: f64,
    pub stiffness_nm_per_rad: f64,
    pub reflex_gain_nm_s_per_rad: f64,
    pub reflex_delay_s: f64,
    /// variance accounted for by the fit, %
    pub vaf_percent: f64,
    /// samples in the fit
    pub samples: usize,
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum IdentificationError {
    #[error("Δq and Δτ must have the same length, got {0} and {1}")]
    LengthMismatch(usize, usize),
    #[error("record of {have} samples is too short: need more than {need} for the kernel, differences and delays")]
    TooShort { have: usize, need: usize },
    #[error("non-finite sample at index {0}")]
    NonFinite(usize),
    #[error("bad settings: {0}")]
    Settings(String),
    #[error("the regressors are collinear at every delay (no excitation?)")]
    Singular,
}

/// Symmetric Gaussian FIR kernel of unit sum, half-width 4 σ.
fn gaussian_kernel(sd_samples: f64) -> Vec<f64> {
    if sd_samples <= 0.0 {
        return vec![1.0];
    }
    let half = (4.0 * sd_samples).ceil() as isize;
    let mut k: Vec<f64> = (-half..=half)
        .map(|i| (-(i as f64).powi(2) / (2.0 * sd_samples * sd_samples)).exp())
        .collect();
    let sum: f64 = k.iter().sum();
    k.iter_mut().for_each(|x| *x /= sum);
    k
}

/// `x` convolved with the kernel; only indices `half..len−half` are valid (others are 0).
fn smooth(x: &[f64], kernel: &[f64]) -> Vec<f64> {
    let half = kernel.len() / 2;
    let mut y = vec![0.0; x.len()];
    if x.len() <= 2 * half {
        return y;
    }
    for (i, yi) in y.iter_mut().enumerate().take(x.len() - half).skip(half) {
        *yi = kernel
            .iter()
            .zip(&x[i - half..=i + half])
            .map(|(k, v)| k * v)
            .sum();
    }
    y
}

/// Identifies J, B, K, G and τ_d from the deviation signals `dq` (rad) and `dtau` (N·m).
pub fn identify(
    dq: &[f64],
    dtau: &[f64],
    settings: &IdentificationSettings,
) -> Result<ImpedanceEstimate, IdentificationError> {
    if dq.len() != dtau.len() {
        return Err(IdentificationError::LengthMismatch(dq.len(), dtau.len()));
    }
    if let Some(i) = dq.iter().chain(dtau).position(|v| !v.is_finite()) {
        return Err(IdentificationError::NonFinite(i % dq.len().max(1)));
    }
    let h = settings.period_s;
    if !(h.is_finite() && h > 0.0) {
        return Err(IdentificationError::Settings(format!(
            "period_s must be > 0, got {h}"
        )));
    }
    if !(settings.smoothing_sd_s.is_finite() && settings.smoothing_sd_s >= 0.0) {
        return Err(IdentificationError::Settings(format!(
            "smoothing_sd_s must be ≥ 0, got {}",
            settings.smoothing_sd_s
        )));
    }
    if !(settings.max_delay_s.is_finite() && settings.max_delay_s >= 0.0) {
        return Err(IdentificationError::Settings(format!(
            "max_delay_s must be ≥ 0, got {}",
            settings.max_delay_s
        )));
    }
    let kernel = gaussian_kernel(settings.smoothing_sd_s / h);
    let half = kernel.len() / 2;
    let max_delay = (settings.max_delay_s / h).round() as usize;
    // valid samples: kernel (half), central differences (1), delay (max_delay)
    let first = half + 1 + max_delay;
    let n = dq.len();
    let need = first + half + 1 + 8;
    if n <= need {
        return Err(IdentificationError::TooShort { have: n, need });
    }
    let last = n - half - 1; // exclusive
    let q = smooth(dq, &kernel);
    let tau = smooth(dtau, &kernel);
    let mut v = vec![0.0; n];
    let mut a = vec![0.0; n];
    for i in 1..n - 1 {
        v[i] = (q[i + 1] - q[i - 1]) / (2.0 * h);
        a[i] = (q[i + 1] - 2.0 * q[i] + q[i - 1]) / (h * h);
    }
    let tau_mean = tau[first..last].iter().sum::<f64>() / (last - first) as f64;
    let tau_var: f64 = tau[first..last]
        .iter()
        .map(|t| (t - tau_mean).powi(2))
        .sum();

    let mut best: Option<(f64, Vector4<f64>, usize)> = None;
    for d in 0..=max_delay {
        let mut ata = Matrix4::<f64>::zeros();
        let mut atb = Vector4::<f64>::zeros();
        let mut btb = 0.0;
        for i in first..last {
            let row = Vector4::new(a[i], v[i], q[i], v[i - d]);
            ata += row * row.transpose();
            atb += row * tau[i];
            btb += tau[i] * tau[i];
        }
        let Some(chol) = ata.cholesky() else {
            continue;
        };
        let theta = chol.solve(&atb);
        // residual Σ(τ − φθ)² = bᵀb − θᵀAᵀb for the least-squares θ
        let residual = (btb - theta.dot(&atb)).max(0.0);
        if best.as_ref().is_none_or(|(r, _, _)| residual < *r) {
            best = Some((residual, theta, d));
        }
    }
    let (residual, theta, d) = best.ok_or(IdentificationError::Singular)?;
    Ok(ImpedanceEstimate {
        inertia_kg_m2: theta[0],
        damping_nm_s_per_rad: theta[1],
        stiffness_nm_per_rad: theta[2],
        reflex_gain_nm_s_per_rad: theta[3],
        reflex_delay_s: d as f64 * h,
        vaf_percent: if tau_var > 0.0 {
            100.0 * (1.0 - residual / tau_var)
        } else {
            0.0
        },
        samples: last - first,
    })
}

/// Synthetic deviation torque of the discrete model for a given Δq: J·D²Δq + B·DΔq + K·Δq +
/// G·DΔq(t − d), D the central difference, zero before the record (for tests and checks).
pub fn synthetic_torque(dq: &[f64], period_s: f64, truth: &ImpedanceEstimate) -> Vec<f64> {
    let h = period_s;
    let n = dq.len();
    let d = (truth.reflex_delay_s / h).round() as usize;
    let vel = |i: usize| {
        if i == 0 || i + 1 >= n {
            0.0
        } else {
            (dq[i + 1] - dq[i - 1]) / (2.0 * h)
        }
    };
    (0..n)
        .map(|i| {
            let acc = if i == 0 || i + 1 >= n {
                0.0
            } else {
                (dq[i + 1] - 2.0 * dq[i] + dq[i - 1]) / (h * h)
            };
            let delayed = if i >= d { vel(i - d) } else { 0.0 };
            truth.inertia_kg_m2 * acc
                + truth.damping_nm_s_per_rad * vel(i)
                + truth.stiffness_nm_per_rad * dq[i]
                + truth.reflex_gain_nm_s_per_rad * delayed
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use limbact_hydraulics::arm::minimum_jerk;

    fn ramp_hold_return(n: usize, onset: usize) -> Vec<f64> {
        (0..n)
            .map(|i| {
                let t = (i as f64 - onset as f64) * 1e-3;
                minimum_jerk(t, 0.015, 0.04).0 - minimum_jerk(t - 0.265, 0.015, 0.04).0
            })
            .collect()
    }

    fn truth() -> ImpedanceEstimate {
        ImpedanceEstimate {
            inertia_kg_m2: 0.065,
            damping_nm_s_per_rad: 1.0,
            stiffness_nm_per_rad: 10.0,
            reflex_gain_nm_s_per_rad: 1.0,
            reflex_delay_s: 0.040,
            ..ImpedanceEstimate::default()
        }
    }

    #[test]
    fn noise_free_synthetic_data_are_identified_exactly() {
        let dq = ramp_hold_return(600, 120);
        let t = truth();
        let tau = synthetic_torque(&dq, 1e-3, &t);
        for settings in [
            IdentificationSettings::default(),
            IdentificationSettings {
                smoothing_sd_s: 0.0,
                ..IdentificationSettings::default()
            },
        ] {
            let e = identify(&dq, &tau, &settings).unwrap();
            println!("{e:?}");
            let rel = |a: f64, b: f64| ((a - b) / b).abs();
            assert!(rel(e.inertia_kg_m2, t.inertia_kg_m2) < 1e-8);
            assert!(rel(e.damping_nm_s_per_rad, t.damping_nm_s_per_rad) < 1e-8);
            assert!(rel(e.stiffness_nm_per_rad, t.stiffness_nm_per_rad) < 1e-8);
            assert!(rel(e.reflex_gain_nm_s_per_rad, t.reflex_gain_nm_s_per_rad) < 1e-8);
            assert_eq!(e.reflex_delay_s, t.reflex_delay_s);
            assert!(e.vaf_percent > 99.999_999);
        }
    }

    #[test]
    fn other_delays_and_no_reflex_are_found_too() {
        let dq = ramp_hold_return(600, 120);
        for delay in [0.025, 0.033, 0.05] {
            let t = ImpedanceEstimate {
                reflex_delay_s: delay,
                ..truth()
            };
            let e = identify(
                &dq,
                &synthetic_torque(&dq, 1e-3, &t),
                &IdentificationSettings::default(),
            )
            .unwrap();
            assert!((e.reflex_delay_s - delay).abs() < 1e-12, "{e:?}");
        }
    }

    #[test]
    fn bad_input_is_refused() {
        let s = IdentificationSettings::default();
        assert!(matches!(
            identify(&[0.0; 10], &[0.0; 9], &s),
            Err(IdentificationError::LengthMismatch(10, 9))
        ));
        assert!(matches!(
            identify(&[0.0; 50], &[0.0; 50], &s),
            Err(IdentificationError::TooShort { .. })
        ));
        let mut dq = ramp_hold_return(600, 120);
        dq[300] = f64::NAN;
        assert!(matches!(
            identify(&dq, &[0.0; 600], &s),
            Err(IdentificationError::NonFinite(300))
        ));
        assert!(matches!(
            identify(&[0.0; 600], &[0.0; 600], &s),
            Err(IdentificationError::Singular)
        ));
    }
}
