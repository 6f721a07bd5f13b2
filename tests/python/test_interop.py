"""The demo node (built on limbact_ros) driven the way rclpy / ros2cli under rmw_cyclonedds would."""

from __future__ import annotations

import json
import pathlib
import subprocess

import pytest

from conftest import REPO, DemoNode, example_binary
from ros2_harness import (DOUBLE, STRING, INTEGER, Clock, DiagnosticArray, HydraulicState, JointState, ParamClient, ValveCommand,
                          ParameterEvent, RosGraph, double, string, wait_until)

NODE = "/elbow/demo_node"


def test_demo_node_is_found_by_name_and_namespace(demo, graph):
    assert demo.name == NODE
    found = wait_until(lambda: ("/elbow", "demo_node") in graph.nodes(), 15)
    assert found, f"nodes seen: {graph.nodes()}"


def test_topics_are_listed_with_their_ros_types(demo, graph):
    want = {
        "/sim/joint_states": "sensor_msgs/msg/JointState",  # remapped from joint_states
        f"{NODE}/hydraulic_state": "limbact_interfaces/msg/HydraulicState",  # ~/hydraulic_state
        "/clock": "rosgraph_msgs/msg/Clock",
        "/diagnostics": "diagnostic_msgs/msg/DiagnosticArray",
        "/rosout": "rcl_interfaces/msg/Log",
        "/parameter_events": "rcl_interfaces/msg/ParameterEvent",
    }
    ok = wait_until(lambda: all(ty in graph.topics().get(name, set()) for name, ty in want.items()), 15)
    assert ok, f"topics seen: {graph.topics()}"


def test_echo_with_default_and_sensor_data_qos(demo, graph):
    reliable = graph.echo("/sim/joint_states", JointState, reliable=True)
    best_effort = graph.echo("/sim/joint_states", JointState, reliable=False)
    assert reliable and best_effort, "both a default (reliable) and a sensor-data (best-effort) reader receive"
    assert reliable[0].name == ["elbow"]
    assert reliable[0].header.frame_id == "elbow_link"
    state = graph.echo(f"{NODE}/hydraulic_state", HydraulicState)
    assert state and state[0].supply_pressure_pa == 7.0e6


def test_a_published_command_reaches_the_node(demo, graph):
    writer = graph.publisher("/elbow/valve_command", ValveCommand)
    topic = f"{NODE}/hydraulic_state"
    from cyclonedds.sub import DataReader
    from cyclonedds.topic import Topic
    from ros2_harness import qos
    reader = DataReader(graph.dp, Topic(graph.dp, "rt" + topic, HydraulicState), qos=qos(True, False, 10))

    def echoed():
        writer.write(ValveCommand(u_v=3.25))
        return any(s.valve_command_v == 3.25 for s in reader.take(N=50))

    assert wait_until(echoed, 15, period_s=0.05), "the node's hydraulic_state never showed the commanded 3.25 V"


def test_clock_and_diagnostics_arrive_with_the_right_types(demo, graph):
    clocks = graph.echo("/clock", Clock, reliable=False, count=2)
    assert len(clocks) == 2
    t0 = clocks[0].clock.sec * 1e9 + clocks[0].clock.nanosec
    t1 = clocks[1].clock.sec * 1e9 + clocks[1].clock.nanosec
    assert t1 > t0, "simulation time advances"
    diag = graph.echo("/diagnostics", DiagnosticArray)
    assert diag, "a DiagnosticArray arrived"
    status = diag[0].status[0]
    assert status.name == "demo_node: loop" and status.hardware_id == "elbow"
    assert {kv.key for kv in status.values} >= {"overruns", "mode"}


def test_parameters_list_get_set_refused_set_describe(demo, graph):
    p = ParamClient(graph, NODE)
    transcript = []
    listed = p.list()
    assert listed is not None, "list_parameters answered"
    transcript.append(f"$ ros2 param list {NODE}\n  " + "\n  ".join(listed.names))
    assert {"gain_v_per_nm", "limits.u_min_v", "limits.u_max_v", "rate_hz", "mode", "valve.underlap_m", "use_sim_time"} <= set(listed.names)
    assert set(listed.prefixes) == {"limits", "valve"}

    v = p.get("gain_v_per_nm")
    assert v[0].type == DOUBLE and v[0].double_value == 0.2, "-p gain_v_per_nm:=0.2 took effect"
    transcript.append(f"$ ros2 param get {NODE} gain_v_per_nm\nDouble value is: {v[0].double_value}")

    r = p.set(double("gain_v_per_nm", 1.5))
    assert r[0].successful, r[0].reason
    transcript.append(f"$ ros2 param set {NODE} gain_v_per_nm 1.5\nSet parameter successful")
    assert p.get("gain_v_per_nm")[0].double_value == 1.5

    r = p.set(double("gain_v_per_nm", 50.0))
    assert not r[0].successful
    assert r[0].reason == "parameter 'gain_v_per_nm' 50.0 is outside [0.0, 10.0] V/(N·m)"
    transcript.append(f"$ ros2 param set {NODE} gain_v_per_nm 50.0\nSetting parameter failed: {r[0].reason}")
    assert p.get("gain_v_per_nm")[0].double_value == 1.5, "a refused set leaves the value unchanged"

    r = p.set(string("gain_v_per_nm", "fast"))
    assert not r[0].successful and "is of type double, cannot be set to a string" in r[0].reason
    transcript.append(f"$ ros2 param set {NODE} gain_v_per_nm fast\nSetting parameter failed: {r[0].reason}")

    r = p.set(double("limits.u_min_v", 8.0), double("limits.u_max_v", 5.0))
    assert not any(x.successful for x in r)
    assert "must be below limits.u_max_v" in r[0].reason
    assert p.get("limits.u_min_v")[0].double_value == -10.0

    r = p.set(Parameter_int("rate_hz", 10))
    assert not r[0].successful and "read-only" in r[0].reason
    transcript.append(f"$ ros2 param set {NODE} rate_hz 10\nSetting parameter failed: {r[0].reason}")

    d = p.describe("gain_v_per_nm", "rate_hz")
    assert d[0].description == "proportional gain of the demo loop [V/(N·m)]"
    assert d[0].floating_point_range[0].from_value == 0.0 and d[0].floating_point_range[0].to_value == 10.0
    assert not d[0].read_only and d[1].read_only
    assert d[1].integer_range[0].to_value == 1000
    transcript.append(f"$ ros2 param describe {NODE} gain_v_per_nm\n  Type: double\n  Description: {d[0].description}\n"
                      f"  Constraints:\n    Min value: {d[0].floating_point_range[0].from_value}\n"
                      f"    Max value: {d[0].floating_point_range[0].to_value}")
    print("\n--- transcript (harness, rmw_cyclonedds style) ---\n" + "\n".join(transcript))


def Parameter_int(name: str, i: int):
    from ros2_harness import Parameter, ParameterValue
    return Parameter(name=name, value=ParameterValue(type=INTEGER, integer_value=i))


def test_a_trigger_service_is_served_cyclone_style(demo, graph):
    from ros2_harness import TriggerRequest, TriggerResponse
    first = graph.call(f"{NODE}/reset", TriggerRequest, TriggerResponse, TriggerRequest())
    second = graph.call(f"{NODE}/reset", TriggerRequest, TriggerResponse, TriggerRequest())
    assert first and second and first.success
    assert (first.message, second.message) == ("reset #1", "reset #2")


def test_fifty_calls_from_fresh_clients_all_get_answers(demo):
    answered = 0
    for i in range(50):
        # each call from a new participant, as each `ros2 param get` is a new process
        with RosGraph(23) as g:
            v = ParamClient(g, NODE, timeout_s=10.0).get("mode")
            if v is not None and v[0].type == STRING:
                answered += 1
    assert answered == 50


def test_parameter_events_are_published_on_set(demo, graph):
    from cyclonedds.sub import DataReader
    from cyclonedds.topic import Topic
    from ros2_harness import qos
    reader = DataReader(graph.dp, Topic(graph.dp, "rt/parameter_events", ParameterEvent), qos=qos(True, False, 1000))
    assert wait_until(lambda: reader.get_matched_publications(), 10)
    p = ParamClient(graph, NODE)
    assert p.set(string("mode", "pid"))[0].successful
    events = []
    ok = wait_until(lambda: events.extend(reader.take(N=100)) or any(
        e.node == NODE and any(c.name == "mode" and c.value.string_value == "pid" for c in e.changed_parameters) for e in events), 10)
    assert ok, f"events: {events}"


def test_params_file_namespace_node_remap_and_topic_remap_take_effect(tmp_path: pathlib.Path, graph):
    f = tmp_path / "params.yaml"
    f.write_text(
        "/**:\n  ros__parameters:\n    mode: idle\n    not_for_this_node: 1\n"
        "/lab/renamed:\n  ros__parameters:\n    gain_v_per_nm: 3.0\n    limits: {u_min_v: -5.0}\n"
        "    valve:\n      underlap_m: [1.0e-6, 2.0e-6, 3.0e-6, 4.0e-6]\n"
    )
    node = DemoNode("--ros-args", "-r", "__ns:=/lab", "-r", "__node:=renamed", "--params-file", str(f),
                    "-p", "limits.u_max_v:=4.0", "-r", "joint_states:=arm_joints")
    try:
        assert node.name == "/lab/renamed"
        assert wait_until(lambda: ("/lab", "renamed") in graph.nodes(), 15)
        p = ParamClient(graph, "/lab/renamed")
        v = p.get("gain_v_per_nm", "mode", "limits.u_min_v", "limits.u_max_v", "valve.underlap_m")
        assert v[0].double_value == 3.0 and v[1].string_value == "idle"
        assert v[2].double_value == -5.0 and v[3].double_value == 4.0
        assert list(v[4].double_array_value) == [1.0e-6, 2.0e-6, 3.0e-6, 4.0e-6]
        assert wait_until(lambda: "sensor_msgs/msg/JointState" in graph.topics().get("/lab/arm_joints", set()), 15)
    finally:
        node.stop()


def test_a_wrong_params_file_is_refused_with_file_key_and_reason(tmp_path: pathlib.Path):
    f = tmp_path / "bad.yaml"
    f.write_text("/demo_node:\n  ros__parameters:\n    gain_v_per_nm: fast\n")
    out = subprocess.run([str(example_binary("demo_node")), "--ros-args", "--params-file", str(f)],
                         capture_output=True, text=True, timeout=30)
    assert out.returncode != 0
    assert f"{f}: parameter 'gain_v_per_nm' is of type double, cannot be set to a string" in out.stderr


def test_project_message_bytes_equal_rosbags_serialisation():
    from rosbags.typesys import Stores, get_typestore, get_types_from_msg
    store = get_typestore(Stores.ROS2_JAZZY)
    msg_dir = REPO / "msgs" / "limbact_interfaces" / "msg"
    types = {}
    for f in sorted(msg_dir.glob("*.msg")):
        types.update(get_types_from_msg(f.read_text(), f"limbact_interfaces/msg/{f.stem}"))
    store.register(types)
    Time = store.types["builtin_interfaces/msg/Time"]
    Header = store.types["std_msgs/msg/Header"]
    header = {"stamp": {"sec": 3, "nanosec": 1000000}, "frame_id": "elbow_link"}
    # values for every field of each .msg file, so that a new field is covered without editing this test
    samples = {"float64": lambda i: (i + 1) * 0.375 - 2.0, "string": lambda i: f"mode{i}", "bool": lambda i: i % 2 == 0}
    cases = {}
    for f in sorted(msg_dir.glob("*.msg")):
        value = {}
        for i, line in enumerate(l.split("#")[0].strip() for l in f.read_text().splitlines()):
            if not line:
                continue
            ftype, fname = line.split()
            value[fname] = header if ftype == "std_msgs/Header" else samples[ftype](i)
        cases[f.stem] = value
    assert len(cases) >= 5
    lines = [json.dumps({"type": f"limbact_interfaces/msg/{n}", "value": v}) for n, v in cases.items()]
    out = subprocess.run([str(example_binary("cdr_tool"))], input="\n".join(lines) + "\n", capture_output=True, text=True, timeout=30)
    assert out.returncode == 0, out.stderr
    ours = out.stdout.split()
    assert len(ours) == len(cases)
    for (name, value), hex_ours in zip(cases.items(), ours):
        cls = store.types[f"limbact_interfaces/msg/{name}"]
        fields = dict(value)
        fields["header"] = Header(stamp=Time(**header["stamp"]), frame_id=header["frame_id"])
        theirs = bytes(store.serialize_cdr(cls(**fields), cls.__msgtype__)).hex()
        assert hex_ours == theirs, f"{name}: limbact_msgs {hex_ours} != rosbags {theirs}"


def test_harness_idl_matches_the_msg_files():
    """The harness's IdlStruct of each project message has the .msg file's fields, in order."""
    import dataclasses
    import ros2_harness
    msg_dir = REPO / "msgs" / "limbact_interfaces" / "msg"
    checked = 0
    for f in sorted(msg_dir.glob("*.msg")):
        cls = getattr(ros2_harness, f.stem, None)
        if cls is None:
            continue
        wanted = [l.split("#")[0].split()[1] for l in f.read_text().splitlines() if l.split("#")[0].strip()]
        assert [x.name for x in dataclasses.fields(cls)] == wanted, f.stem
        checked += 1
    assert checked >= 2, "ValveCommand and HydraulicState at least"


def test_the_example_params_file_is_current_and_accepted(graph):
    example = REPO / "libs" / "ros" / "examples" / "demo_node.params.yaml"
    printed = subprocess.run([str(example_binary("demo_node")), "--print-readme"], capture_output=True, text=True, timeout=30).stdout
    assert example.read_text() in printed, "regenerate demo_node.params.yaml from `demo_node --print-readme`"
    node = DemoNode("--ros-args", "-r", "__node:=from_example", "--params-file", str(example))
    try:
        v = ParamClient(graph, "/from_example").get("rate_hz", "valve.underlap_m")
        assert v[0].integer_value == 50 and list(v[1].double_array_value) == [5e-6] * 4
    finally:
        node.stop()


SERVICE_PARTS = {
    # rcl_interfaces/srv/*.srv and std_srvs/srv/Trigger.srv, request and response halves
    "rcl_interfaces/srv/GetParameters_Request": "string[] names",
    "rcl_interfaces/srv/GetParameters_Response": "rcl_interfaces/ParameterValue[] values",
    "rcl_interfaces/srv/GetParameterTypes_Request": "string[] names",
    "rcl_interfaces/srv/GetParameterTypes_Response": "uint8[] types",
    "rcl_interfaces/srv/SetParameters_Request": "rcl_interfaces/Parameter[] parameters",
    "rcl_interfaces/srv/SetParameters_Response": "rcl_interfaces/SetParametersResult[] results",
    "rcl_interfaces/srv/SetParametersAtomically_Request": "rcl_interfaces/Parameter[] parameters",
    "rcl_interfaces/srv/SetParametersAtomically_Response": "rcl_interfaces/SetParametersResult result",
    "rcl_interfaces/srv/ListParameters_Request": "string[] prefixes\nuint64 depth",
    "rcl_interfaces/srv/ListParameters_Response": "rcl_interfaces/ListParametersResult result",
    "rcl_interfaces/srv/DescribeParameters_Request": "string[] names",
    "rcl_interfaces/srv/DescribeParameters_Response": "rcl_interfaces/ParameterDescriptor[] descriptors",
    "std_srvs/srv/Trigger_Request": "uint8 structure_needs_at_least_one_member",
    "lifecycle_msgs/srv/ChangeState_Request": "lifecycle_msgs/Transition transition",
    "lifecycle_msgs/srv/ChangeState_Response": "bool success",
    "lifecycle_msgs/srv/GetState_Response": "lifecycle_msgs/State current_state",
    "lifecycle_msgs/srv/GetAvailableTransitions_Response": "lifecycle_msgs/TransitionDescription[] available_transitions",
    "std_srvs/srv/Trigger_Response": "bool success\nstring message",
}

STAMP = {"sec": 5, "nanosec": 250}


def pv(**fields):
    """A complete ParameterValue (elements of sequences get no defaults from cdr_tool)."""
    full = {"type": 0, "bool_value": False, "integer_value": 0, "double_value": 0.0, "string_value": "", "byte_array_value": [],
            "bool_array_value": [], "integer_array_value": [], "double_array_value": [], "string_array_value": []}
    full.update(fields)
    return full


def descriptor(**fields):
    full = {"name": "", "type": 0, "description": "", "additional_constraints": "", "read_only": False, "dynamic_typing": False,
            "floating_point_range": [], "integer_range": []}
    full.update(fields)
    return full


PV = pv(type=DOUBLE, double_value=0.5, double_array_value=[1.0, 2.5], string_array_value=["a", "bc"], byte_array_value=[1, 127])  # rosbags reads `byte` as int8
STANDARD_CASES = [
    ("builtin_interfaces/msg/Duration", {"sec": -1, "nanosec": 5}),
    ("sensor_msgs/msg/JointState", {"header": {"stamp": STAMP, "frame_id": "f"}, "name": ["a", "b"], "position": [0.1, 0.2],
                                    "velocity": [], "effort": [3.0]}),
    ("sensor_msgs/msg/FluidPressure", {"header": {"stamp": STAMP, "frame_id": "p_a"}, "fluid_pressure": 3.5e6, "variance": 1.0}),
    ("rosgraph_msgs/msg/Clock", {"clock": STAMP}),
    ("diagnostic_msgs/msg/DiagnosticArray", {"status": [{"level": 2, "name": "n: x", "message": "m", "hardware_id": "h",
                                                          "values": [{"key": "k", "value": "v"}]}]}),
    ("rcl_interfaces/msg/Log", {"stamp": STAMP, "level": 30, "name": "elbow.demo", "msg": "hello", "file": "a.rs",
                                "function": "f", "line": 42}),
    ("rcl_interfaces/msg/ParameterEvent", {"stamp": STAMP, "node": "/elbow/demo",
                                           "changed_parameters": [{"name": "kp", "value": PV}],
                                           "new_parameters": [{"name": "on", "value": pv(type=1, bool_value=True)}]}),
    ("rcl_interfaces/msg/ParameterDescriptor", {"name": "kp", "type": DOUBLE, "description": "d [V]", "additional_constraints": "c",
                                                "read_only": True, "floating_point_range": [{"from_value": 0.0, "to_value": 10.0, "step": 0.0}]}),
    ("rcl_interfaces/msg/ParameterDescriptor", {"name": "n", "type": INTEGER, "integer_range": [{"from_value": -3, "to_value": 7, "step": 1}]}),
    ("rcl_interfaces/srv/GetParameters_Request", {"names": ["kp", "mode"]}),
    ("rcl_interfaces/srv/GetParameters_Response", {"values": [PV, pv(type=STRING, string_value="pid")]}),
    ("rcl_interfaces/srv/GetParameterTypes_Response", {"types": [3, 4, 0]}),
    ("rcl_interfaces/srv/SetParameters_Request", {"parameters": [{"name": "kp", "value": PV}]}),
    ("rcl_interfaces/srv/SetParameters_Response", {"results": [{"successful": False, "reason": "no"}]}),
    ("rcl_interfaces/srv/SetParametersAtomically_Response", {"result": {"successful": True, "reason": ""}}),
    ("rcl_interfaces/srv/ListParameters_Request", {"prefixes": ["limits"], "depth": 2}),
    ("rcl_interfaces/srv/ListParameters_Response", {"result": {"names": ["limits.a"], "prefixes": ["limits"]}}),
    ("rcl_interfaces/srv/DescribeParameters_Response", {"descriptors": [descriptor(name="kp", type=DOUBLE,
                                                        floating_point_range=[{"from_value": 0.0, "to_value": 1.0, "step": 0.0}])]}),
    ("std_srvs/srv/Trigger_Request", {}),
    ("lifecycle_msgs/msg/TransitionEvent", {"timestamp": 123456789012, "transition": {"id": 3, "label": "activate"},
                                            "start_state": {"id": 2, "label": "inactive"}, "goal_state": {"id": 3, "label": "active"}}),
    ("lifecycle_msgs/srv/ChangeState_Request", {"transition": {"id": 1, "label": "configure"}}),
    ("lifecycle_msgs/srv/ChangeState_Response", {"success": True}),
    ("lifecycle_msgs/srv/GetState_Response", {"current_state": {"id": 3, "label": "active"}}),
    ("lifecycle_msgs/srv/GetAvailableTransitions_Response", {"available_transitions": [
        {"transition": {"id": 4, "label": "deactivate"}, "start_state": {"id": 3, "label": "active"},
         "goal_state": {"id": 2, "label": "inactive"}}]}),
    ("std_srvs/srv/Trigger_Response", {"success": True, "message": "reset"}),
]


def as_plain(value):
    """A rosbags message as plain Python (dicts, lists, numbers)."""
    import numpy as np
    if hasattr(value, "__dataclass_fields__"):
        return {k: as_plain(getattr(value, k)) for k in value.__dataclass_fields__ if k != "__msgtype__"}
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, (list, tuple)):
        return [as_plain(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    return value


def subset_matches(expected, actual, path="") -> list:
    """Differences where `actual` does not hold what `expected` gives (fields left out are not compared)."""
    if isinstance(expected, dict):
        return [d for k, v in expected.items() for d in subset_matches(v, actual.get(k), f"{path}.{k}")]
    if isinstance(expected, list):
        if not isinstance(actual, list) or len(actual) != len(expected):
            return [f"{path}: {expected!r} != {actual!r}"]
        return [d for i, (e, a) in enumerate(zip(expected, actual)) for d in subset_matches(e, a, f"{path}[{i}]")]
    return [] if expected == actual else [f"{path}: {expected!r} != {actual!r}"]


def test_standard_message_bytes_agree_with_rosbags():
    from rosbags.typesys import Stores, get_typestore, get_types_from_msg
    store = get_typestore(Stores.ROS2_JAZZY)
    for name, text in SERVICE_PARTS.items():
        (defs,) = get_types_from_msg(text, name).values()  # rosbags would file it under pkg/srv/msg/…
        store.register({name: defs})
    lines = [json.dumps({"type": ty, "value": v}) for ty, v in STANDARD_CASES]
    out = subprocess.run([str(example_binary("cdr_tool"))], input="\n".join(lines) + "\n", capture_output=True, text=True, timeout=30)
    assert out.returncode == 0, out.stderr
    ours = out.stdout.split()
    assert len(ours) == len(STANDARD_CASES)
    for (ty, value), hex_ours in zip(STANDARD_CASES, ours):
        raw = bytes.fromhex(hex_ours)
        msg = store.deserialize_cdr(raw, ty)
        assert not subset_matches(value, as_plain(msg)), f"{ty}: rosbags reads other values: {subset_matches(value, as_plain(msg))}"
        again = bytes(store.serialize_cdr(msg, ty))
        assert again == raw, f"{ty}: rosbags writes {again.hex()}, limbact_msgs wrote {hex_ours}"
