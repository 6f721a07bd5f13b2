//! The shipped URDF (`description/limbact_description/urdf/elbow.urdf`) is what
//! `limbact_description` makes from `params/plant_sim.yaml`, an independent parser (urdf-rs) reads
//! it, and its joint names, limits and inertias are the plant's: the names the plant publishes in
//! `joint_states`, its end stops, V_r·(P_S − P_T), the safety layer's velocity limit, J_act and
//! J_load. Regenerate the file with
//! `LIMBACT_UPDATE_DOCS=1 cargo test -p limbact_tests --test description`.

use std::path::{Path, PathBuf};

use limbact_hydraulics::PlantParams;
use limbact_node::convert::JointNames;
use limbact_safety::GuardParams;

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// The plant's parameters and `safety.*` group as params/plant_sim.yaml gives them.
fn shipped_params() -> (PlantParams, GuardParams) {
    let file = limbact_params::ParamsFile::load(repo().join("params/plant_sim.yaml"))
        .expect("params/plant_sim.yaml reads");
    let mut section = limbact_params::merged_for_node(std::slice::from_ref(&file), "/plant_sim");
    let safety = section
        .remove("safety")
        .unwrap_or(serde_norway::Value::Null);
    // the node's own parameters (not the plant model's) are not fields of PlantParams
    for key in [
        "time_mode",
        "thread_priority",
        "period_s",
        "joint_prefix",
        "autostart",
        "lockstep_republish_s",
    ] {
        section.remove(key);
    }
    let plant: PlantParams =
        limbact_params::deserialize_mapping(section).expect("plant_sim section is PlantParams");
    let guard: GuardParams = if safety.is_null() {
        GuardParams::default()
    } else {
        serde_norway::from_value(safety).expect("safety group is GuardParams")
    };
    (plant, guard)
}

fn shipped_urdf_path() -> PathBuf {
    repo().join("description/limbact_description/urdf/elbow.urdf")
}

#[test]
fn the_shipped_urdf_is_the_one_made_from_the_plant_parameters() {
    let (plant, guard) = shipped_params();
    let made = limbact_description::elbow_urdf(&plant, &guard, "elbow_").expect("a description");
    let path = shipped_urdf_path();
    let shipped = std::fs::read_to_string(&path).unwrap_or_default();
    if shipped == made {
        return;
    }
    if std::env::var_os("LIMBACT_UPDATE_DOCS").is_some() {
        std::fs::write(&path, &made).expect("write the URDF");
        return;
    }
    panic!(
        "{} is not what params/plant_sim.yaml gives; regenerate with \
         LIMBACT_UPDATE_DOCS=1 cargo test -p limbact_tests --test description",
        path.display()
    );
}

#[test]
fn an_independent_parser_reads_the_plant_figures_from_the_urdf() {
    let (plant, guard) = shipped_params();
    let robot = urdf_rs::read_file(shipped_urdf_path()).expect("urdf-rs parses the shipped URDF");
    let names = JointNames::with_prefix("elbow_");
    let joint_names: Vec<&str> = robot.joints.iter().map(|j| j.name.as_str()).collect();
    assert_eq!(joint_names, [names.0[0].as_str(), names.0[1].as_str()]);
    let effort = plant.actuator.displacement_m3_per_rad
        * (plant.supply_pressure_pa - plant.tank_pressure_pa);
    for j in &robot.joints {
        assert!(
            matches!(j.joint_type, urdf_rs::JointType::Revolute),
            "{}",
            j.name
        );
        assert_eq!(j.parent.link, "elbow_upper_arm");
        assert_eq!(j.limit.lower, -plant.actuator.half_stroke_rad, "{}", j.name);
        assert_eq!(j.limit.upper, plant.actuator.half_stroke_rad, "{}", j.name);
        assert!(
            (j.limit.effort - effort).abs() < 1e-9,
            "{}: {}",
            j.name,
            j.limit.effort
        );
        assert_eq!(j.limit.velocity, guard.velocity_limit_rad_s, "{}", j.name);
        assert_eq!(*j.axis.xyz, [0.0, 0.0, 1.0]);
    }
    let izz = |link: &str| {
        robot
            .links
            .iter()
            .find(|l| l.name == link)
            .unwrap_or_else(|| panic!("no link {link}"))
            .inertial
            .inertia
            .izz
    };
    assert!((izz("elbow_vane") - plant.actuator.inertia_kg_m2).abs() < 1e-12);
    assert!((izz("elbow_forearm") - plant.load_body.inertia_kg_m2).abs() < 1e-12);
}

#[test]
fn a_prefixed_description_parses_and_names_the_prefixed_joints() {
    let (plant, guard) = shipped_params();
    for prefix in ["left_elbow_", "right_elbow_"] {
        let urdf = limbact_description::elbow_urdf(&plant, &guard, prefix).expect("a description");
        let robot = urdf_rs::read_from_string(&urdf).expect("urdf-rs parses it");
        let names = JointNames::with_prefix(prefix);
        let got: Vec<&str> = robot.joints.iter().map(|j| j.name.as_str()).collect();
        assert_eq!(got, [names.0[0].as_str(), names.0[1].as_str()], "{prefix}");
        assert_eq!(robot.name, format!("{prefix}limbact"));
    }
}
