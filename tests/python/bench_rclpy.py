#!/usr/bin/env python3
"""Benchmark (issue 22, item 6), run by hand; figures go to docs/benchmarks.md, none is asserted:

  1. time from a node's process start until rclpy sees the node, and until it lists the node's
     parameter services (and lifecycle services of a managed node);
  2. 20 fresh rclpy get_parameters calls in a row against each node (a new client each, as each
     `ros2 param get` is), each answered: p50 and max;
with the same figures for a plain rclpy node in its own process as the same-run baseline;
  3. (`--throughput`) the session's delivery rate: joint_states samples per second that a
     RosSession's callback receives from a realtime plant_sim (nominal 1000 Hz), and lockstep
     periods per second driven from the session's callback (the closed-loop test's way), with the
     single-threaded executor the harness uses against rclpy's MultiThreadedExecutor (2 threads,
     the harness before), alternated in the same run.

    scripts/netns_run.sh bench -- .venv/bin/python tests/python/bench_rclpy.py [--throughput-only | --no-throughput]
"""

from __future__ import annotations

import os
import statistics
import threading
import subprocess
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from limbact_testing.processes import LIFECYCLE_NODES, Graph  # noqa: E402
from limbact_testing.ros import LIFECYCLE_SERVICES, PARAMETER_SERVICES, RosSession, wait_until  # noqa: E402
from rcl_interfaces.srv import GetParameters  # noqa: E402
from rclpy.qos import QoSProfile, qos_profile_sensor_data  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

CALLS = 20
BASELINE = """
import signal, rclpy
signal.signal(signal.SIGTERM, lambda *_: rclpy.try_shutdown())
rclpy.init()
n = rclpy.create_node("rclpy_baseline", namespace="/base")
n.declare_parameter("gain", 1.0)
try:
    rclpy.spin(n)
except Exception:
    pass
"""


def seen_times(ros: RosSession, fqn: str, t0: float, managed: bool) -> tuple[float, float]:
    ros.wait_for_node(fqn, 60.0)
    t_node = time.monotonic() - t0
    ros.wait_for_services(fqn, PARAMETER_SERVICES + (LIFECYCLE_SERVICES if managed else ()), 60.0)
    return t_node, time.monotonic() - t0


def fresh_calls(ros: RosSession, fqn: str, name: str) -> tuple[int, list[float]]:
    times, answered = [], 0
    for _ in range(CALLS):
        t = time.monotonic()
        try:
            r = ros.call(GetParameters, f"{fqn}/get_parameters", GetParameters.Request(names=[name]), timeout_s=20.0)
            answered += bool(r.values)
        except AssertionError:
            pass
        times.append(time.monotonic() - t)
    return answered, times


def row(label: str, seen: tuple[float, float], answered: int, times: list[float]) -> str:
    return (f"| {label} | {seen[0] * 1e3:.0f} | {seen[1] * 1e3:.0f} | {answered}/{CALLS} | "
            f"{statistics.median(times) * 1e3:.1f} | {max(times) * 1e3:.1f} |")


def realtime_rate(ros: RosSession, topic: str, secs: float) -> float:
    """joint_states samples/s that the session's callback receives (after 1 s of warm-up)."""
    n = [0]
    sub = ros.node.create_subscription(JointState, topic, lambda _m: n.__setitem__(0, n[0] + 1), qos_profile_sensor_data)
    try:
        wait_until(lambda: n[0] > 0, 10.0)
        time.sleep(1.0)
        a, t = n[0], time.monotonic()
        time.sleep(secs)
        return (n[0] - a) / (time.monotonic() - t)
    finally:
        ros.node.destroy_subscription(sub)


def lockstep_rate(ros: RosSession, ns: str, secs: float) -> float:
    """Lockstep periods/s when the session's callback answers each new joint_states stamp with a
    reference carrying it (test_closed_loop's lockstep test does this)."""
    from limbact_interfaces.msg import PositionReference
    pub = ros.node.create_publisher(PositionReference, f"{ns}/position_reference", QoSProfile(depth=100))
    last = [0, 0]  # newest stamp ns, new periods seen

    def on_state(m: JointState) -> None:
        s = m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec
        if s > last[0]:
            last[0], last[1] = s, last[1] + 1
        if s == last[0]:
            pub.publish(PositionReference(header=m.header.__class__(stamp=m.header.stamp), position_rad=0.0))

    sub = ros.node.create_subscription(JointState, f"{ns}/joint_states", on_state, QoSProfile(depth=100))
    try:
        wait_until(lambda: last[1] > 0, 15.0)
        time.sleep(1.0)
        a, t = last[1], time.monotonic()
        time.sleep(secs)
        return (last[1] - a) / (time.monotonic() - t)
    finally:
        ros.node.destroy_subscription(sub)
        ros.node.destroy_publisher(pub)


def throughput(rounds: int = 3, secs: float = 5.0) -> None:
    print("| round | executor | joint_states received / s (nominal 1000) | lockstep periods / s driven from the callback |")
    print("| --- | --- | --- | --- |")
    g = Graph()
    try:
        g.node("plant_sim", "/tp", {"time_mode": "realtime", "mechanics": "rigid"})
        g.loop("/tl", "lockstep")
        probe = RosSession("bench_rclpy_probe")
        try:
            g.wait_up(probe)
        finally:
            probe.close()
        for r in range(rounds):
            for label, threads in (("SingleThreadedExecutor (harness)", 1), ("MultiThreadedExecutor, 2 threads (before)", 2)):
                ros = RosSession("bench_rclpy_throughput", executor_threads=threads)
                try:
                    rt = realtime_rate(ros, "/tp/joint_states", secs)
                    ls = lockstep_rate(ros, "/tl", secs)
                finally:
                    ros.close()
                print(f"| {r + 1} | {label} | {rt:.0f} | {ls:.0f} |", flush=True)
    finally:
        g.close()


def main() -> int:
    if "--no-throughput" not in sys.argv[1:]:
        throughput()
    if "--throughput-only" in sys.argv[1:]:
        return 0
    ros = RosSession("bench_rclpy")
    print("| node | seen by rclpy, ms | services listed, ms | fresh get_parameters answered | p50 ms | max ms |")
    print("| --- | --- | --- | --- | --- | --- |")
    t0 = time.monotonic()
    base = subprocess.Popen([sys.executable, "-c", BASELINE])
    try:
        seen = seen_times(ros, "/base/rclpy_baseline", t0, False)
        print(row("rclpy node (baseline, own process)", seen, *fresh_calls(ros, "/base/rclpy_baseline", "gain")), flush=True)
    finally:
        base.terminate()
        base.wait(timeout=10)
    starts = [
        ("plant_sim", lambda g: g.node("plant_sim", "/b1", {"time_mode": "realtime", "mechanics": "rigid"})),
        ("torque_controller", lambda g: g.node("torque_controller", "/b2", {"time_mode": "realtime"})),
        ("position_controller", lambda g: g.node("position_controller", "/b3", {"time_mode": "realtime"})),
        ("diagnostic_controller", lambda g: g.node("diagnostic_controller", "/b4", {"time_mode": "realtime"})),
        ("limbact_container (plant_sim of 3)", lambda g: g.container(["plant_sim", "torque_controller", "position_controller"],
                                                                    "/b5", {"time_mode": "realtime"})),
    ]
    if os.geteuid() == 0:
        starts.append(("joint_driver (emulated segment)", lambda g: g.emulated_driver("/b6", link="bn")))
    for label, start in starts:
        g = Graph()
        try:
            t0 = time.monotonic()
            p = start(g)
            fqn = p.node_names[0]
            seen = seen_times(ros, fqn, t0, fqn.rsplit("/", 1)[1] in LIFECYCLE_NODES)
            print(row(label, seen, *fresh_calls(ros, fqn, "use_sim_time")), flush=True)
        except AssertionError as e:
            print(f"| {label} | stalled: {str(e)[:160]} | | | | |", flush=True)
        finally:
            g.close()
    ros.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
