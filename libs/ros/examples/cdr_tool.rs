//! Prints the CDR bytes (hex, with encapsulation header) that limbact_msgs produces for messages
//! given as JSON, one per input line: `{"type": "limbact_interfaces/msg/ValveCommand", "value": {…}}`
//! (any type of limbact_msgs, service parts as `rcl_interfaces/srv/GetParameters_Request`).
//! Fields left out take their defaults. Used by the interop harness to compare with `rosbags`.
//! No DDS is started.

use anyhow::{anyhow, Context};
use limbact_msgs::{
    builtin_interfaces as bi, cdr, diagnostic_msgs as dm, lifecycle_msgs as lc,
    limbact_interfaces as li, rcl_interfaces as rcl, rosgraph_msgs as rg, sensor_msgs as sm,
    std_msgs as stdm, std_srvs as ss, RosMessage,
};
use std::io::BufRead;

fn encode<T: RosMessage + Default>(value: &serde_json::Value) -> anyhow::Result<String> {
    let mut json = serde_json::to_value(T::default())?;
    merge(&mut json, value)?;
    let msg: T = serde_json::from_value(json).context(T::ROS_TYPE)?;
    let bytes = cdr::to_bytes(&msg)?;
    Ok(bytes.iter().map(|b| format!("{b:02x}")).collect())
}

fn merge(base: &mut serde_json::Value, over: &serde_json::Value) -> anyhow::Result<()> {
    match (base, over) {
        (serde_json::Value::Object(b), serde_json::Value::Object(o)) => {
            for (k, v) in o {
                let slot = b.get_mut(k).with_context(|| format!("no field '{k}'"))?;
                merge(slot, v)?;
            }
            Ok(())
        }
        (b, o) => {
            *b = o.clone();
            Ok(())
        }
    }
}

fn main() {
    let stdin = std::io::stdin();
    let mut failed = false;
    for (n, line) in stdin.lock().lines().enumerate() {
        let result = line.map_err(anyhow::Error::from).and_then(|line| {
            let req: serde_json::Value = serde_json::from_str(&line).context("not JSON")?;
            let ty = req["type"].as_str().context("missing \"type\"")?;
            let v = &req["value"];
            macro_rules! dispatch {
                ($($t:ty),* $(,)?) => {
                    $(if ty == <$t as RosMessage>::ROS_TYPE { return encode::<$t>(v); })*
                };
            }
            dispatch!(
                li::ValveCommand,
                li::TorqueReference,
                li::PositionReference,
                li::HydraulicState,
                li::TorqueControllerState,
                li::PositionControllerState,
                li::InteractionTorque,
                li::ArmState,
                li::DiagnosticCommand,
                li::DiagnosticControllerState,
                bi::Time,
                bi::Duration,
                stdm::Header,
                stdm::Bool,
                stdm::Float64,
                stdm::StringMsg,
                stdm::Float64MultiArray,
                sm::JointState,
                sm::FluidPressure,
                rg::Clock,
                dm::DiagnosticArray,
                ss::TriggerRequest,
                ss::TriggerResponse,
                rcl::ParameterValue,
                rcl::Parameter,
                rcl::ParameterDescriptor,
                rcl::SetParametersResult,
                rcl::ParameterEvent,
                rcl::ListParametersResult,
                rcl::Log,
                rcl::GetParametersRequest,
                rcl::GetParametersResponse,
                rcl::GetParameterTypesRequest,
                rcl::GetParameterTypesResponse,
                rcl::SetParametersRequest,
                rcl::SetParametersResponse,
                rcl::SetParametersAtomicallyRequest,
                rcl::SetParametersAtomicallyResponse,
                rcl::ListParametersRequest,
                rcl::ListParametersResponse,
                rcl::DescribeParametersRequest,
                rcl::DescribeParametersResponse,
                lc::State,
                lc::Transition,
                lc::TransitionDescription,
                lc::TransitionEvent,
                lc::ChangeStateRequest,
                lc::ChangeStateResponse,
                lc::GetStateRequest,
                lc::GetStateResponse,
                lc::GetAvailableStatesResponse,
                lc::GetAvailableTransitionsResponse,
            );
            Err(anyhow!("unknown type '{ty}'"))
        });
        match result {
            Ok(hex) => println!("{hex}"),
            Err(e) => {
                eprintln!("line {}: {e:#}", n + 1);
                println!("ERROR");
                failed = true;
            }
        }
    }
    if failed {
        std::process::exit(1);
    }
}
