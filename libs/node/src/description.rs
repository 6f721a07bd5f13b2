//! `robot_description` (std_msgs/String, reliable, transient local, depth 1, as
//! robot_state_publisher publishes it): the URDF of `limbact_description` made from the node's own
//! plant and safety parameters and its `joint_prefix`, published once when the node's
//! `publish_robot_description` parameter is true. plant_sim and joint_driver call [`publish`].

use limbact_hydraulics::PlantParams;
use limbact_msgs::std_msgs::StringMsg;
use limbact_ros::qos::TopicQos;
use limbact_ros::spec::ParamSpec;
use limbact_ros::RosNode;
use limbact_safety::GuardParams;
use ros2_client::Publisher;

pub const PARAM: &str = "publish_robot_description";
pub const TOPIC: &str = "robot_description";

/// The parameter that asks for it (read-only: the description is published once).
pub fn spec() -> ParamSpec {
    ParamSpec::bool(PARAM, false).read_only().describe(
        "publish the URDF made from these parameters on robot_description (latched, as robot_state_publisher)",
    )
}

#[derive(Debug, thiserror::Error)]
pub enum DescriptionError {
    #[error("robot_description: {0}")]
    Urdf(#[from] limbact_description::DescriptionError),
    #[error("robot_description: {0}")]
    Node(#[from] limbact_ros::NodeError),
    #[error("robot_description: parameter: {0}")]
    Param(String),
    #[error("robot_description: publishing: {0}")]
    Publish(String),
}

/// Publishes the description if the node's parameters ask for it; the publisher must live as long
/// as the node (a late subscriber gets the message from it).
pub fn publish(
    node: &mut RosNode,
    plant: &PlantParams,
    guard: &GuardParams,
) -> Result<Option<Publisher<StringMsg>>, DescriptionError> {
    let params = node.params().clone();
    if !params
        .bool(PARAM)
        .map_err(|e| DescriptionError::Param(e.to_string()))?
    {
        return Ok(None);
    }
    let prefix = params
        .str("joint_prefix")
        .map_err(|e| DescriptionError::Param(e.to_string()))?;
    let urdf = limbact_description::elbow_urdf(plant, guard, &prefix)?;
    let publisher = node.publisher::<StringMsg>(TOPIC, TopicQos::Latched)?;
    publisher
        .publish(StringMsg { data: urdf })
        .map_err(|e| DescriptionError::Publish(format!("{e:?}")))?;
    Ok(Some(publisher))
}

/// [`publish`] for the hardware driver, which has no plant model: the reference plant's figures
/// with the driver's own V_r (`actuator.displacement_m3_per_rad`) and its `safety.*` limits.
pub fn publish_for_driver(
    node: &mut RosNode,
    displacement_m3_per_rad: f64,
) -> Result<Option<Publisher<StringMsg>>, DescriptionError> {
    let guard = node
        .params()
        .values()
        .deserialize_group::<GuardParams>("safety")
        .map_err(|e| DescriptionError::Param(e.to_string()))?;
    let mut plant = PlantParams::default();
    plant.actuator.displacement_m3_per_rad = displacement_m3_per_rad;
    publish(node, &plant, &guard)
}
