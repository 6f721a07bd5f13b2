//! `std_srvs`: Trigger.

use serde::{Deserialize, Serialize};

/// `std_srvs/srv/Trigger_Request`. ROS IDL gives empty structures one placeholder byte.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct TriggerRequest {
    pub structure_needs_at_least_one_member: u8,
}

/// `std_srvs/srv/Trigger_Response`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct TriggerResponse {
    pub success: bool,
    pub message: String,
}

crate::ros_message! {
    TriggerRequest => "std_srvs/srv/Trigger_Request",
    TriggerResponse => "std_srvs/srv/Trigger_Response",
}

crate::ros_service! {
    Trigger { TriggerRequest, TriggerResponse } => "std_srvs/srv/Trigger",
}
