//! ROS 2 message types used by limbact, as plain Rust structs that serialize to the exact bytes
//! rclpy/rclcpp put on the wire (plain CDR, XCDR1, little-endian, 4-byte encapsulation header).
//!
//! * Standard packages: [`builtin_interfaces`], [`std_msgs`], [`sensor_msgs`], [`rosgraph_msgs`],
//!   [`diagnostic_msgs`], [`rcl_interfaces`] (parameters, services, `Log`), [`std_srvs`],
//!   [`lifecycle_msgs`], [`action_msgs`], [`geometry_msgs`], [`trajectory_msgs`], [`control_msgs`] (Jazzy's
//!   joint trajectory controller interface).
//! * The project's own package [`limbact_interfaces`], whose ROS IDL lives in
//!   `msgs/limbact_interfaces/msg/*.msg` (build it with colcon to use it from rclpy or rclcpp).
//!
//! Field order is the wire format: every struct lists its fields exactly in the order of the
//! ROS definition. Each type names its ROS type through [`RosMessage::ROS_TYPE`]
//! (`pkg/msg/Name`), from which the DDS type name (`pkg::msg::dds_::Name_`) is derived.
//!
//! The wire contract has its own version (the crate version): change it when a type changes.

pub mod action_msgs;
pub mod builtin_interfaces;
pub mod cdr;
pub mod control_msgs;
pub mod diagnostic_msgs;
pub mod geometry_msgs;
pub mod lifecycle_msgs;
pub mod limbact_interfaces;
pub mod rcl_interfaces;
pub mod rosgraph_msgs;
pub mod sensor_msgs;
pub mod std_msgs;
pub mod std_srvs;
pub mod trajectory_msgs;

/// A ROS 2 message type with its ROS name.
pub trait RosMessage: ros2_client::Message + Clone + std::fmt::Debug + Send + 'static {
    /// Full ROS type name as `ros2 topic list -t` prints it, e.g. `sensor_msgs/msg/JointState`.
    /// For service parts: `rcl_interfaces/srv/GetParameters_Request`.
    const ROS_TYPE: &'static str;

    /// `(package, "msg" | "srv", name)` split out of [`Self::ROS_TYPE`].
    fn ros_type_parts() -> (&'static str, &'static str, &'static str) {
        split_ros_type(Self::ROS_TYPE)
    }

    /// The DDS type name used by the ROS 2 RMWs, e.g. `sensor_msgs::msg::dds_::JointState_`.
    fn dds_type_name() -> String {
        let (pkg, kind, name) = Self::ros_type_parts();
        format!("{pkg}::{kind}::dds_::{name}_")
    }
}

/// A ROS 2 service type: its name and its request and response messages.
pub trait RosService {
    /// e.g. `rcl_interfaces/srv/GetParameters`.
    const ROS_TYPE: &'static str;
    type Request: RosMessage;
    type Response: RosMessage;
}

/// Splits `pkg/msg/Name` into its three parts. A malformed constant (a programming error in this
/// crate, checked by its tests) yields empty parts rather than a panic.
pub fn split_ros_type(full: &'static str) -> (&'static str, &'static str, &'static str) {
    let mut parts = full.splitn(3, '/');
    let pkg = parts.next().unwrap_or("");
    let kind = parts.next().unwrap_or("");
    let name = parts.next().unwrap_or("");
    (pkg, kind, name)
}

/// Implements [`RosMessage`] and ros2-client's marker trait for a list of types.
macro_rules! ros_message {
    ($($ty:ty => $name:literal),* $(,)?) => {
        $(
            impl $crate::RosMessage for $ty {
                const ROS_TYPE: &'static str = $name;
            }
            impl ros2_client::Message for $ty {}
        )*
    };
}
pub(crate) use ros_message;

/// Implements [`RosService`] for service marker types.
macro_rules! ros_service {
    ($($srv:ident { $req:ty, $resp:ty } => $name:literal),* $(,)?) => {
        $(
            #[doc = concat!("The service `", $name, "`.")]
            #[derive(Debug, Clone, Copy)]
            pub struct $srv;
            impl $crate::RosService for $srv {
                const ROS_TYPE: &'static str = $name;
                type Request = $req;
                type Response = $resp;
            }
        )*
    };
}
pub(crate) use ros_service;
