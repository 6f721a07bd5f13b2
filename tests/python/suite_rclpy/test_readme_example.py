# The README's "Testing from rclpy" example (README.md shows this test).
from sensor_msgs.msg import JointState

from limbact_testing.fixtures import *  # noqa: F401,F403  ros, graph, plant, …


def test_my_gain_change(ros, graph):
    graph.node("plant_sim", "/elbow", {"time_mode": "realtime", "mechanics": "rigid"})
    graph.node("torque_controller", "/elbow", {"time_mode": "realtime"})
    node = "/elbow/torque_controller"
    graph.wait_up(ros)                                # fails the test if a node never shows up
    assert ros.get(node, "seha_pi.p") == 0.5
    assert ros.set(node, "seha_pi.p", 0.8).successful
    assert ros.get(node, "seha_pi.p") == 0.8
    refused = ros.set(node, "seha_pi.p", 11.0)
    assert not refused.successful and "outside [0.0, 10.0]" in refused.reason
    states = ros.samples("/elbow/joint_states", JointState, count=10)
    assert list(states[-1].name) == ["elbow_actuator", "elbow_load"]
