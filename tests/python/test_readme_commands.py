"""Every `ros2 …` command README.md tells a user to type (issue 11, item 4).

There is no ROS installation here, so each command is (1) parsed with the options of its Jazzy
ros2cli verb (mirrored below from ros2cli's `ros2topic/verb/pub.py`, `echo.py`, `ros2service`,
`ros2param`, `ros2lifecycle`, `ros2bag`, `ros2run`, `ros2launch`): a misspelt or missing option, such as the
`-q` the README once had, fails the test; and (2) where it talks to a node, sent the way that verb
sends it (same topic, type, QoS and values) through the Cyclone DDS harness to a running plant and
torque controller, and its effect checked. `ros2 run` / `ros2 launch` need a ROS installation:
their arguments are parsed here, the files they name are checked by test_launch_file.py and
scripts/check_colcon.sh; `ros2 bag info` on the main job's bags: test_experiments.py reads those
bags back with rosbags."""

from __future__ import annotations

import argparse
import os
import re
import shlex
import subprocess
import time

import pytest
from cyclonedds.pub import DataWriter
from cyclonedds.topic import Topic

from conftest import DOMAIN_ID, REPO
from ros2_harness import (DOUBLE, STRING, JointState, ParamClient, TriggerRequest, TriggerResponse, double, qos,
                          string, wait_until)
from test_lifecycle import (Bool, ChangeStateRequest, ChangeStateResponse, GetStateRequest, GetStateResponse,
                            Transition)
from test_nodes import node_binary

README = REPO / "README.md"
# the README and the pages its commands moved to (issue 24): every `ros2 …` command a user is told to
# type, wherever it is written
COMMAND_PAGES = [README] + [REPO / "docs" / f for f in ("running-the-graph.md", "safety.md", "ethercat.md")]
NS = "/elbow"


def readme_commands() -> list[str]:
    """`ros2 …` commands in code blocks and inline code (inline code may wrap over lines); bare
    mentions of a verb (no node, topic or file argument) are not commands."""
    text = "\n".join(p.read_text(encoding="utf-8") for p in COMMAND_PAGES)
    found = []
    blocks = re.findall(r"```[a-z]*\n(.*?)```", text, flags=re.S)
    for b in blocks:
        joined = b.replace("\\\n", " ")
        for line in joined.splitlines():
            line = line.split("  #")[0].strip()
            if line.startswith("ros2 "):
                found.append(line)
    without_blocks = re.sub(r"```.*?```", "", text, flags=re.S)
    for span in re.findall(r"`([^`]+)`", without_blocks):
        span = " ".join(span.split())
        if span.startswith("ros2 ") and "/" in span:
            found.append(span)
    return found


def ros2_parser() -> argparse.ArgumentParser:
    """The verbs README uses, with Jazzy's options (ros2cli jazzy)."""
    p = argparse.ArgumentParser(prog="ros2", exit_on_error=False)
    cmds = p.add_subparsers(dest="command", required=True)

    def qos_args(v):
        v.add_argument("--qos-profile")
        v.add_argument("--qos-depth", type=int)
        v.add_argument("--qos-history", choices=["system_default", "keep_last", "keep_all", "unknown"])
        v.add_argument("--qos-reliability", choices=["system_default", "reliable", "best_effort", "unknown"])
        v.add_argument("--qos-durability", choices=["system_default", "transient_local", "volatile", "unknown"])
        v.add_argument("--qos-liveliness")
        v.add_argument("--qos-liveliness-lease-duration-seconds", type=float)
        v.add_argument("--spin-time", type=float)
        v.add_argument("-s", "--use-sim-time", action="store_true")

    topic = cmds.add_parser("topic", exit_on_error=False).add_subparsers(dest="verb", required=True)
    pub = topic.add_parser("pub", exit_on_error=False)
    pub.add_argument("topic_name")
    pub.add_argument("message_type")
    pub.add_argument("values", nargs="?", default="{}")
    pub.add_argument("-r", "--rate", type=float, default=1.0)
    pub.add_argument("-p", "--print", type=int, default=1)
    once = pub.add_mutually_exclusive_group()
    once.add_argument("-1", "--once", action="store_true")
    once.add_argument("-t", "--times", type=int, default=0)
    pub.add_argument("-w", "--wait-matching-subscriptions", type=int)
    pub.add_argument("--max-wait-time-secs", type=float)
    pub.add_argument("--keep-alive", type=float, default=0.1)
    pub.add_argument("-n", "--node-name")
    pub.add_argument("--yaml-file")
    pub.add_argument("--stdin", action="store_true")
    qos_args(pub)
    echo = topic.add_parser("echo", exit_on_error=False)
    echo.add_argument("topic_name")
    echo.add_argument("message_type", nargs="?")
    echo.add_argument("--csv", action="store_true")
    echo.add_argument("--field")
    echo.add_argument("--full-length", "-f", action="store_true")
    echo.add_argument("--truncate-length", "-l", type=int)
    echo.add_argument("--no-arr", action="store_true")
    echo.add_argument("--no-str", action="store_true")
    echo.add_argument("--flow-style", action="store_true")
    echo.add_argument("--no-lost-messages", action="store_true")
    echo.add_argument("--raw", action="store_true")
    echo.add_argument("--once", action="store_true")
    qos_args(echo)

    service = cmds.add_parser("service", exit_on_error=False).add_subparsers(dest="verb", required=True)
    call = service.add_parser("call", exit_on_error=False)
    call.add_argument("service_name")
    call.add_argument("service_type")
    call.add_argument("values", nargs="?", default="{}")
    call.add_argument("-r", "--rate", type=float)

    param = cmds.add_parser("param", exit_on_error=False).add_subparsers(dest="verb", required=True)
    pset = param.add_parser("set", exit_on_error=False)
    pset.add_argument("node_name")
    pset.add_argument("parameter_name")
    pset.add_argument("value")

    lifecycle = cmds.add_parser("lifecycle", exit_on_error=False).add_subparsers(dest="verb", required=True)
    lset = lifecycle.add_parser("set", exit_on_error=False)
    lset.add_argument("node_name")
    lset.add_argument("transition")

    bag = cmds.add_parser("bag", exit_on_error=False).add_subparsers(dest="verb", required=True)
    info = bag.add_parser("info", exit_on_error=False)
    info.add_argument("bag_path")
    info.add_argument("-s", "--storage")
    info.add_argument("-t", "--topic-name", action="store_true")
    info.add_argument("-v", "--verbose", action="store_true")

    run = cmds.add_parser("run", exit_on_error=False)
    run.add_argument("package_name")
    run.add_argument("executable_name")
    run.add_argument("argv", nargs=argparse.REMAINDER)

    launch = cmds.add_parser("launch", exit_on_error=False)
    launch.add_argument("package_name")
    launch.add_argument("launch_arguments", nargs="*")
    return p


def parse(command: str) -> argparse.Namespace:
    words = shlex.split(command)
    assert words[0] == "ros2"
    try:
        return ros2_parser().parse_args(words[1:])
    except (argparse.ArgumentError, SystemExit) as e:
        pytest.fail(f"README command does not parse with Jazzy's ros2cli options: {command!r}: {e}")


def test_readme_has_the_commands_this_test_sends():
    verbs = {" ".join(shlex.split(c)[1:3]) for c in readme_commands()}
    assert {"topic pub", "topic echo", "service call", "param set", "lifecycle set", "run plant_sim",
            "launch src/limbact/scripts/limbact.launch.py"} <= verbs, verbs


@pytest.mark.parametrize("command", readme_commands())
def test_every_readme_command_parses_with_jazzy_options(command):
    parse(command)


def test_a_q_option_is_refused_like_jazzy_does():
    """The parser must be able to fail: the README's old e-stop command."""
    with pytest.raises(BaseException):
        ros2_parser().parse_args(shlex.split(
            'topic pub --once -q --qos-durability transient_local /elbow/estop std_msgs/msg/Bool "{data: true}"'))


@pytest.fixture(scope="module")
def elbow():
    env = dict(os.environ, ROS_DOMAIN_ID=str(DOMAIN_ID))
    procs = []
    for exe, extra in [("plant_sim", ["-p", "time_mode:=realtime"]),
                       ("torque_controller", ["-p", "time_mode:=realtime", "-p", "mode:=mb"])]:
        p = subprocess.Popen([str(node_binary(exe)), "--ros-args", "--params-file", str(REPO / "params" / f"{exe}.yaml"),
                              "-r", f"__ns:={NS}", *extra],
                             stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=env)
        procs.append(p)
    time.sleep(0.3)
    for p in procs:
        assert p.poll() is None, p.stderr.read() if p.stderr else ""
    yield procs
    for p in procs:
        p.terminate()
        try:
            p.wait(timeout=5)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait(timeout=5)


def flow_map(text: str) -> dict:
    """The YAML flow mappings README passes (`{data: true}`): key: scalar pairs."""
    inner = text.strip()
    assert inner.startswith("{") and inner.endswith("}"), text
    out = {}
    for pair in filter(None, (p.strip() for p in inner[1:-1].split(","))):
        k, v = (x.strip() for x in pair.split(":", 1))
        out[k] = {"true": True, "false": False}.get(v.lower(), v)
    return out


def scalar(text: str):
    """A `ros2 param set` value: a number when it reads as one (YAML rules), else a string."""
    try:
        return float(text)
    except ValueError:
        return text


def state_of(graph, node: str) -> str:
    r = graph.call(f"{node}/get_state", GetStateRequest, GetStateResponse, GetStateRequest(), 15.0)
    assert r is not None, f"{node}/get_state answered"
    return r.current_state.label


def send_pub(graph, a: argparse.Namespace, values: str | None = None):
    """What `ros2 topic pub` sends: its QoS (default profile: reliable, volatile, keep last 10, with
    the --qos-* overrides), the YAML values, once (or --times), kept alive --keep-alive seconds."""
    assert a.message_type == "std_msgs/msg/Bool", a.message_type
    fields = flow_map(values if values is not None else a.values)
    reliable = a.qos_reliability != "best_effort"
    transient = a.qos_durability == "transient_local"
    depth = a.qos_depth if a.qos_depth and a.qos_depth > 0 else 10
    w = DataWriter(graph.dp, Topic(graph.dp, "rt" + a.topic_name, Bool), qos=qos(reliable, transient, depth))
    for _ in range(1 if a.once else max(a.times, 1)):
        w.write(Bool(data=bool(fields["data"])))
    time.sleep(a.keep_alive)
    return w


def the(commands: list[str], prefix: str) -> argparse.Namespace:
    matching = [c for c in commands if c.startswith(prefix)]
    assert matching, f"README has no '{prefix}…' command"
    return parse(matching[0])


def test_the_readme_commands_work_on_a_running_elbow(elbow, graph):
    cmds = readme_commands()
    plant = f"{NS}/plant_sim"
    assert wait_until(lambda: state_of(graph, plant) == "active" or None, 15.0), "the plant did not arm"

    # ros2 topic echo /elbow/joint_states
    echo = the(cmds, "ros2 topic echo")
    got = graph.echo(echo.topic_name, JointState, timeout_s=15.0)
    assert got and len(got[0].position) == 2, f"{echo.topic_name}: {got}"

    # ros2 param set /elbow/torque_controller mb.pressure_pi.p 30.0 (and the mode switch)
    for c in [c for c in cmds if c.startswith("ros2 param set")]:
        a = parse(c)
        client = ParamClient(graph, a.node_name, timeout_s=15.0)
        value = scalar(a.value)
        p = double(a.parameter_name, value) if isinstance(value, float) else string(a.parameter_name, value)
        r = client.set(p)
        assert r and r[0].successful, f"{c}: {r}"
        v = client.get(a.parameter_name)[0]
        assert v.type in (DOUBLE, STRING), c
        assert (v.double_value if v.type == DOUBLE else v.string_value) == value, c

    # the e-stop: ros2 topic pub --once … /elbow/estop std_msgs/msg/Bool "{data: true}"
    estop = the(cmds, "ros2 topic pub")
    assert estop.topic_name == f"{NS}/estop" and estop.qos_durability == "transient_local"
    pressed = send_pub(graph, estop)
    assert wait_until(lambda: state_of(graph, plant) == "inactive" or None, 15.0), "the e-stop did not disarm"
    # released with the same command and data: false, then ros2 service call …/reset
    released = send_pub(graph, estop, "{data: false}")
    del pressed, released
    call = the(cmds, "ros2 service call")
    assert call.service_type == "std_srvs/srv/Trigger" and call.service_name == f"{plant}/reset"
    r = graph.call(call.service_name, TriggerRequest, TriggerResponse, TriggerRequest(), 15.0)
    assert r is not None and r.success, r
    assert state_of(graph, plant) == "active", "reset re-arms with autostart"

    # ros2 lifecycle set /elbow/plant_sim activate (after a deactivate, as with autostart false)
    lset = the(cmds, "ros2 lifecycle set")
    r = graph.call(f"{lset.node_name}/change_state", ChangeStateRequest, ChangeStateResponse,
                   ChangeStateRequest(transition=Transition(id=0, label="deactivate")), 15.0)
    assert r is not None and r.success
    r = graph.call(f"{lset.node_name}/change_state", ChangeStateRequest, ChangeStateResponse,
                   ChangeStateRequest(transition=Transition(id=0, label=lset.transition)), 15.0)
    assert r is not None and r.success, lset
    assert state_of(graph, plant) == "active"
