//! One joint's trajectory execution as ros2_control's joint_trajectory_controller (JTC) does it,
//! as plain Rust (no DDS): the node turns a `FollowJointTrajectory` goal or a `JointTrajectory`
//! message into a [`GoalSpec`], [`Executor::start`] checks it against the joint's limits and
//! [`Settings`] (refused with an error code and a reason), and [`Executor::sample`] gives each
//! period's desired state and the goal's outcome from the measured state (path tolerance while
//! the trajectory runs, goal tolerance and goal time at its end).
//!
//! Interpolation per segment, as JTC chooses it from what the points give: positions only →
//! linear; positions and velocities → cubic (Hermite); positions, velocities and accelerations →
//! quintic. A single quintic segment from rest to rest is the minimum-jerk move. Times are
//! nanoseconds of the node's clock (simulation time in lockstep), values SI (rad, rad/s, rad/s²).

mod spline;

pub use spline::{sample_segment, Knot};

/// `control_msgs/action/FollowJointTrajectory_Result` error codes.
pub mod codes {
    pub const SUCCESSFUL: i32 = 0;
    pub const INVALID_GOAL: i32 = -1;
    pub const INVALID_JOINTS: i32 = -2;
    pub const OLD_HEADER_TIMESTAMP: i32 = -3;
    pub const PATH_TOLERANCE_VIOLATED: i32 = -4;
    pub const GOAL_TOLERANCE_VIOLATED: i32 = -5;
}

const NS: f64 = 1e9;

/// Bounds on the error (desired − actual); 0 = not checked (JTC's convention for its parameters).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Tolerance {
    pub position_rad: f64,
    pub velocity_rad_s: f64,
    pub acceleration_rad_s2: f64,
}

/// A tolerance as a goal gives it (`control_msgs/JointTolerance`): per value 0 = the controller's
/// default, −1 = not checked, > 0 the bound.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ToleranceSpec {
    pub joint: String,
    pub position: f64,
    pub velocity: f64,
    pub acceleration: f64,
}

/// The controller's defaults (JTC's `constraints.*` parameters).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Constraints {
    /// `constraints.<joint>.trajectory`: the path tolerance on position
    pub path: Tolerance,
    /// `constraints.<joint>.goal` (position) and `constraints.stopped_velocity_tolerance`
    /// (velocity): the goal tolerance
    pub goal: Tolerance,
    /// `constraints.goal_time`: how long after the trajectory's end the goal tolerance may still
    /// be reached; 0 = wait for it without a bound
    pub goal_time_s: f64,
}

/// The joint's limits a goal is checked against.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limits {
    /// the end stops: ±this
    pub position_max_rad: f64,
    /// the safety layer's speed limit
    pub velocity_max_rad_s: f64,
}

/// What the executor is set up with.
#[derive(Debug, Clone, PartialEq)]
pub struct Settings {
    /// the one joint this controller drives (`<joint_prefix>load`)
    pub joint: String,
    pub limits: Limits,
    pub constraints: Constraints,
    /// JTC's `allow_nonzero_velocity_at_trajectory_end`
    pub allow_nonzero_velocity_at_trajectory_end: bool,
}

/// One point of a trajectory as received (arrays per joint, empty when not given).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PointSpec {
    pub positions: Vec<f64>,
    pub velocities: Vec<f64>,
    pub accelerations: Vec<f64>,
    pub time_from_start_ns: i64,
}

/// A trajectory goal as received (the message's fields, no DDS types).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct GoalSpec {
    pub joint_names: Vec<String>,
    /// `header.stamp` in ns; 0 = start now
    pub stamp_ns: i64,
    pub points: Vec<PointSpec>,
    pub path_tolerance: Vec<ToleranceSpec>,
    pub goal_tolerance: Vec<ToleranceSpec>,
    /// `goal_time_tolerance`; 0 = the controller's default
    pub goal_time_tolerance_ns: i64,
}

/// The joint's state (measured, or the desired state held).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct JointSample {
    pub position_rad: f64,
    pub velocity_rad_s: f64,
    pub acceleration_rad_s2: f64,
}

/// Why a goal was refused or ended: the result's error code and error string.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{reason} (error code {code})")]
pub struct Outcome {
    pub code: i32,
    pub reason: String,
}

impl Outcome {
    fn new(code: i32, reason: impl Into<String>) -> Self {
        Self {
            code,
            reason: reason.into(),
        }
    }
    fn invalid(reason: impl Into<String>) -> Self {
        Self::new(codes::INVALID_GOAL, reason)
    }
}

/// A checked trajectory: knots at absolute times, the first one the state it starts from.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    knots: Vec<Knot>,
    path: Tolerance,
    goal: Tolerance,
    goal_time_ns: i64,
}

impl Plan {
    pub fn end_ns(&self) -> i64 {
        self.knots.last().map_or(0, |k| k.t_ns)
    }
    pub fn start_ns(&self) -> i64 {
        self.knots.first().map_or(0, |k| k.t_ns)
    }
    /// The desired state at `t_ns` (the first knot before it, the last after it).
    pub fn sample(&self, t_ns: i64) -> JointSample {
        let first = self.knots[0];
        if t_ns <= first.t_ns {
            return first.state();
        }
        for w in self.knots.windows(2) {
            if t_ns <= w[1].t_ns {
                return sample_segment(&w[0], &w[1], t_ns);
            }
        }
        let last = self.knots[self.knots.len() - 1];
        JointSample {
            position_rad: last.position_rad,
            velocity_rad_s: 0.0,
            acceleration_rad_s2: 0.0,
        }
    }
    pub fn path_tolerance(&self) -> Tolerance {
        self.path
    }
    pub fn goal_tolerance(&self) -> Tolerance {
        self.goal
    }
}

fn finite(what: &str, v: f64) -> Result<f64, Outcome> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(Outcome::invalid(format!("{what} is not a number ({v})")))
    }
}

/// A goal's tolerance over the default: 0 keeps the default, −1 switches the check off.
fn merged(default: f64, given: f64, what: &str) -> Result<f64, Outcome> {
    let given = finite(what, given)?;
    if given == 0.0 {
        Ok(default)
    } else if given == -1.0 {
        Ok(0.0)
    } else if given > 0.0 {
        Ok(given)
    } else {
        Err(Outcome::invalid(format!(
            "{what} = {given}: a tolerance is > 0, 0 (the default) or -1 (not checked)"
        )))
    }
}

fn tolerance_of(
    default: Tolerance,
    specs: &[ToleranceSpec],
    joint: &str,
    kind: &str,
) -> Result<Tolerance, Outcome> {
    let mut t = default;
    for s in specs {
        if s.joint != joint {
            return Err(Outcome::invalid(format!(
                "{kind} tolerance for joint '{}', which this controller does not drive (it drives '{joint}')",
                s.joint
            )));
        }
        t = Tolerance {
            position_rad: merged(
                t.position_rad,
                s.position,
                &format!("{kind} tolerance position"),
            )?,
            velocity_rad_s: merged(
                t.velocity_rad_s,
                s.velocity,
                &format!("{kind} tolerance velocity"),
            )?,
            acceleration_rad_s2: merged(
                t.acceleration_rad_s2,
                s.acceleration,
                &format!("{kind} tolerance acceleration"),
            )?,
        };
    }
    Ok(t)
}

/// How many samples per segment the speed check looks at (besides the knots).
const SPEED_SAMPLES: i64 = 64;

/// Checks `goal` at `now_ns` from the state `from` (the desired state being held or followed, or
/// the measured state): the joint names, the points, the limits, the tolerances. A refused goal
/// gives its error code and reason.
pub fn plan(
    goal: &GoalSpec,
    settings: &Settings,
    now_ns: i64,
    from: JointSample,
) -> Result<Plan, Outcome> {
    let joint = settings.joint.as_str();
    if goal.joint_names.len() != 1 || goal.joint_names[0] != joint {
        return Err(Outcome::new(
            codes::INVALID_JOINTS,
            format!(
                "joint names {:?}: this controller drives exactly one joint, '{joint}'",
                goal.joint_names
            ),
        ));
    }
    if goal.points.is_empty() {
        return Err(Outcome::invalid("the trajectory has no points"));
    }
    let start_ns = if goal.stamp_ns == 0 {
        now_ns
    } else {
        goal.stamp_ns
    };
    let mut knots = vec![Knot {
        t_ns: now_ns,
        position_rad: from.position_rad,
        velocity_rad_s: Some(from.velocity_rad_s),
        acceleration_rad_s2: Some(from.acceleration_rad_s2),
    }];
    let mut previous_ns = i64::MIN;
    let n = goal.points.len();
    for (i, p) in goal.points.iter().enumerate() {
        let at = |what: &str| format!("point {i}: {what}");
        if p.positions.len() != 1 {
            return Err(Outcome::invalid(at(&format!(
                "{} positions for 1 joint",
                p.positions.len()
            ))));
        }
        for (what, len) in [
            ("velocities", p.velocities.len()),
            ("accelerations", p.accelerations.len()),
        ] {
            if len > 1 {
                return Err(Outcome::invalid(at(&format!(
                    "{len} {what} for 1 joint (empty or one)"
                ))));
            }
        }
        if !p.accelerations.is_empty() && p.velocities.is_empty() {
            return Err(Outcome::invalid(at("accelerations without velocities")));
        }
        if p.time_from_start_ns < 0 || p.time_from_start_ns <= previous_ns {
            return Err(Outcome::invalid(at(&format!(
                "time_from_start {:.6} s is not after the previous point's",
                p.time_from_start_ns as f64 / NS
            ))));
        }
        previous_ns = p.time_from_start_ns;
        let q = finite(&at("position"), p.positions[0])?;
        if q.abs() > settings.limits.position_max_rad {
            return Err(Outcome::invalid(at(&format!(
                "position {q:.4} rad is beyond the end stops ±{:.4} rad",
                settings.limits.position_max_rad
            ))));
        }
        let v = match p.velocities.first() {
            Some(&v) => Some(finite(&at("velocity"), v)?),
            None => None,
        };
        let a = match p.accelerations.first() {
            Some(&a) => Some(finite(&at("acceleration"), a)?),
            None => None,
        };
        if i == n - 1 && !settings.allow_nonzero_velocity_at_trajectory_end {
            if let Some(v) = v.filter(|v| *v != 0.0) {
                return Err(Outcome::invalid(format!(
                    "the last point's velocity is {v} rad/s, not 0 (allow_nonzero_velocity_at_trajectory_end is false)"
                )));
            }
        }
        let t_ns = start_ns.saturating_add(p.time_from_start_ns);
        if t_ns <= now_ns {
            // a point already passed is not followed (the last one is checked below)
            continue;
        }
        knots.push(Knot {
            t_ns,
            position_rad: q,
            velocity_rad_s: v,
            acceleration_rad_s2: a,
        });
    }
    if knots.len() == 1 {
        return Err(Outcome::new(
            codes::OLD_HEADER_TIMESTAMP,
            format!(
                "the trajectory ends at {:.6} s, before now ({:.6} s)",
                start_ns.saturating_add(previous_ns) as f64 / NS,
                now_ns as f64 / NS
            ),
        ));
    }
    // a trajectory that starts later holds its start state until then
    if start_ns > now_ns && knots[1].t_ns > start_ns {
        let mut hold = knots[0];
        hold.t_ns = start_ns;
        hold.velocity_rad_s = Some(0.0);
        hold.acceleration_rad_s2 = Some(0.0);
        knots[0].velocity_rad_s = Some(0.0);
        knots[0].acceleration_rad_s2 = Some(0.0);
        knots.insert(1, hold);
    }
    let vmax = settings.limits.velocity_max_rad_s;
    for w in knots.windows(2) {
        let dt = w[1].t_ns - w[0].t_ns;
        for k in 0..=SPEED_SAMPLES {
            let t = w[0].t_ns + dt * k / SPEED_SAMPLES;
            let s = sample_segment(&w[0], &w[1], t);
            if s.velocity_rad_s.abs() > vmax {
                return Err(Outcome::invalid(format!(
                    "the trajectory moves at {:.3} rad/s at {:.3} s, beyond the speed limit {vmax} rad/s",
                    s.velocity_rad_s.abs(),
                    (t - start_ns) as f64 / NS
                )));
            }
        }
    }
    let c = settings.constraints;
    let path = tolerance_of(c.path, &goal.path_tolerance, joint, "path")?;
    let goal_tol = tolerance_of(c.goal, &goal.goal_tolerance, joint, "goal")?;
    let goal_time_ns = if goal.goal_time_tolerance_ns == 0 {
        (c.goal_time_s * NS) as i64
    } else if goal.goal_time_tolerance_ns > 0 {
        goal.goal_time_tolerance_ns
    } else {
        return Err(Outcome::invalid("goal_time_tolerance is negative"));
    };
    Ok(Plan {
        knots,
        path,
        goal: goal_tol,
        goal_time_ns,
    })
}

/// The outcome of one period.
#[derive(Debug, Clone, PartialEq)]
pub enum Progress {
    /// the trajectory runs (or waits, past its end, for the goal tolerance)
    Running,
    Succeeded,
    /// a tolerance was violated: the result and the hold at the measured position
    Aborted(Outcome),
}

/// One period: desired, actual, error and what became of the goal.
#[derive(Debug, Clone, PartialEq)]
pub struct Sample {
    pub t_ns: i64,
    pub desired: JointSample,
    pub actual: JointSample,
    pub progress: Progress,
}

impl Sample {
    pub fn error(&self) -> JointSample {
        JointSample {
            position_rad: self.desired.position_rad - self.actual.position_rad,
            velocity_rad_s: self.desired.velocity_rad_s - self.actual.velocity_rad_s,
            acceleration_rad_s2: self.desired.acceleration_rad_s2 - self.actual.acceleration_rad_s2,
        }
    }
}

fn violated(t: Tolerance, e: JointSample) -> Option<String> {
    let checks = [
        ("position", t.position_rad, e.position_rad, "rad"),
        ("velocity", t.velocity_rad_s, e.velocity_rad_s, "rad/s"),
        (
            "acceleration",
            t.acceleration_rad_s2,
            e.acceleration_rad_s2,
            "rad/s²",
        ),
    ];
    checks.into_iter().find_map(|(what, bound, err, unit)| {
        (bound > 0.0 && err.abs() > bound)
            .then(|| format!("{what} error {err:.5} {unit} beyond {bound} {unit}"))
    })
}

/// What the joint follows: a plan, or a held state.
#[derive(Debug, Clone, PartialEq)]
enum Mode {
    Idle,
    Following(Plan),
    Holding(JointSample),
}

/// The trajectory side of the position controller: what it follows, and each period's reference.
#[derive(Debug, Clone, PartialEq)]
pub struct Executor {
    settings: Settings,
    mode: Mode,
    last_desired: Option<JointSample>,
}

impl Executor {
    pub fn new(settings: Settings) -> Self {
        Self {
            settings,
            mode: Mode::Idle,
            last_desired: None,
        }
    }
    pub fn settings(&self) -> &Settings {
        &self.settings
    }
    pub fn set_settings(&mut self, settings: Settings) {
        self.settings = settings;
    }
    /// Whether a trajectory (or a hold after one) gives the reference, rather than
    /// `position_reference`.
    pub fn owns_reference(&self) -> bool {
        !matches!(self.mode, Mode::Idle)
    }
    pub fn following(&self) -> bool {
        matches!(self.mode, Mode::Following(_))
    }
    pub fn plan(&self) -> Option<&Plan> {
        match &self.mode {
            Mode::Following(p) => Some(p),
            _ => None,
        }
    }

    /// Checks and starts `goal` (replacing what ran; the node ends the replaced goal), from the
    /// desired state if one is followed or held, else from `measured`.
    pub fn start(
        &mut self,
        goal: &GoalSpec,
        now_ns: i64,
        measured: JointSample,
    ) -> Result<(), Outcome> {
        let from = match &self.mode {
            Mode::Following(p) => p.sample(now_ns),
            Mode::Holding(h) => *h,
            Mode::Idle => measured,
        };
        let plan = plan(goal, &self.settings, now_ns, from)?;
        self.mode = Mode::Following(plan);
        Ok(())
    }

    /// Holds the measured position (cancel, an abort, an empty trajectory on the topic).
    pub fn hold(&mut self, measured: JointSample) {
        self.mode = Mode::Holding(JointSample {
            position_rad: measured.position_rad,
            velocity_rad_s: 0.0,
            acceleration_rad_s2: 0.0,
        });
    }

    /// Gives the reference back to `position_reference` (a reset, an e-stop, deactivation).
    pub fn release(&mut self) {
        self.mode = Mode::Idle;
    }

    /// The desired state of the last period (for `~/query_state` and the controller state).
    pub fn last_desired(&self) -> Option<JointSample> {
        self.last_desired
    }

    /// The desired state at `t_ns` without moving anything (`~/query_state`).
    pub fn query(&self, t_ns: i64) -> Option<JointSample> {
        match &self.mode {
            Mode::Following(p) => Some(p.sample(t_ns)),
            Mode::Holding(h) => Some(*h),
            Mode::Idle => None,
        }
    }

    /// One period at `t_ns` with the measured state: the reference to follow (None when the
    /// trajectory side does not own it) and the outcome. A goal that ends (reached or aborted)
    /// leaves the joint held: at the last point, or at the measured position after an abort.
    pub fn sample(&mut self, t_ns: i64, actual: JointSample) -> Option<Sample> {
        let (desired, progress) = match &self.mode {
            Mode::Idle => return None,
            Mode::Holding(h) => (*h, Progress::Running),
            Mode::Following(plan) => {
                let desired = plan.sample(t_ns);
                let s = Sample {
                    t_ns,
                    desired,
                    actual,
                    progress: Progress::Running,
                };
                let e = s.error();
                let end = plan.end_ns();
                let progress = if t_ns < end {
                    match violated(plan.path, e) {
                        Some(why) => Progress::Aborted(Outcome::new(
                            codes::PATH_TOLERANCE_VIOLATED,
                            format!(
                                "path tolerance violated at {:.3} s of the trajectory: {why}",
                                (t_ns - plan.start_ns()) as f64 / NS
                            ),
                        )),
                        None => Progress::Running,
                    }
                } else {
                    // at the end: the goal tolerance (velocity against the stopped tolerance)
                    let within = violated(plan.goal, e);
                    match within {
                        None => Progress::Succeeded,
                        Some(why) if plan.goal_time_ns > 0 && t_ns > end + plan.goal_time_ns => {
                            Progress::Aborted(Outcome::new(
                                codes::GOAL_TOLERANCE_VIOLATED,
                                format!(
                                    "goal tolerance not reached {:.3} s after the trajectory's end: {why}",
                                    plan.goal_time_ns as f64 / NS
                                ),
                            ))
                        }
                        Some(_) => Progress::Running,
                    }
                };
                (desired, progress)
            }
        };
        let sample = Sample {
            t_ns,
            desired,
            actual,
            progress,
        };
        match &sample.progress {
            Progress::Succeeded => {
                self.mode = Mode::Holding(JointSample {
                    position_rad: desired.position_rad,
                    velocity_rad_s: 0.0,
                    acceleration_rad_s2: 0.0,
                })
            }
            Progress::Aborted(_) => self.hold(actual),
            Progress::Running => {}
        }
        self.last_desired = Some(desired);
        Some(sample)
    }
}

#[cfg(test)]
mod tests;
