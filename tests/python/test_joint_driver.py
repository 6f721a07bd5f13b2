"""joint_driver as an rclpy/ros2cli user sees it (Cyclone DDS style), next to plant_sim: the driver
on the emulated EtherCAT segment (a veth pair `jdm` ↔ `jds` made by this test inside the test's own
loopback-only namespace, both ends here, no address on either) in namespace /drv, plant_sim in /sim.
The driver has plant_sim's ROS contract (issue 14): the same published and subscribed topics with
the same ROS types, the same services (`~/reset`, the lifecycle and parameter services), the same
`safety.*` parameters and node-level parameters, and its joint_states carry both joints.

Needs root (ip link, raw socket) and the release build of joint_driver, plant_sim and limbact-sim."""

from __future__ import annotations

import os
import pathlib
import subprocess
import time

import pytest

from conftest import DOMAIN_ID, REPO
from ros2_harness import JointState, ParamClient, wait_until


def node_binary(name: str) -> pathlib.Path:
    for c in [pathlib.Path(os.environ.get("LIMBACT_BIN_DIR", "/nonexistent")) / name, REPO / "target" / "release" / name]:
        if c.is_file():
            return c
    raise pytest.UsageError(f"{name} not built; run: cargo build --release --workspace")


def sh(*cmd: str) -> None:
    subprocess.run(cmd, check=True, capture_output=True, text=True)


@pytest.fixture(scope="module")
def actuators():
    if os.geteuid() != 0:
        pytest.skip("needs root for the veth pair and the raw socket")
    env = dict(os.environ, ROS_DOMAIN_ID=str(DOMAIN_ID))
    params = REPO / "params"
    sh("ip", "link", "add", "jdm", "type", "veth", "peer", "name", "jds")
    procs = []
    try:
        sh("ip", "link", "set", "jdm", "up")
        sh("ip", "link", "set", "jds", "up")
        procs.append(subprocess.Popen(
            [str(node_binary("limbact-sim")), "ethercat", "--interface", "jds", "--mechanics", "rigid", "--load", "blocked"],
            stdin=subprocess.PIPE, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True))
        time.sleep(0.3)
        procs.append(subprocess.Popen(
            [str(node_binary("joint_driver")), "--ros-args", "--params-file", str(params / "joint_driver.yaml"),
             "-r", "__ns:=/drv", "-p", "interface:=jdm", "-p", "mechanics:=rigid",
             # the driver's safe state must not depend on this VM's stalls while nobody commands it
             # (below frame_timeout_s, 0.1 s: a process-data frame is never sent twice)
             "-p", "frame_deadline_s:=0.05"],
            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=env))
        procs.append(subprocess.Popen(
            [str(node_binary("plant_sim")), "--ros-args", "--params-file", str(params / "plant_sim.yaml"),
             "-r", "__ns:=/sim", "-p", "time_mode:=realtime", "-p", "mechanics:=rigid"],
            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=env))
        time.sleep(1.0)
        for p in procs:
            assert p.poll() is None, f"exited: {p.args[0]}: {p.stderr.read() if p.stderr else ''}"
        yield procs
    finally:
        for p in procs:
            p.terminate()
            try:
                p.wait(timeout=5)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait(timeout=5)
        subprocess.run(["ip", "link", "del", "jdm"], capture_output=True)


def relative(names: set, ns: str, node: str) -> set:
    """Topic or service names of one node, relative to its namespace, its private names as `~/…`
    (e.g. rt/drv/joint_states -> joint_states, rt/drv/joint_driver/transition_event -> ~/transition_event)."""
    out = set()
    for n in names:
        n = n.split("/", 1)[1] if n[:3] in ("rt/", "rq/", "rr/") else n
        n = "/" + n.lstrip("/")
        if n.startswith(f"{ns}/{node}/"):
            out.add("~/" + n[len(ns) + len(node) + 2:])
        elif n.startswith(ns + "/"):
            out.add(n[len(ns) + 1:])
        elif not n.startswith(("/drv/", "/sim/")):
            out.add(n)  # global: /diagnostics, /rosout, /parameter_events
    return out


def test_the_driver_has_plant_sims_topics_services_and_parameters(actuators, graph):
    found = wait_until(lambda: {("/drv", "joint_driver"), ("/sim", "plant_sim")} <= set(graph.nodes()) or None, 20.0)
    assert found, f"nodes seen: {graph.nodes()}"

    def endpoints(ns, name):
        r, w = graph.node_endpoints(ns, name)
        return (relative({t for t in r if t.startswith("rt/")}, ns, name),
                relative({t for t in w if t.startswith("rt/")}, ns, name))

    # the simulated forearm's topics (issue 16: the cuff sensor and the arm's truth) are plant_sim's
    # alone: the reference rig has no cuff-sensor terminal yet (decision 0018)
    simulated_arm = {"interaction_torque", "arm_state"}

    def sim_endpoints():
        r, w = endpoints("/sim", "plant_sim")
        return r, w - simulated_arm

    # discovery of every endpoint takes a moment: wait until both look complete
    def same():
        d, s = endpoints("/drv", "joint_driver"), sim_endpoints()
        return (d, s) if d == s and "joint_states" in d[1] and "valve_command" in d[0] else None

    got = wait_until(same, 20.0, 0.2)
    d, s = endpoints("/drv", "joint_driver"), sim_endpoints()
    assert got, f"driver subscribes {sorted(d[0])} publishes {sorted(d[1])}; plant_sim subscribes {sorted(s[0])} publishes {sorted(s[1])}"
    print("shared topics (subscribed):", sorted(d[0]))
    print("shared topics (published):", sorted(d[1]))

    types = graph.topics()
    for t in d[1]:
        if t.startswith(("/", "~")):
            continue
        assert types.get(f"/drv/{t}") and types.get(f"/drv/{t}") == types.get(f"/sim/{t}"), \
            f"{t}: driver {types.get(f'/drv/{t}')} vs plant_sim {types.get(f'/sim/{t}')}"

    services = lambda ns, name: relative(graph.node_service_servers(ns, name), ns, name)
    sd = wait_until(lambda: services("/drv", "joint_driver") or None, 10.0)
    ss = wait_until(lambda: services("/sim", "plant_sim") or None, 10.0)
    print("driver services:", sorted(sd or []))
    assert sd and ss
    for must in ["~/reset", "~/get_state", "~/change_state", "~/list_parameters", "~/set_parameters",
                 "~/describe_parameters"]:
        assert must in sd, f"{must} not among {sorted(sd)}"
    assert sd == ss, f"services differ: driver only {sorted(sd - ss)}, plant_sim only {sorted(ss - sd)}"

    drv = ParamClient(graph, "/drv/joint_driver", timeout_s=15.0).list()
    sim = ParamClient(graph, "/sim/plant_sim", timeout_s=15.0).list()
    assert drv and sim
    drv_names, sim_names = set(drv.names), set(sim.names)
    safety = {n for n in sim_names if n.startswith("safety.")}
    assert safety and safety <= drv_names, f"safety.* missing on the driver: {sorted(safety - drv_names)}"
    for n in ["time_mode", "thread_priority", "period_s", "joint_prefix", "mechanics", "use_sim_time",
              "actuator.displacement_m3_per_rad", "autostart"]:
        assert n in drv_names and n in sim_names, n
    assert "interface" in drv_names and any(n.startswith("bus.") for n in drv_names)
    print("driver-only parameters:", sorted(n for n in drv_names - sim_names if not n.startswith("bus.")))

    js = graph.echo("/drv/joint_states", JointState, timeout_s=10.0)
    assert js and list(js[0].name) == ["elbow_actuator", "elbow_load"] and len(js[0].position) == 2, js
