"""An ordered lifecycle bring-up (issue 29 item 2, decision 0019), as the launch file's
ordered:=true and a lifecycle manager do it, driven from the harness the way `ros2 lifecycle set`
does (Cyclone DDS style):

- the launch file's ordered mode (read as Python source, no ROS needed): every node of the joint
  starts with autostart false, and the steps are configure all, then activate all;
- the real nodes (plant_sim, torque_controller, position_controller; realtime, autostart false)
  start unconfigured and send no command; the steps of the launch file bring them up in that
  order, each transition on `~/transition_event`; the loop then runs (valve commands flow);
- SIGINT ends each node with status 0 and its `shutdown` transition ("process has finished
  cleanly" in `ros2 launch`).
"""

import ast
import os
import pathlib
import signal
import subprocess
import time

import pytest
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic

from conftest import DOMAIN_ID, REPO
from ros2_harness import ValveCommand, qos, wait_until
# the lifecycle types are defined once, in test_lifecycle
from test_lifecycle import (ChangeStateRequest, ChangeStateResponse, GetStateRequest, GetStateResponse,
                            Transition, TransitionEvent)

LAUNCH = REPO / "scripts" / "limbact.launch.py"
NS = "/ob"
NODES = ["plant_sim", "torque_controller", "position_controller"]


def launch_tree():
    return ast.parse(LAUNCH.read_text(encoding="utf-8"))


def bring_up_order(names):
    """The launch file's own bring_up_order(), taken from its source (it imports launch, which
    needs ROS; the function itself is plain Python)."""
    fn = next(n for n in launch_tree().body if isinstance(n, ast.FunctionDef) and n.name == "bring_up_order")
    scope = {}
    exec(compile(ast.Module(body=[fn], type_ignores=[]), str(LAUNCH), "exec"), scope)
    return scope["bring_up_order"](names)


@pytest.mark.offline
def test_the_launch_files_ordered_mode_configures_all_then_activates_all():
    steps = bring_up_order(NODES)
    assert steps == [(n, "configure") for n in NODES] + [(n, "activate") for n in NODES], steps
    tree = launch_tree()
    declared = {ast.literal_eval(c.args[0]): c for c in ast.walk(tree)
                if isinstance(c, ast.Call) and getattr(c.func, "id", "") == "DeclareLaunchArgument"}
    kw = {k.arg: k.value for k in declared["ordered"].keywords}
    assert ast.literal_eval(kw["default_value"]) == "false", "autostart stays the default"
    # every separately started node gets the autostart the mode asks for; the container through
    # its ros arguments (its parameter dict goes to every hosted node)
    source = LAUNCH.read_text(encoding="utf-8")
    for node in ["plant_sim", "joint_driver", "torque_controller", "position_controller"]:
        call = next(c for c in ast.walk(tree) if isinstance(c, ast.Call) and getattr(c.func, "id", "") == "Node"
                    and any(k.arg == "package" and ast.literal_eval(k.value) == node for k in c.keywords))
        params = next(k.value for k in call.keywords if k.arg == "parameters")
        keys = {ast.literal_eval(k) for d in ast.walk(params) if isinstance(d, ast.Dict) for k in d.keys}
        assert "autostart" in keys, f"{node}: no autostart in its parameters"
    assert "autostart:=" in source
    assert "ros2', 'lifecycle'" in source or "ros2 lifecycle set" in source


def node_binary(name: str) -> pathlib.Path:
    for d in [os.environ.get("LIMBACT_BIN_DIR"), str(REPO / "target" / "release")]:
        if d and (pathlib.Path(d) / name).is_file():
            return pathlib.Path(d) / name
    raise pytest.UsageError(f"{name} not built; run: scripts/build.sh")


@pytest.fixture(scope="module")
def unconfigured():
    env = dict(os.environ, ROS_DOMAIN_ID=str(DOMAIN_ID))
    procs = {}
    for n in NODES:
        procs[n] = subprocess.Popen(
            [str(node_binary(n)), "--ros-args", "--params-file", str(REPO / "params" / f"{n}.yaml"),
             "-r", f"__ns:={NS}", "-p", "time_mode:=realtime", "-p", "autostart:=false"],
            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=env)
    time.sleep(0.3)
    for n, p in procs.items():
        assert p.poll() is None, f"{n}: {p.stderr.read() if p.stderr else ''}"
    yield procs
    for p in procs.values():
        if p.poll() is None:
            p.kill()
            p.wait(timeout=5)


def get_state(graph, node) -> str:
    r = graph.call(f"{NS}/{node}/get_state", GetStateRequest, GetStateResponse, GetStateRequest(), 15.0)
    assert r is not None, f"{node}/get_state answered"
    return r.current_state.label


def test_an_ordered_bring_up_then_sigint_ends_every_node_cleanly(unconfigured, graph):
    events = {n: DataReader(graph.dp, Topic(graph.dp, f"rt{NS}/{n}/transition_event", TransitionEvent),
                            qos=qos(True, False, 50)) for n in NODES}
    valve = DataReader(graph.dp, Topic(graph.dp, f"rt{NS}/valve_command", ValveCommand), qos=qos(False, False, 100))
    for n in NODES:
        assert get_state(graph, n) == "unconfigured", n
    time.sleep(0.5)
    assert not valve.take(N=100), "an unconfigured controller sent a command"
    seen = []
    for node, transition in bring_up_order(NODES):
        r = graph.call(f"{NS}/{node}/change_state", ChangeStateRequest, ChangeStateResponse,
                       ChangeStateRequest(transition=Transition(id=0, label=transition)), 15.0)
        assert r is not None and r.success, f"{transition} {node}"
        seen.append((node, transition, get_state(graph, node)))
    assert [s[2] for s in seen] == ["inactive"] * 3 + ["active"] * 3, seen
    # each node's events in order, every configure before every activate
    got = {n: [] for n in NODES}

    def all_events():
        for n, r in events.items():
            got[n].extend((e.timestamp, e.transition.label) for e in r.take(N=50))
        return all(len(v) >= 2 for v in got.values()) or None
    assert wait_until(all_events, 10.0), got
    configured = max(ts for v in got.values() for ts, label in v if label == "configure")
    activated = min(ts for v in got.values() for ts, label in v if label == "activate")
    assert configured <= activated, got
    # the loop runs: the active torque loop answers every state (its safe output before a reference)
    assert wait_until(lambda: valve.take(N=100) or None, 10.0), "no valve command after the bring-up"
    # Ctrl-C: every node exits 0 with its shutdown transition
    for n in reversed(NODES):
        p = unconfigured[n]
        p.send_signal(signal.SIGINT)
        deadline = time.monotonic() + 10
        shut = False
        while time.monotonic() < deadline and not (shut and p.poll() is not None):
            shut = shut or any(e.transition.label == "shutdown" for e in events[n].take(N=50))
            time.sleep(0.01)
        assert p.wait(timeout=5) == 0, f"{n}: exit {p.returncode}: {p.stderr.read() if p.stderr else ''}"
        assert shut, f"{n}: no shutdown transition event"
        log = p.stderr.read() if p.stderr else ""
        assert "shutting down on SIGINT" in log, log
