//! `rcl_interfaces`: Log (`/rosout`) and the parameter interfaces — the values, descriptors and
//! events of ROS 2 parameters, and the six services every node offers for them
//! (`~/list_parameters`, `~/get_parameters`, `~/get_parameter_types`, `~/set_parameters`,
//! `~/set_parameters_atomically`, `~/describe_parameters`; markers in [`srv`]).

use serde::{Deserialize, Serialize};

use crate::Bytes;
use crate::builtin_interfaces::Time;

/// `rcl_interfaces/msg/Log`
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq, Default)]
pub struct Log {
    pub stamp: Time,
    pub level: u8,
    pub name: String,
    pub msg: String,
    pub file: String,
    pub function: String,
    pub line: u32,
}
crate::message!(Log, "rcl_interfaces/msg/Log", "interfaces/rcl_interfaces/msg/Log.msg");

impl Log {
    pub const DEBUG: u8 = 10;
    pub const INFO: u8 = 20;
    pub const WARN: u8 = 30;
    pub const ERROR: u8 = 40;
    pub const FATAL: u8 = 50;
}

/// `rcl_interfaces/msg/ParameterType`: the type codes of [`ParameterValue::r#type`] and
/// [`ParameterDescriptor::r#type`]. The message has constants only; like every field-less ROS 2
/// type it carries rosidl's one-byte placeholder on the wire.
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq, Default)]
pub struct ParameterType {
    pub structure_needs_at_least_one_member: u8,
}
crate::message!(ParameterType, "rcl_interfaces/msg/ParameterType", "interfaces/rcl_interfaces/msg/ParameterType.msg");

impl ParameterType {
    pub const PARAMETER_NOT_SET: u8 = 0;
    pub const PARAMETER_BOOL: u8 = 1;
    pub const PARAMETER_INTEGER: u8 = 2;
    pub const PARAMETER_DOUBLE: u8 = 3;
    pub const PARAMETER_STRING: u8 = 4;
    pub const PARAMETER_BYTE_ARRAY: u8 = 5;
    pub const PARAMETER_BOOL_ARRAY: u8 = 6;
    pub const PARAMETER_INTEGER_ARRAY: u8 = 7;
    pub const PARAMETER_DOUBLE_ARRAY: u8 = 8;
    pub const PARAMETER_STRING_ARRAY: u8 = 9;
}

/// `rcl_interfaces/msg/ParameterValue`: `type` (a [`ParameterType`] code) says which field holds
/// the value.
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq, Default)]
pub struct ParameterValue {
    pub r#type: u8,
    pub bool_value: bool,
    pub integer_value: i64,
    pub double_value: f64,
    pub string_value: String,
    pub byte_array_value: Bytes,
    pub bool_array_value: Vec<bool>,
    pub integer_array_value: Vec<i64>,
    pub double_array_value: Vec<f64>,
    pub string_array_value: Vec<String>,
}
crate::message!(
    ParameterValue,
    "rcl_interfaces/msg/ParameterValue",
    "interfaces/rcl_interfaces/msg/ParameterValue.msg"
);

/// `rcl_interfaces/msg/Parameter`
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq, Default)]
pub struct Parameter {
    pub name: String,
    pub value: ParameterValue,
}
crate::message!(Parameter, "rcl_interfaces/msg/Parameter", "interfaces/rcl_interfaces/msg/Parameter.msg");

/// `rcl_interfaces/msg/FloatingPointRange`
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq, Default)]
pub struct FloatingPointRange {
    pub from_value: f64,
    pub to_value: f64,
    pub step: f64,
}
crate::message!(
    FloatingPointRange,
    "rcl_interfaces/msg/FloatingPointRange",
    "interfaces/rcl_interfaces/msg/FloatingPointRange.msg"
);

/// `rcl_interfaces/msg/IntegerRange`
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq, Default)]
pub struct IntegerRange {
    pub from_value: i64,
    pub to_value: i64,
    pub step: u64,
}
crate::message!(IntegerRange, "rcl_interfaces/msg/IntegerRange", "interfaces/rcl_interfaces/msg/IntegerRange.msg");

/// `rcl_interfaces/msg/ParameterDescriptor`: what `ros2 param describe` shows.
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq, Default)]
pub struct ParameterDescriptor {
    pub name: String,
    /// A [`ParameterType`] code.
    pub r#type: u8,
    pub description: String,
    pub additional_constraints: String,
    pub read_only: bool,
    pub dynamic_typing: bool,
    /// At most one element.
    pub floating_point_range: Vec<FloatingPointRange>,
    /// At most one element.
    pub integer_range: Vec<IntegerRange>,
}
crate::message!(
    ParameterDescriptor,
    "rcl_interfaces/msg/ParameterDescriptor",
    "interfaces/rcl_interfaces/msg/ParameterDescriptor.msg"
);

/// `rcl_interfaces/msg/SetParametersResult`
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq, Default)]
pub struct SetParametersResult {
    pub successful: bool,
    pub reason: String,
}
crate::message!(
    SetParametersResult,
    "rcl_interfaces/msg/SetParametersResult",
    "interfaces/rcl_interfaces/msg/SetParametersResult.msg"
);

/// `rcl_interfaces/msg/ListParametersResult`
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq, Default)]
pub struct ListParametersResult {
    pub names: Vec<String>,
    pub prefixes: Vec<String>,
}
crate::message!(
    ListParametersResult,
    "rcl_interfaces/msg/ListParametersResult",
    "interfaces/rcl_interfaces/msg/ListParametersResult.msg"
);

/// `rcl_interfaces/msg/ParameterEvent` (on `/parameter_events`).
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq, Default)]
pub struct ParameterEvent {
    pub stamp: Time,
    /// Fully qualified name of the node.
    pub node: String,
    pub new_parameters: Vec<Parameter>,
    pub changed_parameters: Vec<Parameter>,
    pub deleted_parameters: Vec<Parameter>,
}
crate::message!(
    ParameterEvent,
    "rcl_interfaces/msg/ParameterEvent",
    "interfaces/rcl_interfaces/msg/ParameterEvent.msg"
);

/// `rcl_interfaces/srv/ListParameters` request.
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq, Default)]
pub struct ListParametersRequest {
    pub prefixes: Vec<String>,
    pub depth: u64,
}

impl ListParametersRequest {
    /// `depth` that lists every level.
    pub const DEPTH_RECURSIVE: u64 = 0;
}

/// `rcl_interfaces/srv/ListParameters` response.
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq, Default)]
pub struct ListParametersResponse {
    pub result: ListParametersResult,
}

/// `rcl_interfaces/srv/GetParameters` request.
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq, Default)]
pub struct GetParametersRequest {
    pub names: Vec<String>,
}

/// `rcl_interfaces/srv/GetParameters` response: one value per requested name.
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq, Default)]
pub struct GetParametersResponse {
    pub values: Vec<ParameterValue>,
}

/// `rcl_interfaces/srv/GetParameterTypes` request.
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq, Default)]
pub struct GetParameterTypesRequest {
    pub names: Vec<String>,
}

/// `rcl_interfaces/srv/GetParameterTypes` response: one [`ParameterType`] code per name.
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq, Default)]
pub struct GetParameterTypesResponse {
    pub types: Bytes,
}

/// `rcl_interfaces/srv/DescribeParameters` request.
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq, Default)]
pub struct DescribeParametersRequest {
    pub names: Vec<String>,
}

/// `rcl_interfaces/srv/DescribeParameters` response: one descriptor per requested name.
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq, Default)]
pub struct DescribeParametersResponse {
    pub descriptors: Vec<ParameterDescriptor>,
}

/// `rcl_interfaces/srv/SetParameters` request.
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq, Default)]
pub struct SetParametersRequest {
    pub parameters: Vec<Parameter>,
}

/// `rcl_interfaces/srv/SetParameters` response: one result per parameter.
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq, Default)]
pub struct SetParametersResponse {
    pub results: Vec<SetParametersResult>,
}

/// `rcl_interfaces/srv/SetParametersAtomically` request.
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq, Default)]
pub struct SetParametersAtomicallyRequest {
    pub parameters: Vec<Parameter>,
}

/// `rcl_interfaces/srv/SetParametersAtomically` response: one result for the whole set.
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq, Default)]
pub struct SetParametersAtomicallyResponse {
    pub result: SetParametersResult,
}

/// The service types (markers implementing [`crate::Service`]).
pub mod srv {
    pub use super::{
        DescribeParametersRequest, DescribeParametersResponse, GetParameterTypesRequest, GetParameterTypesResponse,
        GetParametersRequest, GetParametersResponse, ListParametersRequest, ListParametersResponse,
        SetParametersAtomicallyRequest, SetParametersAtomicallyResponse, SetParametersRequest, SetParametersResponse,
    };

    /// `rcl_interfaces/srv/ListParameters`
    #[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
    pub struct ListParameters;
    crate::service!(
        ListParameters,
        ListParametersRequest,
        ListParametersResponse,
        "rcl_interfaces/srv/ListParameters",
        "interfaces/rcl_interfaces/srv/ListParameters.srv"
    );

    /// `rcl_interfaces/srv/GetParameters`
    #[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
    pub struct GetParameters;
    crate::service!(
        GetParameters,
        GetParametersRequest,
        GetParametersResponse,
        "rcl_interfaces/srv/GetParameters",
        "interfaces/rcl_interfaces/srv/GetParameters.srv"
    );

    /// `rcl_interfaces/srv/GetParameterTypes`
    #[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
    pub struct GetParameterTypes;
    crate::service!(
        GetParameterTypes,
        GetParameterTypesRequest,
        GetParameterTypesResponse,
        "rcl_interfaces/srv/GetParameterTypes",
        "interfaces/rcl_interfaces/srv/GetParameterTypes.srv"
    );

    /// `rcl_interfaces/srv/DescribeParameters`
    #[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
    pub struct DescribeParameters;
    crate::service!(
        DescribeParameters,
        DescribeParametersRequest,
        DescribeParametersResponse,
        "rcl_interfaces/srv/DescribeParameters",
        "interfaces/rcl_interfaces/srv/DescribeParameters.srv"
    );

    /// `rcl_interfaces/srv/SetParameters`
    #[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
    pub struct SetParameters;
    crate::service!(
        SetParameters,
        SetParametersRequest,
        SetParametersResponse,
        "rcl_interfaces/srv/SetParameters",
        "interfaces/rcl_interfaces/srv/SetParameters.srv"
    );

    /// `rcl_interfaces/srv/SetParametersAtomically`
    #[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
    pub struct SetParametersAtomically;
    crate::service!(
        SetParametersAtomically,
        SetParametersAtomicallyRequest,
        SetParametersAtomicallyResponse,
        "rcl_interfaces/srv/SetParametersAtomically",
        "interfaces/rcl_interfaces/srv/SetParametersAtomically.srv"
    );
}
