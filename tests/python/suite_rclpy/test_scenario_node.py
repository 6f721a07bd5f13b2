"""The scenario node's interface from rclpy while it runs experiments on a lockstep graph
(issue 22, item 2): graph entry, parameter services, references published, state subscribed,
QoS (lockstep: reliable), parameters listed and described; /clock of the lockstep plant."""

from __future__ import annotations

import tempfile

from rclpy.qos import QoSCompatibility, QoSProfile, ReliabilityPolicy, qos_check_compatible
from rosgraph_msgs.msg import Clock

from limbact_testing.processes import Graph
from limbact_testing.ros import PARAMETER_SERVICES, wait_until

NS = "/sn"
LI = "limbact_interfaces/msg/"


def test_the_scenario_node_while_it_runs(ros, check):
    node = f"{NS}/scenario"
    g = Graph()
    with tempfile.TemporaryDirectory() as out:
        try:
            g.loop(NS, "lockstep", plant={})
            g.wait_up(ros)
            # a 30 s step: the checks below take a few seconds and must all see the node while it
            # runs. The scenario is fast (issue 25: 2.2-2.7x real time in lockstep here, the
            # whole 0.3 s quick matrix in about 2 s), so a 3 s step ended before they did
            sc = g.start("scenario", ["--out", out, "--quick", "--only", "T-MB-5,P-MB-50", "--step-duration-s", "30",
                                      "--no-report", "--no-diagnostic", "--ros-args", "-r", f"__ns:={NS}"])
            want = {f"{node}/{s}" for s in PARAMETER_SERVICES}
            services = wait_until(lambda: want <= set(s := ros.services_of(node)) and s, 15.0)
            check(node, services and set(services) == want, f"services {sorted(ros.services_of(node))}")
            pubs = ros.publishers_of(node)
            for topic, ty in {f"{NS}/position_reference": LI + "PositionReference",
                              f"{NS}/torque_reference": LI + "TorqueReference",
                              "/diagnostics": "diagnostic_msgs/msg/DiagnosticArray", "/rosout": "rcl_interfaces/msg/Log",
                              "/parameter_events": "rcl_interfaces/msg/ParameterEvent"}.items():
                check(node, pubs.get(topic) == [ty], f"publisher {topic}: {pubs.get(topic)}")
            subs = ros.subscriptions_of(node)
            for topic, ty in {f"{NS}/joint_states": "sensor_msgs/msg/JointState",
                              f"{NS}/hydraulic_state": LI + "HydraulicState", f"{NS}/valve_command": LI + "ValveCommand",
                              f"{NS}/torque_controller/state": LI + "TorqueControllerState",
                              f"{NS}/position_controller/state": LI + "PositionControllerState",
                              "/clock": "rosgraph_msgs/msg/Clock"}.items():
                check(node, subs.get(topic) == [ty], f"subscription {topic}: {subs.get(topic)}")
            infos = [i for i in ros.node.get_publishers_info_by_topic(f"{NS}/position_reference") if i.node_name == "scenario"]
            check(node, infos and infos[0].qos_profile.reliability == ReliabilityPolicy.RELIABLE, "lockstep references reliable")
            check(node, qos_check_compatible(infos[0].qos_profile, QoSProfile(depth=10))[0] != QoSCompatibility.ERROR)
            names = list(ros.list_parameters(node).names)
            check(node, "use_sim_time" in names, names)
            check(node, len(ros.describe(node, names)) == len(names))
            # the lockstep plant re-publishes its current period while it waits (e.g. before the
            # scenario's first reference, later under load): read until /clock has moved on
            clocks = ros.collect("/clock", Clock, count=5000, timeout_s=20.0,
                                 until=lambda ms: (ms[-1].clock.sec, ms[-1].clock.nanosec) != (ms[0].clock.sec, ms[0].clock.nanosec))
            t = [c.clock.sec * 1_000_000_000 + c.clock.nanosec for _, c in clocks]
            check(f"{NS}/plant_sim", t == sorted(t) and t[-1] > t[0], f"/clock advances in lockstep: {len(t)} samples, {sorted(set(t))[:8]}")
            check(node, sc.alive(), "the checks above ran while the scenario ran (it had ended before they did)")
            check(node, sc.popen.wait(timeout=120) == 0, sc.log_text()[-2000:])
        finally:
            g.close()
