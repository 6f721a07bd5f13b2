//! The segment between two knots, interpolated as JTC does: quintic when both ends give velocity
//! and acceleration, cubic (Hermite) when both give velocity, linear otherwise.

use crate::JointSample;

/// A point of a trajectory at an absolute time (ns); velocity and acceleration when given.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Knot {
    pub t_ns: i64,
    pub position_rad: f64,
    pub velocity_rad_s: Option<f64>,
    pub acceleration_rad_s2: Option<f64>,
}

impl Knot {
    pub fn state(&self) -> JointSample {
        JointSample {
            position_rad: self.position_rad,
            velocity_rad_s: self.velocity_rad_s.unwrap_or(0.0),
            acceleration_rad_s2: self.acceleration_rad_s2.unwrap_or(0.0),
        }
    }
}

/// The state at `t_ns` on the segment `a` → `b` (clamped to it). The segment's family is chosen
/// by its end point, as JTC chooses it by the points a trajectory gives (its first knot, the
/// state the trajectory starts from, always has a velocity and an acceleration).
pub fn sample_segment(a: &Knot, b: &Knot, t_ns: i64) -> JointSample {
    let big_t = (b.t_ns - a.t_ns) as f64 * 1e-9;
    let t = ((t_ns.clamp(a.t_ns, b.t_ns) - a.t_ns) as f64 * 1e-9).min(big_t);
    if big_t <= 0.0 {
        return b.state();
    }
    let (q0, q1) = (a.position_rad, b.position_rad);
    match (
        a.velocity_rad_s,
        b.velocity_rad_s,
        a.acceleration_rad_s2,
        b.acceleration_rad_s2,
    ) {
        (Some(v0), Some(v1), Some(a0), Some(a1)) => quintic(q0, v0, a0, q1, v1, a1, big_t, t),
        (Some(v0), Some(v1), _, _) => cubic(q0, v0, q1, v1, big_t, t),
        _ => {
            let v = (q1 - q0) / big_t;
            JointSample {
                position_rad: q0 + v * t,
                velocity_rad_s: v,
                acceleration_rad_s2: 0.0,
            }
        }
    }
}

fn poly(c: &[f64], t: f64) -> JointSample {
    // c[0] + c[1] t + c[2] t² + … and its first two derivatives
    let (mut q, mut v, mut a) = (0.0, 0.0, 0.0);
    for (i, &ci) in c.iter().enumerate().rev() {
        let fi = i as f64;
        q = q * t + ci;
        if i >= 1 {
            v = v * t + fi * ci;
        }
        if i >= 2 {
            a = a * t + fi * (fi - 1.0) * ci;
        }
    }
    JointSample {
        position_rad: q,
        velocity_rad_s: v,
        acceleration_rad_s2: a,
    }
}

fn cubic(q0: f64, v0: f64, q1: f64, v1: f64, big_t: f64, t: f64) -> JointSample {
    let t2 = big_t * big_t;
    let c2 = (3.0 * (q1 - q0) - (2.0 * v0 + v1) * big_t) / t2;
    let c3 = (2.0 * (q0 - q1) + (v0 + v1) * big_t) / (t2 * big_t);
    poly(&[q0, v0, c2, c3], t)
}

#[allow(clippy::too_many_arguments)]
fn quintic(
    q0: f64,
    v0: f64,
    a0: f64,
    q1: f64,
    v1: f64,
    a1: f64,
    big_t: f64,
    t: f64,
) -> JointSample {
    let t2 = big_t * big_t;
    let t3 = t2 * big_t;
    let t4 = t3 * big_t;
    let t5 = t4 * big_t;
    let h = q1 - q0;
    let c3 = (20.0 * h - (8.0 * v1 + 12.0 * v0) * big_t - (3.0 * a0 - a1) * t2) / (2.0 * t3);
    let c4 =
        (-30.0 * h + (14.0 * v1 + 16.0 * v0) * big_t + (3.0 * a0 - 2.0 * a1) * t2) / (2.0 * t4);
    let c5 = (12.0 * h - 6.0 * (v1 + v0) * big_t + (a1 - a0) * t2) / (2.0 * t5);
    poly(&[q0, v0, a0 / 2.0, c3, c4, c5], t)
}
