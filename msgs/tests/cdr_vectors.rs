//! Our CDR bytes against the bytes rclpy (ROS 2 Jazzy) serialised for the same values
//! (`tests/data/rclpy-cdr-vectors.json`, a copy of `shared/design/cdr-vectors.json`).

use limbact_msgs::{
    builtin_interfaces, cdr, diagnostic_msgs, rcl_interfaces, rosgraph_msgs, sensor_msgs, std_msgs,
    std_srvs, RosMessage,
};
use serde_json::Value;

const VECTORS: &str = include_str!("data/rclpy-cdr-vectors.json");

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
            "std_msgs/msg/Float64" => check::<std_msgs::Float64>(case),
            "std_msgs/msg/String" => check::<std_msgs::StringMsg>(case),
            "std_msgs/msg/Bool" => check::<std_msgs::Bool>(case),
            "std_msgs/msg/Header" => check::<std_msgs::Header>(case),
            "std_msgs/msg/Float64MultiArray" => check::<std_msgs::Float64MultiArray>(case),
            "sensor_msgs/msg/JointState" => check::<sensor_msgs::JointState>(case),
            "sensor_msgs/msg/FluidPressure" => check::<sensor_msgs::FluidPressure>(case),
            "rosgraph_msgs/msg/Clock" => check::<rosgraph_msgs::Clock>(case),
            "diagnostic_msgs/msg/DiagnosticArray" => {
                check::<diagnostic_msgs::DiagnosticArray>(case)
            }
            "rcl_interfaces/msg/Parameter" => check::<rcl_interfaces::Parameter>(case),
            "rcl_interfaces/msg/SetParametersResult" => {
                check::<rcl_interfaces::SetParametersResult>(case)
            }
            "std_srvs/srv/Trigger_Response" => check::<std_srvs::TriggerResponse>(case),
            other => panic!("no Rust type mapped for vector type {other}"),
        };
        checked.push(name);
    }
    assert_eq!(checked.len(), 13, "all vectors checked: {checked:?}");
}

#[test]
fn the_copy_of_the_vectors_matches_the_shared_design_file_when_present() {
    let shared = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../shared/design/cdr-vectors.json");
    if let Ok(text) = std::fs::read_to_string(&shared) {
        let a: Value = serde_json::from_str(&text).expect("shared vectors are JSON");
        let b: Value = serde_json::from_str(VECTORS).expect("vector copy is JSON");
        assert_eq!(
            a,
            b,
            "tests/data/rclpy-cdr-vectors.json is out of date with {}",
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
