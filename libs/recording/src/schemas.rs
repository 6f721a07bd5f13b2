//! `ros2msg` schema texts as rosbag2 stores them: the type's own definition, then each type it uses
//! (recursively, once) after a line of 80 `=` and `MSG: pkg/Name`.

/// (full ROS type, own definition, types it uses)
const DEFINITIONS: &[(&str, &str, &[&str])] = &[
    ("builtin_interfaces/msg/Time", "int32 sec\nuint32 nanosec\n", &[]),
    ("std_msgs/msg/Header", "builtin_interfaces/Time stamp\nstring frame_id\n", &["builtin_interfaces/msg/Time"]),
    (
        "sensor_msgs/msg/JointState",
        "std_msgs/Header header\n\nstring[] name\nfloat64[] position\nfloat64[] velocity\nfloat64[] effort\n",
        &["std_msgs/msg/Header"],
    ),
    ("sensor_msgs/msg/FluidPressure", "std_msgs/Header header\n\nfloat64 fluid_pressure\nfloat64 variance\n", &["std_msgs/msg/Header"]),
    ("rosgraph_msgs/msg/Clock", "builtin_interfaces/Time clock\n", &["builtin_interfaces/msg/Time"]),
    ("limbact_interfaces/msg/ValveCommand", include_str!("../../../msgs/limbact_interfaces/msg/ValveCommand.msg"), &["std_msgs/msg/Header"]),
    ("limbact_interfaces/msg/TorqueReference", include_str!("../../../msgs/limbact_interfaces/msg/TorqueReference.msg"), &["std_msgs/msg/Header"]),
    ("limbact_interfaces/msg/PositionReference", include_str!("../../../msgs/limbact_interfaces/msg/PositionReference.msg"), &["std_msgs/msg/Header"]),
    ("limbact_interfaces/msg/HydraulicState", include_str!("../../../msgs/limbact_interfaces/msg/HydraulicState.msg"), &["std_msgs/msg/Header"]),
    ("limbact_interfaces/msg/TorqueControllerState", include_str!("../../../msgs/limbact_interfaces/msg/TorqueControllerState.msg"), &["std_msgs/msg/Header"]),
    ("limbact_interfaces/msg/PositionControllerState", include_str!("../../../msgs/limbact_interfaces/msg/PositionControllerState.msg"), &["std_msgs/msg/Header"]),
];

fn lookup(
    ros_type: &str,
) -> Option<&'static (&'static str, &'static str, &'static [&'static str])> {
    DEFINITIONS.iter().find(|(t, _, _)| *t == ros_type)
}

/// `pkg/msg/Name` → `pkg/Name` (the spelling after `MSG:`).
fn short_name(ros_type: &str) -> String {
    let parts: Vec<&str> = ros_type.split('/').collect();
    match parts.as_slice() {
        [pkg, _, name] => format!("{pkg}/{name}"),
        _ => ros_type.to_string(),
    }
}

/// The full `ros2msg` text of a type, or `None` for a type this crate does not know.
pub fn ros2msg(ros_type: &str) -> Option<String> {
    let (_, own, _) = lookup(ros_type)?;
    let mut order: Vec<&str> = Vec::new();
    let mut stack: Vec<&str> = lookup(ros_type)?.2.iter().rev().copied().collect();
    while let Some(t) = stack.pop() {
        if order.contains(&t) {
            continue;
        }
        order.push(t);
        if let Some((_, _, deps)) = lookup(t) {
            stack.extend(deps.iter().rev().copied());
        }
    }
    let mut text = own.trim_end().to_string();
    text.push('\n');
    for t in order {
        let (_, def, _) = lookup(t)?;
        text.push_str(&"=".repeat(80));
        text.push_str(&format!("\nMSG: {}\n", short_name(t)));
        text.push_str(def.trim_end());
        text.push('\n');
    }
    Some(text)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn joint_state_carries_header_and_time() {
        let t = ros2msg("sensor_msgs/msg/JointState").unwrap();
        assert!(t.starts_with("std_msgs/Header header"));
        let header = t.find("MSG: std_msgs/Header\n").unwrap();
        let time = t.find("MSG: builtin_interfaces/Time\n").unwrap();
        assert!(header < time);
        assert_eq!(t.matches("MSG: ").count(), 2);
        assert!(ros2msg("limbact_interfaces/msg/HydraulicState")
            .unwrap()
            .contains("float64 spring_torque_nm"));
        assert!(ros2msg("nope/msg/Nope").is_none());
    }
}
