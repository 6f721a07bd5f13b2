//! The physics bound on the position step rise (issue 23): the fastest 10–90 % rise the plant allows
//! with its valve and supply limits, measured open loop by bang-bang control.
//!
//! The valve is driven full on (+u_max) from the step instant, then full reverse (−u_max) from a
//! switch time until the joint stops, then closed. The switch time is searched (bisection on a
//! 0.1 ms grid) for the latest switch whose peak q_load does not exceed the step: the response that
//! reaches the step as fast as the plant can while stopping there. Its 10–90 % rise is the bound
//! (time-optimal control of a plant with a bounded input is bang-bang; a controller also has to
//! land without overshoot and without knowing the plant exactly, so it cannot quite reach it).
//! Rigid mechanics, free load (the MB and MBFF position experiments).

use crate::closed_loop::LoopError;
use limbact_hydraulics::{LoadCondition, Mechanics, Plant, PlantParams};
use serde::{Deserialize, Serialize};

/// Resolution of the switch time and of the recorded trajectory, s.
pub const BOUND_RESOLUTION_S: f64 = 1.0e-4;
/// Longest open-loop record, s.
const BOUND_RECORD_S: f64 = 0.3;

/// The bang-bang response of one step size.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BangBangBound {
    pub amplitude_rad: f64,
    /// switch from +u_max to −u_max, s after the step instant
    pub switch_s: f64,
    /// 10–90 % rise of q_load, s (None if the response never reached 90 %)
    pub rise_time_s: Option<f64>,
    /// peak q_load / step
    pub peak_ratio: f64,
}

struct Response {
    peak_rad: f64,
    t10_s: Option<f64>,
    t90_s: Option<f64>,
}

fn respond(p: &PlantParams, amplitude_rad: f64, switch_s: f64) -> Result<Response, LoopError> {
    let mut plant = Plant::new(p.clone())?;
    let u_max = p.valve.u_max_v;
    let dir = amplitude_rad.signum();
    let h = amplitude_rad.abs();
    let steps = (BOUND_RECORD_S / BOUND_RESOLUTION_S).round() as u64;
    let switch_k = (switch_s / BOUND_RESOLUTION_S).round() as u64;
    let (mut peak, mut t10, mut t90) = (0.0f64, None, None);
    let (mut moving, mut stopped) = (false, false);
    for k in 0..steps {
        let u = if stopped {
            0.0
        } else if k < switch_k {
            dir * u_max
        } else {
            -dir * u_max
        };
        plant.advance(u, BOUND_RESOLUTION_S)?;
        let o = plant.outputs();
        let q = dir * o.q_load_rad;
        let t = (k + 1) as f64 * BOUND_RESOLUTION_S;
        peak = peak.max(q);
        if t10.is_none() && q >= 0.1 * h {
            t10 = Some(t);
        }
        if t90.is_none() && q >= 0.9 * h {
            t90 = Some(t);
        }
        // the reverse flow reaches the chamber a hose delay after the switch: the joint is
        // stopped once it has moved and its velocity returns to zero
        moving |= dir * o.qd_load_rad_s > 0.0;
        if k >= switch_k && moving && dir * o.qd_load_rad_s <= 0.0 {
            stopped = true;
        }
        if q > h {
            break; // overshot: this switch is too late, the peak is all the search needs
        }
    }
    Ok(Response {
        peak_rad: peak,
        t10_s: t10,
        t90_s: t90,
    })
}

/// The bang-bang bound of a step of `amplitude_rad` on `plant` (rigid, free load).
pub fn bang_bang_bound(
    plant: &PlantParams,
    amplitude_rad: f64,
) -> Result<BangBangBound, LoopError> {
    if !(amplitude_rad.is_finite() && amplitude_rad != 0.0) {
        return Err(LoopError::Setup(format!(
            "bang-bang bound: the step must be finite and non-zero, got {amplitude_rad}"
        )));
    }
    let mut p = plant.clone();
    p.mechanics = Mechanics::Rigid;
    p.load = LoadCondition::Free;
    p.sensors.noise_enabled = false;
    let h = amplitude_rad.abs();
    // the latest switch (in grid steps) whose peak stays ≤ the step
    let (mut lo, mut hi) = (0u64, (BOUND_RECORD_S / BOUND_RESOLUTION_S) as u64);
    while hi - lo > 1 {
        let mid = (lo + hi) / 2;
        let r = respond(&p, amplitude_rad, mid as f64 * BOUND_RESOLUTION_S)?;
        if r.peak_rad <= h {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let switch_s = lo as f64 * BOUND_RESOLUTION_S;
    let r = respond(&p, amplitude_rad, switch_s)?;
    Ok(BangBangBound {
        amplitude_rad,
        switch_s,
        rise_time_s: match (r.t10_s, r.t90_s) {
            (Some(a), Some(b)) => Some(b - a),
            _ => None,
        },
        peak_ratio: r.peak_rad / h,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_bound_lands_on_the_step_and_grows_with_it() {
        let p = PlantParams::default();
        let small = bang_bang_bound(&p, 0.01).unwrap();
        let large = bang_bang_bound(&p, 0.1).unwrap();
        for b in [small, large] {
            assert!(b.peak_ratio <= 1.0 && b.peak_ratio > 0.95, "{b:?}");
            assert!(b.rise_time_s.is_some(), "{b:?}");
        }
        assert!(large.rise_time_s > small.rise_time_s, "{small:?} {large:?}");
        assert!(bang_bang_bound(&p, 0.0).is_err());
    }
}
