"""The real node executables as an rclpy/ros2cli user sees them (Cyclone DDS style): nodes found,
topics listed with their ROS types, joint states echoed, a controller gain changed and a bad value
refused with its reason."""

from __future__ import annotations

import os
import pathlib
import subprocess
import time

import pytest

from conftest import DOMAIN_ID, REPO
from cyclonedds.core import Policy

from ros2_harness import DOUBLE, DiagnosticArray, JointState, ParamClient, double, string, wait_until


def node_binary(name: str) -> pathlib.Path:
    candidates = []
    if os.environ.get("LIMBACT_BIN_DIR"):
        candidates.append(pathlib.Path(os.environ["LIMBACT_BIN_DIR"]) / name)
    candidates.append(REPO / "target" / "release" / name)
    for c in candidates:
        if c.is_file():
            return c
    raise pytest.UsageError(f"{name} not built; run: cargo build --release --workspace (looked in {', '.join(map(str, candidates))})")


@pytest.fixture(scope="module")
def elbow_graph():
    env = dict(os.environ, ROS_DOMAIN_ID=str(DOMAIN_ID))
    params = REPO / "params"
    procs = [
        subprocess.Popen([str(node_binary("plant_sim")), "--ros-args", "--params-file", str(params / "plant_sim.yaml"),
                          "-r", "__ns:=/elbow", "-p", "time_mode:=realtime", "-p", "mechanics:=rigid"],
                         stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=env),
        subprocess.Popen([str(node_binary("torque_controller")), "--ros-args", "--params-file",
                          str(params / "torque_controller.yaml"), "-r", "__ns:=/elbow", "-p", "time_mode:=realtime"],
                         stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=env),
    ]
    time.sleep(0.5)
    for p in procs:
        assert p.poll() is None, f"node exited: {p.stderr.read() if p.stderr else ''}"
    yield procs
    for p in procs:
        p.terminate()
        try:
            p.wait(timeout=5)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait(timeout=5)


def test_the_nodes_are_found_with_their_namespace(elbow_graph, graph):
    found = wait_until(lambda: {("/elbow", "plant_sim"), ("/elbow", "torque_controller")} <= set(graph.nodes()) or None, 15.0)
    assert found, f"nodes seen: {graph.nodes()}"


def test_topics_have_the_right_ros_types(elbow_graph, graph):
    expected = {
        "/elbow/joint_states": "sensor_msgs/msg/JointState",
        "/elbow/chamber_a/pressure": "sensor_msgs/msg/FluidPressure",
        "/elbow/chamber_b/pressure": "sensor_msgs/msg/FluidPressure",
        "/elbow/supply/pressure": "sensor_msgs/msg/FluidPressure",
        "/elbow/hydraulic_state": "limbact_interfaces/msg/HydraulicState",
        "/elbow/torque_controller/state": "limbact_interfaces/msg/TorqueControllerState",
        "/diagnostics": "diagnostic_msgs/msg/DiagnosticArray",
        "/rosout": "rcl_interfaces/msg/Log",
    }
    def all_seen():
        t = graph.topics()
        return all(expected[n] in t.get(n, set()) for n in expected) or None
    assert wait_until(all_seen, 15.0), f"topics seen: {graph.topics()}"


def test_joint_states_are_echoed_with_both_joints(elbow_graph, graph):
    msgs = graph.echo("/elbow/joint_states", JointState, timeout_s=10.0)
    assert msgs, "no joint_states"
    m = msgs[0]
    assert list(m.name) == ["elbow_actuator", "elbow_load"]
    assert len(m.position) == 2 and len(m.velocity) == 2 and len(m.effort) == 2


def test_realtime_streams_are_best_effort_and_echo_adapts(elbow_graph, graph):
    """Decision 0008: in realtime no publisher may wait for a subscriber, so the streams are
    offered best effort. `ros2 topic echo` (no QoS given) adapts and receives; a reader that
    insists on reliable does not match, and the plant is not slowed by it."""
    for topic in ["/elbow/joint_states", "/elbow/chamber_a/pressure", "/elbow/valve_command"]:
        offered = wait_until(lambda: graph.offered_qos(topic), 15.0)
        assert offered, f"no publisher of {topic}"
        assert all(isinstance(q[Policy.Reliability], type(Policy.Reliability.BestEffort)) for q in offered), (topic, offered)
    assert graph.echo("/elbow/joint_states", JointState, timeout_s=10.0), "the adapted echo receives"
    assert graph.echo("/elbow/joint_states", JointState, timeout_s=10.0, reliable=False), "sensor-data QoS receives"
    assert not graph.echo("/elbow/joint_states", JointState, timeout_s=2.0, reliable=True), \
        "a reliable-only reader cannot match a best-effort stream"
    # /diagnostics stays reliable: a default echo asks for reliable there
    offered = wait_until(lambda: graph.offered_qos("/diagnostics"), 15.0)
    assert offered and all(not isinstance(q[Policy.Reliability], type(Policy.Reliability.BestEffort)) for q in offered)


def read_policy(pid: int, tid: int) -> int:
    """The kernel's scheduling policy of a thread (/proc/PID/task/TID/stat field 41): 0 other, 1 FIFO."""
    stat = pathlib.Path(f"/proc/{pid}/task/{tid}/stat").read_text()
    return int(stat.rsplit(")", 1)[1].split()[38])


def test_realtime_nodes_report_their_scheduling_and_the_kernel_agrees(elbow_graph, graph):
    """thread_priority (default 50): every thread of a realtime node at SCHED_FIFO 50, or, where the
    system refuses, the normal scheduler and the refusal in /diagnostics."""
    def scheduling():
        for arr in graph.echo("/diagnostics", DiagnosticArray, timeout_s=3.0, count=4):
            for st in arr.status:
                if st.name == "plant_sim: actuator":
                    values = {kv.key: kv.value for kv in st.values}
                    if "scheduling" in values:
                        return values["scheduling"]
        return None
    said = wait_until(scheduling, 20.0, period_s=0.1)
    assert said, "the plant's /diagnostics carry its scheduling"
    plant = elbow_graph[0]
    policies = {read_policy(plant.pid, int(t.name)) for t in pathlib.Path(f"/proc/{plant.pid}/task").iterdir()}
    if said == "SCHED_FIFO 50":
        assert policies == {1}, f"every plant thread at SCHED_FIFO: {policies}"
    else:
        assert said.startswith("SCHED_OTHER (SCHED_FIFO 50 refused: "), said
        assert policies == {0}, policies
        print(f"FIGURE realtime scheduling refused here: {said}")


def describe_text(node: str, name: str, d) -> str:
    """`ros2 param describe NODE NAME` as the Jazzy CLI prints it."""
    types = {1: "boolean", 2: "integer", 3: "double", 4: "string", 8: "double array"}
    lines = [f"Parameter name: {name}", f"  Type: {types.get(d.type, d.type)}", f"  Description: {d.description}", "  Constraints:"]
    if d.read_only:
        lines.append("    Read only: true")
    for r in d.floating_point_range:
        lines += [f"    Min value: {r.from_value}", f"    Max value: {r.to_value}"]
    if d.additional_constraints:
        lines.append(f"    {d.additional_constraints}")
    return "\n".join(lines)


def test_ros2_param_describe_shows_description_unit_range_and_choices(elbow_graph, graph):
    """What the doc comment and #[param(unit, min, max)] of TorqueControllerParams.seha_pi / PidGains.p
    and the serde names of TorqueMode say, as rmw_cyclonedds asks for it."""
    p = ParamClient(graph, "/elbow/torque_controller", timeout_s=15.0)
    gain, mode, period = p.describe("seha_pi.p", "mode", "period_s")
    print("\n$ ros2 param describe /elbow/torque_controller seha_pi.p mode\n"
          + describe_text("/elbow/torque_controller", "seha_pi.p", gain) + "\n"
          + describe_text("/elbow/torque_controller", "mode", mode))
    assert gain.type == DOUBLE
    assert gain.description == "proportional gain [V/(N·m)]", gain.description
    assert [(r.from_value, r.to_value) for r in gain.floating_point_range] == [(0.0, 10.0)]
    assert not gain.read_only
    assert "one of: seha_pi, mb, mb_feedforward" in mode.additional_constraints, mode.additional_constraints
    assert "a switch resets the integrators" in mode.description and not mode.read_only
    assert period.read_only and period.description == "controller period T [s]"
    r = p.set(double("seha_pi.p", 11.0))
    assert not r[0].successful and "outside [0.0, 10.0] V/(N·m)" in r[0].reason, r[0].reason


def test_a_gain_is_changed_and_a_bad_value_refused(elbow_graph, graph):
    p = ParamClient(graph, "/elbow/torque_controller", timeout_s=15.0)
    names = set(p.list().names)
    assert {"mode", "seha_pi.p", "mb.pressure_pi.p", "mb.model.bulk_modulus_pa", "time_mode", "use_sim_time"} <= names
    before = p.get("mb.pressure_pi.p")[0]
    assert before.type == DOUBLE and before.double_value == 40.0
    r = p.set(double("mb.pressure_pi.p", 30.0))
    assert r[0].successful, r[0].reason
    assert p.get("mb.pressure_pi.p")[0].double_value == 30.0
    r = p.set(double("mb.pressure_pi.p", -1.0))
    assert not r[0].successful and "mb.pressure_pi.p" in r[0].reason
    r = p.set(string("mode", "turbo"))
    assert not r[0].successful and "mode" in r[0].reason
    assert p.get("mb.pressure_pi.p")[0].double_value == 30.0, "a refused set changes nothing"
    plant = ParamClient(graph, "/elbow/plant_sim", timeout_s=15.0)
    r = plant.set(double("supply_pressure_pa", 1.0e7))
    assert not r[0].successful and "read-only" in r[0].reason
    d = plant.describe("supply_pressure_pa")[0]
    assert d.read_only and "supply" in d.description
