//! `position_controller`'s own code, shared by its `main.rs` and the container
//! (`limbact_container`), which hosts the same node: its parameters and its trajectory side
//! ([`follow`]: FollowJointTrajectory, `~/joint_trajectory`, `~/joint_commands`).

pub mod follow;

use limbact_control::PositionControllerParams;
use limbact_cores::controller::{position_gate_defaults, PositionInput};
use limbact_node::runner::MakeCompanion;
use limbact_node::spec::SpecError;
use limbact_ros::spec::{ParamSpec, ParamSpecSet};

/// The trajectory side's parameter names (JTC's where JTC has one; decision 0024).
pub mod params {
    pub const ACTION_MONITOR_RATE: &str = "action_monitor_rate";
    pub const STATE_PUBLISH_RATE: &str = "controller_state_rate";
    pub const ALLOW_NONZERO_END_VELOCITY: &str = "allow_nonzero_velocity_at_trajectory_end";
    pub const GOAL_TIME: &str = "constraints.goal_time";
    pub const STOPPED_VELOCITY: &str = "constraints.stopped_velocity_tolerance";
    /// `constraints.<joint>.trajectory` of JTC, with the joint's name without `joint_prefix`
    pub const PATH: &str = "constraints.load.trajectory";
    /// `constraints.<joint>.goal` of JTC, likewise
    pub const GOAL: &str = "constraints.load.goal";
    pub const POSITION_MAX: &str = "limits.position_max_rad";
    pub const VELOCITY_MAX: &str = "limits.velocity_max_rad_s";
    pub const REFERENCE_LEAD: &str = "trajectory_reference_lead_s";
}

fn trajectory_specs() -> Vec<ParamSpec> {
    use params as p;
    vec![
        ParamSpec::double(p::ACTION_MONITOR_RATE, 20.0)
            .unit("Hz")
            .range(0.1, 1000.0)
            .read_only()
            .describe("FollowJointTrajectory feedback rate (node time: simulation time in lockstep)"),
        ParamSpec::double(p::STATE_PUBLISH_RATE, 50.0)
            .unit("Hz")
            .range(0.0, 1000.0)
            .read_only()
            .describe("~/controller_state rate (node time); 0 = not published"),
        ParamSpec::double(p::REFERENCE_LEAD, 0.03)
            .unit("s")
            .range(0.0, 0.2)
            .read_only()
            .describe("the reference is the trajectory this far ahead of the period (the position loop's own lag; tolerances and feedback judge the trajectory at the period)"),
        ParamSpec::bool(p::ALLOW_NONZERO_END_VELOCITY, false)
            .live()
            .describe("accept trajectories whose last point has a non-zero velocity"),
        ParamSpec::double(p::GOAL_TIME, 1.0)
            .unit("s")
            .range(0.0, 3600.0)
            .live()
            .describe("how long after the trajectory's end the goal tolerance may still be reached (0 = no bound)"),
        ParamSpec::double(p::STOPPED_VELOCITY, 0.01)
            .unit("rad/s")
            .range(0.0, 100.0)
            .live()
            .describe("goal velocity tolerance: below it the joint counts as stopped (0 = not checked)"),
        ParamSpec::double(p::PATH, 0.0)
            .unit("rad")
            .range(0.0, 10.0)
            .live()
            .describe("path tolerance on the load joint's position while a trajectory runs (0 = not checked)"),
        ParamSpec::double(p::GOAL, 0.02)
            .unit("rad")
            .range(0.0, 10.0)
            .live()
            .describe("goal tolerance on the load joint's position at the trajectory's end (0 = not checked)"),
        ParamSpec::double(p::POSITION_MAX, 1.4)
            .unit("rad")
            .range(0.0, 10.0)
            .live()
            .describe("trajectory points beyond ±this are refused: the plant's end stops (actuator.half_stroke_rad)"),
        ParamSpec::double(p::VELOCITY_MAX, 10.0)
            .unit("rad/s")
            .range(0.0, 1000.0)
            .live()
            .describe("trajectories faster than this are refused: the plant's safety.velocity_limit_rad_s"),
    ]
}

/// The node's parameter spec (with its validation rules).
pub fn spec() -> Result<ParamSpecSet, SpecError> {
    let set = limbact_node::spec::controller_spec(
        &PositionControllerParams::default(),
        &position_gate_defaults(),
        "rad",
        |p: &PositionControllerParams| p.validate(),
    )?;
    Ok(trajectory_specs().into_iter().fold(set, |s, p| s.param(p)))
}

/// The trajectory side, for the runner (the process alone, or the container).
pub fn companion() -> MakeCompanion<PositionInput> {
    Box::new(follow::companion)
}
