//! What the limbact nodes share, so that each node's `main.rs` stays a thin shell: topic names
//! ([`topics`]), conversions between the libraries' types and ROS messages ([`convert`]),
//! simulation stamps ([`stamps`]), parameter specs generated from the libraries' parameter structs
//! ([`spec`]), and the one runner ([`runner`]) that puts a core of `limbact_cores` on DDS.

pub mod convert;
pub mod description;
pub mod shutdown;
pub mod spec;
pub mod stamps;

use limbact_ros::qos::TopicQos;

/// Relative topic and service names (resolved under the node's namespace, so `/elbow/joint_states`).
pub mod topics {
    pub const JOINT_STATES: &str = "joint_states";
    /// the simulator's time in lockstep (`rosgraph_msgs/msg/Clock`)
    pub const CLOCK: &str = "/clock";
    pub const CHAMBER_A_PRESSURE: &str = "chamber_a/pressure";
    pub const CHAMBER_B_PRESSURE: &str = "chamber_b/pressure";
    pub const SUPPLY_PRESSURE: &str = "supply/pressure";
    pub const HYDRAULIC_STATE: &str = "hydraulic_state";
    pub const VALVE_COMMAND: &str = "valve_command";
    pub const TORQUE_REFERENCE: &str = "torque_reference";
    pub const POSITION_REFERENCE: &str = "position_reference";
    /// the cuff sensor's interaction torque (plant `load: arm`, `limbact_interfaces/InteractionTorque`)
    pub const INTERACTION_TORQUE: &str = "interaction_torque";
    /// the simulated arm's truth (plant `load: arm`, `limbact_interfaces/ArmState`)
    pub const ARM_STATE: &str = "arm_state";
    /// the diagnostic controller's command (`limbact_interfaces/DiagnosticCommand`)
    pub const DIAGNOSTIC_COMMAND: &str = "diagnostic_command";
    /// the diagnostic controller's state as the scenario records it
    pub const DIAGNOSTIC_CONTROLLER_STATE: &str = "diagnostic_controller/state";
    /// latched e-stop input (std_msgs/Bool, transient local)
    pub const ESTOP: &str = "estop";
    /// private: `/elbow/torque_controller/state`
    pub const CONTROLLER_STATE: &str = "~/state";
    /// the torque controller's state as the position controller reads it (anti-windup across the
    /// cascade, decision 0013): `/elbow/torque_controller/state`
    pub const TORQUE_CONTROLLER_STATE: &str = "torque_controller/state";
    /// the position controller's state as the scenario records it:
    /// `/elbow/position_controller/state`
    pub const POSITION_CONTROLLER_STATE: &str = "position_controller/state";
    /// private reset service (`std_srvs/srv/Trigger`)
    pub const RESET: &str = "~/reset";
    /// `header.frame_id` of a controller's last output before it stops answering (deactivate,
    /// shutdown, SIGINT/SIGTERM): 0 V or 0 N·m, stamped; the plant or driver holds the safe state
    /// after it without latching a command timeout (a controlled stop, decision 0010). Every other
    /// command has an empty `frame_id`.
    pub const CONTROLLED_STOP_FRAME_ID: &str = "controlled_stop";
    /// joint names in `joint_states`
    pub const ACTUATOR_JOINT: &str = "actuator";
    pub const LOAD_JOINT: &str = "load";
}

/// How a node paces itself (parameter `time_mode` of every node).
#[derive(
    Debug,
    Clone,
    Copy,
    PartialEq,
    Eq,
    serde::Serialize,
    serde::Deserialize,
    limbact_param_doc::ParamDoc,
)]
#[serde(rename_all = "snake_case")]
pub enum TimeMode {
    /// Simulation: the plant advances one period only when the commands for the current period
    /// have arrived; every node acts on the stamp of the period. Deterministic.
    Lockstep,
    /// Wall clock: the plant ticks at 1/period and applies the latest command.
    Realtime,
}

impl TimeMode {
    /// QoS of the state, command and reference publishers (decision 0008): reliable in
    /// lockstep, where a slow recorder may slow the simulation but must lose nothing; best effort
    /// in realtime, where no subscriber may make the 1 kHz loop wait.
    pub fn stream_publisher_qos(self) -> TopicQos {
        match self {
            Self::Lockstep => TopicQos::StatePublisher,
            Self::Realtime => TopicQos::RealtimePublisher,
        }
    }

    /// QoS of a control loop's inputs: every sample in lockstep (the plant waits for them), the
    /// newest in realtime.
    pub fn control_input_qos(self) -> TopicQos {
        match self {
            Self::Lockstep => TopicQos::RecorderSubscription,
            Self::Realtime => TopicQos::ControlSubscription,
        }
    }

    /// QoS of a recorder or monitor of the streams: reliable in lockstep, best effort (the only
    /// kind that matches a realtime stream) in realtime.
    pub fn recorder_qos(self) -> TopicQos {
        match self {
            Self::Lockstep => TopicQos::RecorderSubscription,
            Self::Realtime => TopicQos::MonitorSubscription,
        }
    }
}

/// The node-level `time_mode` parameter, shared by every node; its choices are [`TimeMode`]'s.
pub fn time_mode_spec() -> limbact_ros::spec::ParamSpec {
    use limbact_param_doc::ParamChoice;
    let choices = TimeMode::choices();
    let choices: Vec<&str> = choices.iter().map(String::as_str).collect();
    limbact_ros::spec::ParamSpec::string("time_mode", TimeMode::Lockstep.to_string())
        .choices(&choices)
        .describe("lockstep: simulation stepped by the plant, deterministic; realtime: 1 kHz wall-clock timer")
}

pub mod lifecycle;
pub mod realtime;
pub mod reset;
pub mod runner;
/// The realtime tick logic lives with the plant core (no DDS, no threads); re-exported here.
pub use limbact_cores::tick;
