//! Our CDR bytes against the bytes rclpy (ROS 2 Jazzy) serialised for the same values:
//! `tests/data/rclpy-cdr-vectors.json`, written by `tests/python/gen_cdr_vectors.py` with real
//! rclpy (every ROS type this crate defines or uses; the rclpy suite checks that the committed file
//! is what rclpy makes); its first cases are those of `shared/design/cdr-vectors.json`, whose copy
//! is `tests/data/rclpy-cdr-vectors.seed.json`.

use limbact_msgs::{
    action_msgs, builtin_interfaces, cdr, control_msgs, diagnostic_msgs, geometry_msgs,
    lifecycle_msgs, limbact_interfaces, rcl_interfaces, rosgraph_msgs, sensor_msgs, std_msgs,
    std_srvs, trajectory_msgs, RosMessage,
};
use serde_json::Value;

const VECTORS: &str = include_str!("data/rclpy-cdr-vectors.json");
const SEED: &str = include_str!("data/rclpy-cdr-vectors.seed.json");

fn hex_to_bytes(hex: &str) -> Vec<u8> {
    assert!(hex.len().is_multiple_of(2), "odd hex length");
    (0..hex.len())
        .step_by(2)
        .map(|i| u8::from_str_radix(&hex[i..i + 2], 16).expect("hex digit"))
        .collect()
}

/// Fills fields the vector leaves out with the type's defaults (rclpy does the same).
fn overlay(base: &mut Value, over: &Value) {
    match (base, over) {
        (Value::Object(b), Value::Object(o)) => {
            for (k, v) in o {
                match b.get_mut(k) {
                    Some(slot) => overlay(slot, v),
                    None => panic!("vector field '{k}' does not exist in the Rust type"),
                }
            }
        }
        (b, o) => *b = o.clone(),
    }
}

/// Checks encode and decode of one case; returns the case name.
fn check<T: RosMessage + Default + PartialEq>(case: &Value) -> String {
    let name = case["name"].as_str().expect("name").to_string();
    assert_eq!(
        case["type"].as_str(),
        Some(T::ROS_TYPE),
        "case {name}: type name"
    );
    let mut json = serde_json::to_value(T::default()).expect("default to json");
    overlay(&mut json, &case["value"]);
    let value: T = serde_json::from_value(json).expect("vector value fits the Rust type");
    let expected = hex_to_bytes(case["cdr_hex"].as_str().expect("cdr_hex"));
    let ours = cdr::to_bytes(&value).expect("encode");
    assert_eq!(ours, expected, "case {name}: our bytes differ from rclpy's");
    let decoded: T = cdr::from_bytes(&expected).expect("decode rclpy bytes");
    assert_eq!(decoded, value, "case {name}: decoding rclpy's bytes");
    name
}

#[test]
fn every_rclpy_vector_encodes_and_decodes_byte_for_byte() {
    let root: Value = serde_json::from_str(VECTORS).expect("vector file is JSON");
    let cases = root["cases"].as_array().expect("cases");
    let mut checked = Vec::new();
    for case in cases {
        let ty = case["type"].as_str().expect("type");
        let name = match ty {
            "builtin_interfaces/msg/Time" => check::<builtin_interfaces::Time>(case),
            "builtin_interfaces/msg/Duration" => check::<builtin_interfaces::Duration>(case),
            "diagnostic_msgs/msg/KeyValue" => check::<diagnostic_msgs::KeyValue>(case),
            "diagnostic_msgs/msg/DiagnosticStatus" => {
                check::<diagnostic_msgs::DiagnosticStatus>(case)
            }
            "diagnostic_msgs/msg/DiagnosticArray" => {
                check::<diagnostic_msgs::DiagnosticArray>(case)
            }
            "lifecycle_msgs/msg/State" => check::<lifecycle_msgs::State>(case),
            "lifecycle_msgs/msg/Transition" => check::<lifecycle_msgs::Transition>(case),
            "lifecycle_msgs/msg/TransitionDescription" => {
                check::<lifecycle_msgs::TransitionDescription>(case)
            }
            "lifecycle_msgs/msg/TransitionEvent" => check::<lifecycle_msgs::TransitionEvent>(case),
            "lifecycle_msgs/srv/ChangeState_Request" => {
                check::<lifecycle_msgs::ChangeStateRequest>(case)
            }
            "lifecycle_msgs/srv/ChangeState_Response" => {
                check::<lifecycle_msgs::ChangeStateResponse>(case)
            }
            "lifecycle_msgs/srv/GetState_Request" => check::<lifecycle_msgs::GetStateRequest>(case),
            "lifecycle_msgs/srv/GetState_Response" => {
                check::<lifecycle_msgs::GetStateResponse>(case)
            }
            "lifecycle_msgs/srv/GetAvailableStates_Request" => {
                check::<lifecycle_msgs::GetAvailableStatesRequest>(case)
            }
            "lifecycle_msgs/srv/GetAvailableStates_Response" => {
                check::<lifecycle_msgs::GetAvailableStatesResponse>(case)
            }
            "lifecycle_msgs/srv/GetAvailableTransitions_Request" => {
                check::<lifecycle_msgs::GetAvailableTransitionsRequest>(case)
            }
            "lifecycle_msgs/srv/GetAvailableTransitions_Response" => {
                check::<lifecycle_msgs::GetAvailableTransitionsResponse>(case)
            }
            "limbact_interfaces/msg/ValveCommand" => {
                check::<limbact_interfaces::ValveCommand>(case)
            }
            "limbact_interfaces/msg/TorqueReference" => {
                check::<limbact_interfaces::TorqueReference>(case)
            }
            "limbact_interfaces/msg/PositionReference" => {
                check::<limbact_interfaces::PositionReference>(case)
            }
            "limbact_interfaces/msg/HydraulicState" => {
                check::<limbact_interfaces::HydraulicState>(case)
            }
            "limbact_interfaces/msg/TorqueControllerState" => {
                check::<limbact_interfaces::TorqueControllerState>(case)
            }
            "limbact_interfaces/msg/PositionControllerState" => {
                check::<limbact_interfaces::PositionControllerState>(case)
            }
            "limbact_interfaces/msg/InteractionTorque" => {
                check::<limbact_interfaces::InteractionTorque>(case)
            }
            "limbact_interfaces/msg/ArmState" => check::<limbact_interfaces::ArmState>(case),
            "limbact_interfaces/msg/DiagnosticCommand" => {
                check::<limbact_interfaces::DiagnosticCommand>(case)
            }
            "limbact_interfaces/msg/DiagnosticControllerState" => {
                check::<limbact_interfaces::DiagnosticControllerState>(case)
            }
            "rcl_interfaces/msg/ParameterValue" => check::<rcl_interfaces::ParameterValue>(case),
            "rcl_interfaces/msg/Parameter" => check::<rcl_interfaces::Parameter>(case),
            "rcl_interfaces/msg/FloatingPointRange" => {
                check::<rcl_interfaces::FloatingPointRange>(case)
            }
            "rcl_interfaces/msg/IntegerRange" => check::<rcl_interfaces::IntegerRange>(case),
            "rcl_interfaces/msg/ParameterDescriptor" => {
                check::<rcl_interfaces::ParameterDescriptor>(case)
            }
            "rcl_interfaces/msg/SetParametersResult" => {
                check::<rcl_interfaces::SetParametersResult>(case)
            }
            "rcl_interfaces/msg/ParameterEvent" => check::<rcl_interfaces::ParameterEvent>(case),
            "rcl_interfaces/msg/ListParametersResult" => {
                check::<rcl_interfaces::ListParametersResult>(case)
            }
            "rcl_interfaces/msg/Log" => check::<rcl_interfaces::Log>(case),
            "rcl_interfaces/srv/GetParameters_Request" => {
                check::<rcl_interfaces::GetParametersRequest>(case)
            }
            "rcl_interfaces/srv/GetParameters_Response" => {
                check::<rcl_interfaces::GetParametersResponse>(case)
            }
            "rcl_interfaces/srv/GetParameterTypes_Request" => {
                check::<rcl_interfaces::GetParameterTypesRequest>(case)
            }
            "rcl_interfaces/srv/GetParameterTypes_Response" => {
                check::<rcl_interfaces::GetParameterTypesResponse>(case)
            }
            "rcl_interfaces/srv/SetParameters_Request" => {
                check::<rcl_interfaces::SetParametersRequest>(case)
            }
            "rcl_interfaces/srv/SetParameters_Response" => {
                check::<rcl_interfaces::SetParametersResponse>(case)
            }
            "rcl_interfaces/srv/SetParametersAtomically_Request" => {
                check::<rcl_interfaces::SetParametersAtomicallyRequest>(case)
            }
            "rcl_interfaces/srv/SetParametersAtomically_Response" => {
                check::<rcl_interfaces::SetParametersAtomicallyResponse>(case)
            }
            "rcl_interfaces/srv/ListParameters_Request" => {
                check::<rcl_interfaces::ListParametersRequest>(case)
            }
            "rcl_interfaces/srv/ListParameters_Response" => {
                check::<rcl_interfaces::ListParametersResponse>(case)
            }
            "rcl_interfaces/srv/DescribeParameters_Request" => {
                check::<rcl_interfaces::DescribeParametersRequest>(case)
            }
            "rcl_interfaces/srv/DescribeParameters_Response" => {
                check::<rcl_interfaces::DescribeParametersResponse>(case)
            }
            "rosgraph_msgs/msg/Clock" => check::<rosgraph_msgs::Clock>(case),
            "sensor_msgs/msg/JointState" => check::<sensor_msgs::JointState>(case),
            "sensor_msgs/msg/FluidPressure" => check::<sensor_msgs::FluidPressure>(case),
            "std_msgs/msg/Header" => check::<std_msgs::Header>(case),
            "std_msgs/msg/Bool" => check::<std_msgs::Bool>(case),
            "std_msgs/msg/Float64" => check::<std_msgs::Float64>(case),
            "std_msgs/msg/String" => check::<std_msgs::StringMsg>(case),
            "std_msgs/msg/MultiArrayDimension" => check::<std_msgs::MultiArrayDimension>(case),
            "std_msgs/msg/MultiArrayLayout" => check::<std_msgs::MultiArrayLayout>(case),
            "std_msgs/msg/Float64MultiArray" => check::<std_msgs::Float64MultiArray>(case),
            "std_srvs/srv/Trigger_Request" => check::<std_srvs::TriggerRequest>(case),
            "std_srvs/srv/Trigger_Response" => check::<std_srvs::TriggerResponse>(case),
            "unique_identifier_msgs/msg/UUID" => check::<action_msgs::Uuid>(case),
            "action_msgs/msg/GoalInfo" => check::<action_msgs::GoalInfo>(case),
            "action_msgs/msg/GoalStatus" => check::<action_msgs::GoalStatus>(case),
            "action_msgs/msg/GoalStatusArray" => check::<action_msgs::GoalStatusArray>(case),
            "action_msgs/srv/CancelGoal_Request" => check::<action_msgs::CancelGoalRequest>(case),
            "action_msgs/srv/CancelGoal_Response" => check::<action_msgs::CancelGoalResponse>(case),
            "control_msgs/msg/JointTolerance" => check::<control_msgs::JointTolerance>(case),
            "control_msgs/msg/JointComponentTolerance" => {
                check::<control_msgs::JointComponentTolerance>(case)
            }
            "control_msgs/msg/JointTrajectoryControllerState" => {
                check::<control_msgs::JointTrajectoryControllerState>(case)
            }
            "control_msgs/action/FollowJointTrajectory_Goal" => {
                check::<control_msgs::FollowJointTrajectoryGoal>(case)
            }
            "control_msgs/action/FollowJointTrajectory_Result" => {
                check::<control_msgs::FollowJointTrajectoryResult>(case)
            }
            "control_msgs/action/FollowJointTrajectory_Feedback" => {
                check::<control_msgs::FollowJointTrajectoryFeedback>(case)
            }
            "control_msgs/srv/QueryTrajectoryState_Request" => {
                check::<control_msgs::QueryTrajectoryStateRequest>(case)
            }
            "control_msgs/srv/QueryTrajectoryState_Response" => {
                check::<control_msgs::QueryTrajectoryStateResponse>(case)
            }
            "control_msgs/action/FollowJointTrajectory_SendGoal_Request" => {
                check::<control_msgs::FollowJointTrajectorySendGoalRequest>(case)
            }
            "control_msgs/action/FollowJointTrajectory_SendGoal_Response" => {
                check::<control_msgs::FollowJointTrajectorySendGoalResponse>(case)
            }
            "control_msgs/action/FollowJointTrajectory_GetResult_Request" => {
                check::<control_msgs::FollowJointTrajectoryGetResultRequest>(case)
            }
            "control_msgs/action/FollowJointTrajectory_GetResult_Response" => {
                check::<control_msgs::FollowJointTrajectoryGetResultResponse>(case)
            }
            "control_msgs/action/FollowJointTrajectory_FeedbackMessage" => {
                check::<control_msgs::FollowJointTrajectoryFeedbackMessage>(case)
            }
            "geometry_msgs/msg/Vector3" => check::<geometry_msgs::Vector3>(case),
            "geometry_msgs/msg/Quaternion" => check::<geometry_msgs::Quaternion>(case),
            "geometry_msgs/msg/Transform" => check::<geometry_msgs::Transform>(case),
            "geometry_msgs/msg/Twist" => check::<geometry_msgs::Twist>(case),
            "trajectory_msgs/msg/JointTrajectoryPoint" => {
                check::<trajectory_msgs::JointTrajectoryPoint>(case)
            }
            "trajectory_msgs/msg/JointTrajectory" => {
                check::<trajectory_msgs::JointTrajectory>(case)
            }
            "trajectory_msgs/msg/MultiDOFJointTrajectoryPoint" => {
                check::<trajectory_msgs::MultiDOFJointTrajectoryPoint>(case)
            }
            "trajectory_msgs/msg/MultiDOFJointTrajectory" => {
                check::<trajectory_msgs::MultiDOFJointTrajectory>(case)
            }
            other => panic!("no Rust type mapped for vector type {other}"),
        };
        checked.push(name);
    }
    // one case per ROS type the crate defines or uses (tests/python/gen_cdr_vectors.py), plus the
    // design file's cases of types that have two
    assert!(checked.len() >= 60, "all vectors checked: {checked:?}");
}

#[test]
fn the_design_files_cases_come_first_unchanged_and_its_copy_is_current() {
    let seed: Value = serde_json::from_str(SEED).expect("seed vectors are JSON");
    let all: Value = serde_json::from_str(VECTORS).expect("vectors are JSON");
    let seed_cases = seed["cases"].as_array().expect("cases");
    assert_eq!(
        &all["cases"].as_array().expect("cases")[..seed_cases.len()],
        &seed_cases[..],
        "rclpy re-serialised the design file's values differently"
    );
    let shared = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../shared/design/cdr-vectors.json");
    if let Ok(text) = std::fs::read_to_string(&shared) {
        let a: Value = serde_json::from_str(&text).expect("shared vectors are JSON");
        assert_eq!(
            a,
            seed,
            "tests/data/rclpy-cdr-vectors.seed.json is out of date with {}",
            shared.display()
        );
    }
}

#[test]
fn decoding_garbage_is_an_error_not_a_panic() {
    assert!(cdr::from_bytes::<sensor_msgs::JointState>(&[0, 1]).is_err());
    assert!(
        cdr::from_bytes::<sensor_msgs::JointState>(&[0, 1, 0, 0, 0xff, 0xff, 0xff, 0x7f]).is_err()
    );
    assert!(
        cdr::from_bytes::<std_msgs::Header>(&[0x00, 0x07, 0, 0, 1, 2, 3, 4]).is_err(),
        "unknown encapsulation"
    );
    // big-endian input decodes too
    let be = [0x00, 0x00, 0x00, 0x00, 0, 0, 0, 12, 0x14, 0x90, 0x48, 0x40];
    let t: builtin_interfaces::Time = cdr::from_bytes(&be).expect("big endian");
    assert_eq!(
        t,
        builtin_interfaces::Time {
            sec: 12,
            nanosec: 345_000_000
        }
    );
}

#[test]
fn dds_type_names_follow_rosidl() {
    assert_eq!(
        sensor_msgs::JointState::dds_type_name(),
        "sensor_msgs::msg::dds_::JointState_"
    );
    assert_eq!(
        rcl_interfaces::GetParametersRequest::dds_type_name(),
        "rcl_interfaces::srv::dds_::GetParameters_Request_"
    );
    assert_eq!(
        rosgraph_msgs::Clock::ros_type_parts(),
        ("rosgraph_msgs", "msg", "Clock")
    );
}

#[test]
fn time_conversions_round_trip() {
    let t = builtin_interfaces::Time::from_nanos(-1);
    assert_eq!((t.sec, t.nanosec), (-1, 999_999_999));
    assert_eq!(t.to_nanos(), -1);
    let t = builtin_interfaces::Time::from_secs_f64(12.345);
    assert_eq!((t.sec, t.nanosec), (12, 345_000_000));
}
