//! The parameters of `plant_sim` (the simulated hydraulic elbow), shared by its `main.rs` and the
//! container (`limbact_container`), which hosts the same node.

use limbact_hydraulics::PlantParams;
use limbact_node::spec::{spec_for, FieldMeta, SpecError};
use limbact_node::time_mode_spec;
use limbact_ros::spec::{ParamSpec, ParamSpecSet, RuleError};
use limbact_safety::GuardParams;

/// The node's parameter spec (with its validation rules).
pub fn spec() -> Result<ParamSpecSet, SpecError> {
    let mut extra =
        limbact_node::spec::group_specs("safety", &GuardParams::default(), &FieldMeta::default())?;
    extra.push(ParamSpec::bool("autostart", true).read_only().describe("configure and activate (arm) at start and re-arm on ~/reset; false: wait for `ros2 lifecycle set … activate`"));
    let set = spec_for(
        &PlantParams::default(),
        vec![
            time_mode_spec(),
            limbact_node::realtime::thread_priority_spec(),
            ParamSpec::double("period_s", 1.0e-3).unit("s").range(1.0e-4, 0.1).read_only().describe("controller period T: one state sample per period"),
            ParamSpec::string("joint_prefix", "elbow_").read_only().describe("joint names in joint_states are <prefix>actuator and <prefix>load"),
            limbact_node::description::spec(),
            ParamSpec::double("lockstep_republish_s", 0.05)
                .unit("s")
                .range(0.001, 10.0)
                .live()
                .describe("lockstep: while waiting for the current period's command, re-publish the state this often"),
        ]
        .into_iter()
        .chain(extra)
        .collect(),
        |p: &PlantParams| p.validate(),
    )?;
    Ok(set.rule("safety limits consistent", |v| {
        v.deserialize_group::<GuardParams>("safety")?
            .validate()
            .map_err(RuleError::refused)
    }))
}
