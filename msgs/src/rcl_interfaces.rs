//! `rcl_interfaces`: parameter messages and the six parameter services, and `Log` (`/rosout`).

use crate::builtin_interfaces::Time;
use serde::{Deserialize, Serialize};

/// Values of `ParameterValue::type_` / `ParameterDescriptor::type_` (`rcl_interfaces/msg/ParameterType`).
pub mod parameter_type {
    pub const NOT_SET: u8 = 0;
    pub const BOOL: u8 = 1;
    pub const INTEGER: u8 = 2;
    pub const DOUBLE: u8 = 3;
    pub const STRING: u8 = 4;
    pub const BYTE_ARRAY: u8 = 5;
    pub const BOOL_ARRAY: u8 = 6;
    pub const INTEGER_ARRAY: u8 = 7;
    pub const DOUBLE_ARRAY: u8 = 8;
    pub const STRING_ARRAY: u8 = 9;

    /// The name `ros2 param describe` prints for a type code.
    pub fn name(code: u8) -> &'static str {
        match code {
            NOT_SET => "not set",
            BOOL => "boolean",
            INTEGER => "integer",
            DOUBLE => "double",
            STRING => "string",
            BYTE_ARRAY => "byte array",
            BOOL_ARRAY => "boolean array",
            INTEGER_ARRAY => "integer array",
            DOUBLE_ARRAY => "double array",
            STRING_ARRAY => "string array",
            _ => "unknown type",
        }
    }
}

/// `rcl_interfaces/msg/ParameterValue`: a tagged union; only the field named by `type_` counts.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct ParameterValue {
    #[serde(rename = "type")]
    pub type_: u8,
    pub bool_value: bool,
    pub integer_value: i64,
    pub double_value: f64,
    pub string_value: String,
    pub byte_array_value: Vec<u8>,
    pub bool_array_value: Vec<bool>,
    pub integer_array_value: Vec<i64>,
    pub double_array_value: Vec<f64>,
    pub string_array_value: Vec<String>,
}

/// `rcl_interfaces/msg/Parameter`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Parameter {
    pub name: String,
    pub value: ParameterValue,
}

/// `rcl_interfaces/msg/FloatingPointRange`: inclusive bounds; `step` 0 = any value.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct FloatingPointRange {
    pub from_value: f64,
    pub to_value: f64,
    pub step: f64,
}

/// `rcl_interfaces/msg/IntegerRange`: inclusive bounds; `step` 0 = any value.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct IntegerRange {
    pub from_value: i64,
    pub to_value: i64,
    pub step: u64,
}

/// `rcl_interfaces/msg/ParameterDescriptor`. The ranges are bounded sequences of at most one.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct ParameterDescriptor {
    pub name: String,
    #[serde(rename = "type")]
    pub type_: u8,
    pub description: String,
    pub additional_constraints: String,
    pub read_only: bool,
    pub dynamic_typing: bool,
    pub floating_point_range: Vec<FloatingPointRange>,
    pub integer_range: Vec<IntegerRange>,
}

/// `rcl_interfaces/msg/SetParametersResult`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct SetParametersResult {
    pub successful: bool,
    pub reason: String,
}

/// `rcl_interfaces/msg/ParameterEvent`, published on `/parameter_events`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct ParameterEvent {
    pub stamp: Time,
    /// Fully qualified node name.
    pub node: String,
    pub new_parameters: Vec<Parameter>,
    pub changed_parameters: Vec<Parameter>,
    pub deleted_parameters: Vec<Parameter>,
}

/// `rcl_interfaces/msg/ListParametersResult`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct ListParametersResult {
    pub names: Vec<String>,
    pub prefixes: Vec<String>,
}

/// `rcl_interfaces/msg/Log`, published on `/rosout`. `level` is one of the `LEVEL_*` constants.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Log {
    pub stamp: Time,
    pub level: u8,
    /// Logger name: the node's fully qualified name with `.` instead of `/`, without the first.
    pub name: String,
    pub msg: String,
    pub file: String,
    pub function: String,
    pub line: u32,
}

impl Log {
    pub const LEVEL_DEBUG: u8 = 10;
    pub const LEVEL_INFO: u8 = 20;
    pub const LEVEL_WARN: u8 = 30;
    pub const LEVEL_ERROR: u8 = 40;
    pub const LEVEL_FATAL: u8 = 50;
}

/// `rcl_interfaces/srv/GetParameters_Request`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct GetParametersRequest {
    pub names: Vec<String>,
}
/// `rcl_interfaces/srv/GetParameters_Response`: one value per requested name, `NOT_SET` if unknown.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct GetParametersResponse {
    pub values: Vec<ParameterValue>,
}

/// `rcl_interfaces/srv/GetParameterTypes_Request`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct GetParameterTypesRequest {
    pub names: Vec<String>,
}
/// `rcl_interfaces/srv/GetParameterTypes_Response`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct GetParameterTypesResponse {
    pub types: Vec<u8>,
}

/// `rcl_interfaces/srv/SetParameters_Request`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct SetParametersRequest {
    pub parameters: Vec<Parameter>,
}
/// `rcl_interfaces/srv/SetParameters_Response`: one result per parameter.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct SetParametersResponse {
    pub results: Vec<SetParametersResult>,
}

/// `rcl_interfaces/srv/SetParametersAtomically_Request`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct SetParametersAtomicallyRequest {
    pub parameters: Vec<Parameter>,
}
/// `rcl_interfaces/srv/SetParametersAtomically_Response`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct SetParametersAtomicallyResponse {
    pub result: SetParametersResult,
}

/// `rcl_interfaces/srv/ListParameters_Request`. `depth` 0 means unlimited (`DEPTH_RECURSIVE`).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct ListParametersRequest {
    pub prefixes: Vec<String>,
    pub depth: u64,
}
impl ListParametersRequest {
    pub const DEPTH_RECURSIVE: u64 = 0;
}
/// `rcl_interfaces/srv/ListParameters_Response`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct ListParametersResponse {
    pub result: ListParametersResult,
}

/// `rcl_interfaces/srv/DescribeParameters_Request`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct DescribeParametersRequest {
    pub names: Vec<String>,
}
/// `rcl_interfaces/srv/DescribeParameters_Response`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct DescribeParametersResponse {
    pub descriptors: Vec<ParameterDescriptor>,
}

crate::ros_message! {
    ParameterValue => "rcl_interfaces/msg/ParameterValue",
    Parameter => "rcl_interfaces/msg/Parameter",
    FloatingPointRange => "rcl_interfaces/msg/FloatingPointRange",
    IntegerRange => "rcl_interfaces/msg/IntegerRange",
    ParameterDescriptor => "rcl_interfaces/msg/ParameterDescriptor",
    SetParametersResult => "rcl_interfaces/msg/SetParametersResult",
    ParameterEvent => "rcl_interfaces/msg/ParameterEvent",
    ListParametersResult => "rcl_interfaces/msg/ListParametersResult",
    Log => "rcl_interfaces/msg/Log",
    GetParametersRequest => "rcl_interfaces/srv/GetParameters_Request",
    GetParametersResponse => "rcl_interfaces/srv/GetParameters_Response",
    GetParameterTypesRequest => "rcl_interfaces/srv/GetParameterTypes_Request",
    GetParameterTypesResponse => "rcl_interfaces/srv/GetParameterTypes_Response",
    SetParametersRequest => "rcl_interfaces/srv/SetParameters_Request",
    SetParametersResponse => "rcl_interfaces/srv/SetParameters_Response",
    SetParametersAtomicallyRequest => "rcl_interfaces/srv/SetParametersAtomically_Request",
    SetParametersAtomicallyResponse => "rcl_interfaces/srv/SetParametersAtomically_Response",
    ListParametersRequest => "rcl_interfaces/srv/ListParameters_Request",
    ListParametersResponse => "rcl_interfaces/srv/ListParameters_Response",
    DescribeParametersRequest => "rcl_interfaces/srv/DescribeParameters_Request",
    DescribeParametersResponse => "rcl_interfaces/srv/DescribeParameters_Response",
}

crate::ros_service! {
    GetParameters { GetParametersRequest, GetParametersResponse } => "rcl_interfaces/srv/GetParameters",
    GetParameterTypes { GetParameterTypesRequest, GetParameterTypesResponse } => "rcl_interfaces/srv/GetParameterTypes",
    SetParameters { SetParametersRequest, SetParametersResponse } => "rcl_interfaces/srv/SetParameters",
    SetParametersAtomically { SetParametersAtomicallyRequest, SetParametersAtomicallyResponse } => "rcl_interfaces/srv/SetParametersAtomically",
    ListParameters { ListParametersRequest, ListParametersResponse } => "rcl_interfaces/srv/ListParameters",
    DescribeParameters { DescribeParametersRequest, DescribeParametersResponse } => "rcl_interfaces/srv/DescribeParameters",
}
