//! The robot description (URDF) of one hydraulic elbow, made from the plant's own parameters so
//! that the description and the simulated joint cannot disagree.
//!
//! Two revolute joints about the same axis (z of the mount, REP-103: x forward, y left, z up):
//! * `<prefix>actuator`: the vane and shaft of the rotary actuator (J_act), limited by the vane's
//!   end stops ±S;
//! * `<prefix>load`: the exoskeleton's forearm with the patient's forearm (J_load), behind the SEHA
//!   spring; the same end stops bound it (with `mechanics: rigid` it moves with the vane).
//!
//! These are the names of `joint_states` (`joint_prefix`, default `elbow_`), so
//! robot_state_publisher finds both. Effort limit: the actuator's largest torque V_r·(P_S − P_T)
//! (the torque of a full pressure difference across the vane). Velocity limit: the safety layer's
//! `velocity_limit_rad_s`, above which the plant latches a fault. Inertia: J about the joint axis as
//! `izz`, the centre of mass on the axis. The plant model has no masses, so each link gets a nominal
//! 1 kg (forearm) and 0.1 kg (vane): robot_state_publisher and RViz use only the kinematics; a
//! dynamics simulator must not take these masses for measured ones.

use limbact_hydraulics::PlantParams;
use limbact_safety::GuardParams;

/// What makes a description impossible; names the value.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DescriptionError {
    #[error(
        "joint_prefix '{0}': only ASCII letters, digits and '_' are allowed (URDF and ROS names)"
    )]
    Prefix(String),
    #[error("{name} must be finite and > 0 for the description, got {value}")]
    NotPositive { name: &'static str, value: f64 },
}

/// The two joint names under a prefix, in the order of `joint_states`.
pub fn joint_names(joint_prefix: &str) -> [String; 2] {
    [
        format!("{joint_prefix}actuator"),
        format!("{joint_prefix}load"),
    ]
}

/// The figures of the description, taken from the parameters (SI units).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointLimits {
    /// the vane's end stops: ±S
    pub position_max_rad: f64,
    /// V_r·(P_S − P_T)
    pub effort_max_n_m: f64,
    /// the safety layer's velocity limit
    pub velocity_max_rad_s: f64,
}

impl JointLimits {
    pub fn of(plant: &PlantParams, guard: &GuardParams) -> Result<Self, DescriptionError> {
        let limits = JointLimits {
            position_max_rad: plant.actuator.half_stroke_rad,
            effort_max_n_m: plant.actuator.displacement_m3_per_rad
                * (plant.supply_pressure_pa - plant.tank_pressure_pa),
            velocity_max_rad_s: guard.velocity_limit_rad_s,
        };
        for (name, value) in [
            ("actuator.half_stroke_rad", limits.position_max_rad),
            ("V_r·(P_S − P_T)", limits.effort_max_n_m),
            ("safety.velocity_limit_rad_s", limits.velocity_max_rad_s),
            ("actuator.inertia_kg_m2", plant.actuator.inertia_kg_m2),
            ("load_body.inertia_kg_m2", plant.load_body.inertia_kg_m2),
        ] {
            if !(value.is_finite() && value > 0.0) {
                return Err(DescriptionError::NotPositive { name, value });
            }
        }
        Ok(limits)
    }
}

/// Nominal masses (the model has none; see the module comment).
const FOREARM_MASS_KG: f64 = 1.0;
const VANE_MASS_KG: f64 = 0.1;
/// Length of the drawn forearm, for RViz only.
const FOREARM_LENGTH_M: f64 = 0.25;

/// The URDF of the elbow, as `robot_description` carries it.
pub fn elbow_urdf(
    plant: &PlantParams,
    guard: &GuardParams,
    joint_prefix: &str,
) -> Result<String, DescriptionError> {
    if !joint_prefix
        .chars()
        .all(|c| c.is_ascii_alphanumeric() || c == '_')
    {
        return Err(DescriptionError::Prefix(joint_prefix.to_string()));
    }
    let l = JointLimits::of(plant, guard)?;
    let p = joint_prefix;
    let [actuator, load] = joint_names(p);
    // a tiny inertia about the other axes keeps the tensor positive definite
    let link = |name: &str, mass: f64, izz: f64, visual: &str| {
        let small = izz * 1e-3;
        format!(
            r#"  <link name="{name}">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="{mass}"/>
      <inertia ixx="{small:e}" ixy="0" ixz="0" iyy="{small:e}" iyz="0" izz="{izz:e}"/>
    </inertial>
{visual}  </link>
"#
        )
    };
    let joint = |name: &str, child: &str| {
        format!(
            r#"  <joint name="{name}" type="revolute">
    <parent link="{p}upper_arm"/>
    <child link="{child}"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="{lo}" upper="{hi}" effort="{effort}" velocity="{vel}"/>
  </joint>
"#,
            lo = -l.position_max_rad,
            hi = l.position_max_rad,
            effort = l.effort_max_n_m,
            vel = l.velocity_max_rad_s,
        )
    };
    let forearm_visual = format!(
        r#"    <visual>
      <origin xyz="{half} 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.03" length="{len}"/></geometry>
    </visual>
"#,
        half = FOREARM_LENGTH_M / 2.0,
        len = FOREARM_LENGTH_M
    );
    let mut urdf = format!(
        "<?xml version=\"1.0\"?>\n<!-- generated by limbact_description from the plant's parameters; \
         do not edit (tests/tests/description.rs) -->\n<robot name=\"{p}limbact\">\n"
    );
    urdf += &format!("  <link name=\"{p}upper_arm\"/>\n");
    urdf += &link(
        &format!("{p}vane"),
        VANE_MASS_KG,
        plant.actuator.inertia_kg_m2,
        "",
    );
    urdf += &link(
        &format!("{p}forearm"),
        FOREARM_MASS_KG,
        plant.load_body.inertia_kg_m2,
        &forearm_visual,
    );
    urdf += &joint(&actuator, &format!("{p}vane"));
    urdf += &joint(&load, &format!("{p}forearm"));
    urdf += "</robot>\n";
    Ok(urdf)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_reference_plant_gives_its_end_stops_effort_and_velocity() {
        let l = JointLimits::of(&PlantParams::default(), &GuardParams::default()).unwrap();
        assert_eq!(l.position_max_rad, 1.4);
        assert!((l.effort_max_n_m - 70.0).abs() < 1e-9, "{l:?}");
        assert_eq!(l.velocity_max_rad_s, 10.0);
    }

    #[test]
    fn a_prefix_that_is_no_ros_name_is_refused_by_name() {
        let e = elbow_urdf(
            &PlantParams::default(),
            &GuardParams::default(),
            "left elbow/",
        )
        .unwrap_err();
        assert_eq!(e, DescriptionError::Prefix("left elbow/".into()));
        assert!(e.to_string().contains("'left elbow/'"));
    }

    #[test]
    fn a_supply_at_tank_pressure_is_refused() {
        let mut plant = PlantParams::default();
        plant.supply_pressure_pa = plant.tank_pressure_pa;
        let e = elbow_urdf(&plant, &GuardParams::default(), "elbow_").unwrap_err();
        assert!(e.to_string().contains("V_r·(P_S − P_T)"), "{e}");
    }

    #[test]
    fn the_prefix_names_every_joint_and_link() {
        let urdf = elbow_urdf(&PlantParams::default(), &GuardParams::default(), "left_").unwrap();
        for name in [
            "left_actuator",
            "left_load",
            "left_upper_arm",
            "left_vane",
            "left_forearm",
        ] {
            assert!(urdf.contains(&format!("name=\"{name}\"")), "{name}");
        }
        assert_eq!(joint_names("left_"), ["left_actuator", "left_load"]);
    }
}
