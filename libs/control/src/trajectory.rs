//! Smooth set-point trajectories for the `mb_trajectory` position loop (beyond the paper).
//!
//! A change of the position set point starts a quintic (fifth-order polynomial) segment from the
//! trajectory's current position, velocity and acceleration to the new goal at rest. From rest it is
//! the minimum-jerk profile
//!
//! ```text
//! x(τ) = x₀ + h·(10τ³ − 15τ⁴ + 6τ⁵),   τ = t/T_traj,  h = goal − x₀
//! ```
//!
//! whose peaks are |ẋ| = 1.875·|h|/T, |ẍ| = 5.774·|h|/T², |x⃛| = 60·|h|/T³ and whose 10–90 % rise is
//! 0.506·T. The duration is the shortest that keeps all three below their limits, and never below
//! `min_duration_s`:
//!
//! ```text
//! T = max(T_min, 1.875·|h|/v_max, √(5.774·|h|/a_max), ∛(60·|h|/j_max))
//! ```
//!
//! The acceleration limit stands for the torque the actuator can give (V_r·(P_S − P_T) minus friction,
//! over the inertia); the jerk limit for the torque *rate*, which the valve flow into the compressed
//! hose and chamber volumes sets (ΔṖ = β·Q·(1/V_A + 1/V_B)); the velocity limit for the flow V_r·q̇.

use limbact_param_doc::ParamDoc;
use serde::{Deserialize, Serialize};

/// Limits that fix a segment's duration; SI.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ParamDoc)]
#[serde(deny_unknown_fields, default)]
pub struct TrajectoryLimits {
    /// shortest minimum-jerk segment
    #[param(unit = "s")]
    pub min_duration_s: f64,
    /// highest velocity of a segment
    #[param(unit = "rad/s")]
    pub max_velocity_rad_s: f64,
    /// highest acceleration of a segment
    #[param(unit = "rad/s²")]
    pub max_acceleration_rad_s2: f64,
    /// highest jerk of a segment
    #[param(unit = "rad/s³")]
    pub max_jerk_rad_s3: f64,
}

impl Default for TrajectoryLimits {
    fn default() -> Self {
        Self {
            min_duration_s: 0.040,
            max_velocity_rad_s: 6.0,
            max_acceleration_rad_s2: 250.0,
            max_jerk_rad_s3: 1.0e5,
        }
    }
}

impl TrajectoryLimits {
    /// Duration of a rest-to-rest segment of length `distance_rad`.
    pub fn duration_s(&self, distance_rad: f64) -> f64 {
        let h = distance_rad.abs();
        let by_velocity = 1.875 * h / self.max_velocity_rad_s;
        let by_acceleration = (5.773_502_691_896_258 * h / self.max_acceleration_rad_s2).sqrt();
        let by_jerk = (60.0 * h / self.max_jerk_rad_s3).cbrt();
        self.min_duration_s
            .max(by_velocity)
            .max(by_acceleration)
            .max(by_jerk)
    }
}

/// Position and its first three derivatives at one instant.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TrajectoryPoint {
    pub position_rad: f64,
    pub velocity_rad_s: f64,
    pub acceleration_rad_s2: f64,
    pub jerk_rad_s3: f64,
}

/// One quintic segment x(t) = Σ c_k·t^k on [0, T]; held at its end afterwards.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QuinticSegment {
    coefficients: [f64; 6],
    duration_s: f64,
}

impl QuinticSegment {
    /// From (x₀, v₀, a₀) to (goal, 0, 0) in `duration_s` (> 0).
    pub fn new(start: TrajectoryPoint, goal_rad: f64, duration_s: f64) -> Self {
        let t = duration_s;
        let (x0, v0, a0) = (
            start.position_rad,
            start.velocity_rad_s,
            start.acceleration_rad_s2,
        );
        let h = goal_rad - x0;
        let c3 = (20.0 * h - 12.0 * v0 * t - 3.0 * a0 * t * t) / (2.0 * t.powi(3));
        let c4 = (-30.0 * h + 16.0 * v0 * t + 3.0 * a0 * t * t) / (2.0 * t.powi(4));
        let c5 = (12.0 * h - 6.0 * v0 * t - a0 * t * t) / (2.0 * t.powi(5));
        Self {
            coefficients: [x0, v0, 0.5 * a0, c3, c4, c5],
            duration_s: t,
        }
    }

    pub fn duration_s(&self) -> f64 {
        self.duration_s
    }

    /// The point at time `t` after the segment start (clamped to [0, T]).
    pub fn at(&self, t: f64) -> TrajectoryPoint {
        let t = t.clamp(0.0, self.duration_s);
        let c = &self.coefficients;
        let mut p = TrajectoryPoint {
            position_rad: c[0] + t * (c[1] + t * (c[2] + t * (c[3] + t * (c[4] + t * c[5])))),
            velocity_rad_s: c[1]
                + t * (2.0 * c[2] + t * (3.0 * c[3] + t * (4.0 * c[4] + t * 5.0 * c[5]))),
            acceleration_rad_s2: 2.0 * c[2]
                + t * (6.0 * c[3] + t * (12.0 * c[4] + t * 20.0 * c[5])),
            jerk_rad_s3: 6.0 * c[3] + t * (24.0 * c[4] + t * 60.0 * c[5]),
        };
        if t >= self.duration_s {
            // exactly at rest on the goal once the segment is over
            p.velocity_rad_s = 0.0;
            p.acceleration_rad_s2 = 0.0;
            p.jerk_rad_s3 = 0.0;
        }
        p
    }
}

/// Re-plans a quintic segment whenever the set point changes, and samples it every period.
#[derive(Debug, Clone)]
pub struct SetpointTrajectory {
    limits: TrajectoryLimits,
    goal_rad: Option<f64>,
    segment: Option<QuinticSegment>,
    /// time since the current segment started, s
    elapsed_s: f64,
}

impl SetpointTrajectory {
    pub fn new(limits: TrajectoryLimits) -> Self {
        Self {
            limits,
            goal_rad: None,
            segment: None,
            elapsed_s: 0.0,
        }
    }

    pub fn set_limits(&mut self, limits: TrajectoryLimits) {
        self.limits = limits;
    }

    pub fn reset(&mut self) {
        self.goal_rad = None;
        self.segment = None;
        self.elapsed_s = 0.0;
    }

    /// The trajectory's point `age_s` after the current segment's start (≥ 0: the past is clamped).
    fn point_at_age(&self, age_s: f64) -> TrajectoryPoint {
        match (&self.segment, self.goal_rad) {
            (Some(s), _) => s.at(age_s),
            (None, Some(g)) => TrajectoryPoint {
                position_rad: g,
                ..TrajectoryPoint::default()
            },
            (None, None) => TrajectoryPoint::default(),
        }
    }

    /// Takes this period's set point and returns the trajectory's point now. The first call starts
    /// at rest on `start_rad` (the measured position); a set-point change re-plans from the
    /// trajectory's current position, velocity and acceleration.
    pub fn update(&mut self, setpoint_rad: f64, start_rad: f64, period_s: f64) -> TrajectoryPoint {
        if self.goal_rad.is_none() {
            self.goal_rad = Some(start_rad);
            self.segment = None;
            self.elapsed_s = 0.0;
        } else {
            self.elapsed_s += period_s;
        }
        if self.goal_rad != Some(setpoint_rad) {
            let here = self.point_at_age(self.elapsed_s);
            let duration = self
                .limits
                .duration_s(setpoint_rad - here.position_rad)
                .max(period_s);
            self.segment = Some(QuinticSegment::new(here, setpoint_rad, duration));
            self.goal_rad = Some(setpoint_rad);
            self.elapsed_s = 0.0;
        }
        self.point_at_age(self.elapsed_s)
    }
}

/// Zero-vibration (ZV) input shaper for one lightly damped mode: the trajectory is replaced by
/// `A₁·x(t) + A₂·x(t − t₂)` with `t₂ = 1/(2·f_d)`, `f_d = f·√(1 − ζ²)`, `K = exp(−ζπ/√(1 − ζ²))`,
/// `A₁ = 1/(1 + K)`, `A₂ = K/(1 + K)`. The shaped trajectory has no energy at the mode (here the first
/// hose mode, whose echo makes the actuator torque ring), at the cost of spreading the motion by t₂.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ParamDoc)]
#[serde(deny_unknown_fields, default)]
pub struct ShaperParams {
    /// frequency f of the mode the ZV shaper cancels; 0 switches the shaper off
    #[param(unit = "Hz")]
    pub frequency_hz: f64,
    /// damping ratio ζ of that mode (0 ≤ ζ < 1)
    #[param(min = 0.0, max = 1.0)]
    pub damping_ratio: f64,
}

impl Default for ShaperParams {
    fn default() -> Self {
        Self {
            frequency_hz: 48.0,
            damping_ratio: 0.05,
        }
    }
}

impl ShaperParams {
    /// (A₁, A₂, t₂ in s); (1, 0, 0) when off.
    pub fn impulses(&self) -> (f64, f64, f64) {
        if self.frequency_hz <= 0.0 {
            return (1.0, 0.0, 0.0);
        }
        let z = self.damping_ratio.clamp(0.0, 0.99);
        let root = (1.0 - z * z).sqrt();
        let k = (-z * std::f64::consts::PI / root).exp();
        (
            1.0 / (1.0 + k),
            k / (1.0 + k),
            0.5 / (self.frequency_hz * root),
        )
    }
}

/// The trajectory's recent past, one point per controller period, read with linear interpolation.
#[derive(Debug, Clone)]
pub struct TrajectoryHistory {
    points: std::collections::VecDeque<TrajectoryPoint>,
    capacity: usize,
}

impl TrajectoryHistory {
    /// Keeps enough points to look `span_s` back at `period_s`.
    pub fn new(span_s: f64, period_s: f64) -> Self {
        // no upper clamp: a record shorter than what is read back would silently hand out its
        // oldest point (the callers bound the span, e.g. `mb_trajectory::MAX_HISTORY_SPAN_S`)
        let capacity = ((span_s / period_s).ceil() as usize).max(1) + 2;
        Self {
            points: std::collections::VecDeque::with_capacity(capacity.min(1 << 16)),
            capacity,
        }
    }

    pub fn clear(&mut self) {
        self.points.clear();
    }

    pub fn push(&mut self, p: TrajectoryPoint) {
        if self.points.len() == self.capacity {
            self.points.pop_front();
        }
        self.points.push_back(p);
    }

    /// The point `age_s` ago (≥ 0); older than the record → the oldest point (the trajectory was at
    /// rest there before it started).
    pub fn at_age(&self, age_s: f64, period_s: f64) -> TrajectoryPoint {
        let n = self.points.len();
        if n == 0 {
            return TrajectoryPoint::default();
        }
        let k = (age_s.max(0.0) / period_s).min((n - 1) as f64);
        let i0 = k.floor() as usize;
        let f = k - i0 as f64;
        let a = self.points[n - 1 - i0];
        if f == 0.0 || i0 + 1 >= n {
            return a;
        }
        let b = self.points[n - 2 - i0];
        let mix = |x: f64, y: f64| x + f * (y - x);
        TrajectoryPoint {
            position_rad: mix(a.position_rad, b.position_rad),
            velocity_rad_s: mix(a.velocity_rad_s, b.velocity_rad_s),
            acceleration_rad_s2: mix(a.acceleration_rad_s2, b.acceleration_rad_s2),
            jerk_rad_s3: mix(a.jerk_rad_s3, b.jerk_rad_s3),
        }
    }

    /// `A₁·p(age) + A₂·p(age + t₂)`.
    pub fn shaped_at_age(
        &self,
        age_s: f64,
        shaper: (f64, f64, f64),
        period_s: f64,
    ) -> TrajectoryPoint {
        let (a1, a2, t2) = shaper;
        let p = self.at_age(age_s, period_s);
        if a2 == 0.0 {
            return p;
        }
        let q = self.at_age(age_s + t2, period_s);
        TrajectoryPoint {
            position_rad: a1 * p.position_rad + a2 * q.position_rad,
            velocity_rad_s: a1 * p.velocity_rad_s + a2 * q.velocity_rad_s,
            acceleration_rad_s2: a1 * p.acceleration_rad_s2 + a2 * q.acceleration_rad_s2,
            jerk_rad_s3: a1 * p.jerk_rad_s3 + a2 * q.jerk_rad_s3,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_rest_to_rest_segment_is_minimum_jerk() {
        let s = QuinticSegment::new(TrajectoryPoint::default(), 0.05, 0.03);
        let end = s.at(0.03);
        assert!((end.position_rad - 0.05).abs() < 1e-15);
        let mid = s.at(0.015);
        assert!((mid.position_rad - 0.025).abs() < 1e-12);
        assert!((mid.velocity_rad_s - 1.875 * 0.05 / 0.03).abs() < 1e-9);
        assert!((s.at(0.0).jerk_rad_s3 - 60.0 * 0.05 / 0.03_f64.powi(3)).abs() < 1e-6);
        // derivatives are consistent
        let h = 1e-7;
        let t = 0.011;
        let num = (s.at(t + h).velocity_rad_s - s.at(t - h).velocity_rad_s) / (2.0 * h);
        assert!((num - s.at(t).acceleration_rad_s2).abs() < 1e-4);
    }

    #[test]
    fn a_segment_started_while_moving_is_continuous() {
        let start = TrajectoryPoint {
            position_rad: 0.01,
            velocity_rad_s: 1.0,
            acceleration_rad_s2: -50.0,
            jerk_rad_s3: 0.0,
        };
        let s = QuinticSegment::new(start, -0.02, 0.04);
        let p = s.at(0.0);
        assert_eq!(
            (p.position_rad, p.velocity_rad_s, p.acceleration_rad_s2),
            (0.01, 1.0, -50.0)
        );
        let e = s.at(0.04);
        assert!((e.position_rad + 0.02).abs() < 1e-12);
    }

    #[test]
    fn the_zv_shaper_cancels_its_mode() {
        let sh = ShaperParams {
            frequency_hz: 50.0,
            damping_ratio: 0.0,
        };
        let (a1, a2, t2) = sh.impulses();
        assert!((a1 - 0.5).abs() < 1e-12 && (a2 - 0.5).abs() < 1e-12);
        assert!((t2 - 0.01).abs() < 1e-12);
        // |A₁ + A₂·e^{−jωt₂}| = 0 at the mode
        let w = 2.0 * std::f64::consts::PI * 50.0;
        let re = a1 + a2 * (w * t2).cos();
        let im = a2 * (w * t2).sin();
        assert!(re.hypot(im) < 1e-12);
        let off = ShaperParams {
            frequency_hz: 0.0,
            damping_ratio: 0.0,
        };
        assert_eq!(off.impulses(), (1.0, 0.0, 0.0));
    }

    #[test]
    fn the_history_interpolates_and_holds_its_oldest_point() {
        let mut h = TrajectoryHistory::new(0.005, 0.001);
        for k in 0..10 {
            h.push(TrajectoryPoint {
                position_rad: k as f64,
                ..TrajectoryPoint::default()
            });
        }
        assert_eq!(h.at_age(0.0, 0.001).position_rad, 9.0);
        assert!((h.at_age(0.0015, 0.001).position_rad - 7.5).abs() < 1e-9);
        // capacity 7: the oldest kept is 3
        assert_eq!(h.at_age(1.0, 0.001).position_rad, 3.0);
    }

    #[test]
    fn the_duration_respects_every_limit() {
        let l = TrajectoryLimits::default();
        for h in [0.01, 0.05, 0.2, 1.0] {
            let t = l.duration_s(h);
            assert!(t >= l.min_duration_s);
            assert!(1.875 * h / t <= l.max_velocity_rad_s * (1.0 + 1e-12));
            assert!(5.7735 * h / (t * t) <= l.max_acceleration_rad_s2 * (1.0 + 1e-4));
            assert!(60.0 * h / t.powi(3) <= l.max_jerk_rad_s3 * (1.0 + 1e-12));
        }
    }
}
