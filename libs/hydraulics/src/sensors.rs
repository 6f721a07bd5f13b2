//! Sensors: 16-bit encoders on q_act and q_load, chamber pressure sensors at 0.01 bar, optional
//! seeded Gaussian noise. The SEHA torque is measured as k·(q_act − q_load) from the two encoders
//! (eq. 16).

use crate::outputs::PlantOutputs;
use crate::params::{Mechanics, SensorParams};
use std::f64::consts::PI;

/// One sample of what the sensors report.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Measurement {
    pub time_s: f64,
    pub q_act_rad: f64,
    pub q_load_rad: f64,
    /// backward difference of the encoder readings since the previous sample
    pub qd_act_rad_s: f64,
    pub qd_load_rad_s: f64,
    pub chamber_pressure_a_pa: f64,
    pub chamber_pressure_b_pa: f64,
    pub supply_pressure_pa: f64,
    /// k·(q_act − q_load) from the encoders (eq. 16); 0 for rigid mechanics
    pub torque_spring_nm: f64,
}

/// SplitMix64: small, seedable and the same on every machine.
#[derive(Debug, Clone)]
pub struct SplitMix64(u64);

impl SplitMix64 {
    pub fn new(seed: u64) -> Self {
        Self(seed)
    }
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// uniform in (0, 1]
    pub fn next_unit(&mut self) -> f64 {
        ((self.next_u64() >> 11) as f64 + 1.0) / (1u64 << 53) as f64
    }
    /// standard normal (Box–Muller)
    pub fn next_gaussian(&mut self) -> f64 {
        let u1 = self.next_unit();
        let u2 = self.next_unit();
        (-2.0 * u1.ln()).sqrt() * (2.0 * PI * u2).cos()
    }
}

#[derive(Debug, Clone)]
pub struct Sensors {
    params: SensorParams,
    spring_stiffness_nm_per_rad: f64,
    mechanics: Mechanics,
    rng: SplitMix64,
    previous: Option<(f64, f64, f64)>,
}

/// Rounds to the nearest multiple of `resolution` (no quantisation when it is 0).
pub fn quantise(value: f64, resolution: f64) -> f64 {
    if resolution > 0.0 {
        (value / resolution).round() * resolution
    } else {
        value
    }
}

impl Sensors {
    pub fn new(
        params: &SensorParams,
        spring_stiffness_nm_per_rad: f64,
        mechanics: Mechanics,
    ) -> Self {
        Self {
            params: params.clone(),
            spring_stiffness_nm_per_rad,
            mechanics,
            rng: SplitMix64::new(params.noise_seed),
            previous: None,
        }
    }

    pub fn reset(&mut self) {
        self.rng = SplitMix64::new(self.params.noise_seed);
        self.previous = None;
    }

    pub fn encoder_resolution_rad(&self) -> f64 {
        2.0 * PI / self.params.encoder_counts_per_rev as f64
    }

    fn noise(&mut self, sd: f64) -> f64 {
        if self.params.noise_enabled && sd > 0.0 {
            sd * self.rng.next_gaussian()
        } else {
            0.0
        }
    }

    pub fn measure(&mut self, truth: &PlantOutputs) -> Measurement {
        let enc = self.encoder_resolution_rad();
        let n_qa = self.noise(self.params.encoder_noise_sd_rad);
        let n_ql = self.noise(self.params.encoder_noise_sd_rad);
        let n_pa = self.noise(self.params.pressure_noise_sd_pa);
        let n_pb = self.noise(self.params.pressure_noise_sd_pa);
        let q_act = quantise(truth.q_act_rad + n_qa, enc);
        let q_load = quantise(truth.q_load_rad + n_ql, enc);
        let res_p = self.params.pressure_resolution_pa;
        let (qd_act, qd_load) = match self.previous {
            Some((t, qa, ql)) if truth.time_s > t => (
                (q_act - qa) / (truth.time_s - t),
                (q_load - ql) / (truth.time_s - t),
            ),
            _ => (0.0, 0.0),
        };
        self.previous = Some((truth.time_s, q_act, q_load));
        Measurement {
            time_s: truth.time_s,
            q_act_rad: q_act,
            q_load_rad: q_load,
            qd_act_rad_s: qd_act,
            qd_load_rad_s: qd_load,
            chamber_pressure_a_pa: quantise(truth.chamber_pressure_a_pa + n_pa, res_p),
            chamber_pressure_b_pa: quantise(truth.chamber_pressure_b_pa + n_pb, res_p),
            supply_pressure_pa: truth.supply_pressure_pa,
            torque_spring_nm: match self.mechanics {
                Mechanics::Seha => self.spring_stiffness_nm_per_rad * (q_act - q_load), // eq. 16
                Mechanics::Rigid => 0.0,
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantisation_rounds_to_nearest() {
        assert_eq!(quantise(1499.0, 1000.0), 1000.0);
        assert_eq!(quantise(1501.0, 1000.0), 2000.0);
        assert_eq!(quantise(-1501.0, 1000.0), -2000.0);
        assert_eq!(quantise(0.123, 0.0), 0.123);
    }

    #[test]
    fn noise_is_seeded_and_standard() {
        let mut a = SplitMix64::new(7);
        let mut b = SplitMix64::new(7);
        let xs: Vec<f64> = (0..20000).map(|_| a.next_gaussian()).collect();
        let ys: Vec<f64> = (0..20000).map(|_| b.next_gaussian()).collect();
        assert_eq!(xs, ys);
        let mean = xs.iter().sum::<f64>() / xs.len() as f64;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / xs.len() as f64;
        assert!(
            mean.abs() < 0.03 && (var - 1.0).abs() < 0.05,
            "{mean} {var}"
        );
    }
}
