"""A user's closed-loop test in rclpy (issue 22, item 4), on the MB cascade of params/*.yaml.

(a) realtime: rclpy publishes a 100 Hz PositionReference with fresh stamps, 0 for 1 s (the
    controllers arm on a reference near the measured position, decision 0007), then a 50 mrad step
    for 10 s; the load's rise time (from joint_states, by header stamp) is within 30 % of the
    lockstep figure of the same controller (the scenario node's P-MB-50 on a lockstep graph);
    nothing is latched and the plant is `active` at the end. A realtime run on this 2-core VM can
    be disturbed by the other processes' load: a run outside the band is run once more, and the
    test fails if the second is outside too (both printed).
(b) lockstep with use_sim_time: the same step driven period by period from rclpy (a reference
    stamped with each joint_states stamp) gives the same samples, bit for bit, as the scenario
    node's run; the rclpy node's clock follows /clock.
"""

from __future__ import annotations

import csv
import json
import pathlib
import tempfile
import threading
import time

import pytest

from diagnostic_msgs.msg import DiagnosticArray
from limbact_interfaces.msg import PositionReference
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, qos_profile_sensor_data
from sensor_msgs.msg import JointState

from limbact_testing.processes import Graph
from limbact_testing.ros import rise_time_s, wait_until

STEP_RAD = 0.05


def scenario_run(ros, tmp: pathlib.Path) -> tuple[float, list[dict]]:
    """P-MB-50 (quick) by the scenario node on a lockstep graph: (rise time s, signals.csv rows)."""
    g = Graph()
    try:
        g.loop("/lsc", "lockstep", plant={})
        g.wait_up(ros)
        sc = g.start("scenario", ["--out", str(tmp / "scenario"), "--quick", "--only", "P-MB-50", "--no-report",
                                  "--no-diagnostic", "--ros-args", "-r", "__ns:=/lsc"])
        assert sc.popen.wait(timeout=120) == 0, sc.log_text()
    finally:
        g.close()
    summary = json.loads((tmp / "scenario" / "summary.json").read_text())
    rise = [e for e in summary["experiments"] if e["id"] == "P-MB-50"][0]["rise_time_s"]
    with open(tmp / "scenario" / "runs" / "P-MB-50" / "signals.csv") as f:
        rows = list(csv.DictReader(f))
    return rise, rows


def realtime_step(ros, ns: str) -> tuple[float | None, dict]:
    g = Graph()
    try:
        g.loop(ns, "realtime")  # rigid, free load: what the scenario sets for a position step
        g.wait_up(ros)
        pub = ros.node.create_publisher(PositionReference, f"{ns}/position_reference", qos_profile_sensor_data)
        samples: list = []
        sub = ros.node.create_subscription(JointState, f"{ns}/joint_states", samples.append, qos_profile_sensor_data)
        assert wait_until(lambda: pub.get_subscription_count() > 0 and samples, 15.0), "loop not matched"
        t_step = None
        start = time.monotonic()
        k = 0
        while time.monotonic() - start < 11.0:
            target = 0.0 if k < 100 else STEP_RAD
            stamp = ros.stamp_now()
            if k == 100:
                t_step = stamp.sec + stamp.nanosec * 1e-9
            pub.publish(PositionReference(header=_header(stamp), position_rad=target))
            k += 1
            time.sleep(max(0.0, start + k * 0.01 - time.monotonic()))
        ros.node.destroy_subscription(sub)
        t = [m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for m in samples]
        q = [m.position[1] for m in samples]
        q0 = [v for tt, v in zip(t, q) if tt < t_step][-1]
        rise = rise_time_s(t, q, q0, q0 + STEP_RAD, t_step)
        state = ros.lifecycle_state(f"{ns}/plant_sim")
        diag = ros.collect("/diagnostics", DiagnosticArray, count=100, timeout_s=5.0, qos=10,
                           until=lambda ms: any(s.name.startswith("plant_sim:") and s.hardware_id and
                                                any(kv.key == "faults" for kv in s.values) for m in ms for s in m.status))
        faults = [kv.value for _, m in diag for s in m.status if s.name.startswith("plant_sim:")
                  for kv in s.values if kv.key == "faults"]
        g.check_alive()
        ros.node.destroy_publisher(pub)
        return rise, {"lifecycle": state, "faults": faults, "samples": len(samples), "references": k}
    finally:
        g.close()


def _header(stamp):
    from std_msgs.msg import Header
    return Header(stamp=stamp)


def test_realtime_step_rises_like_lockstep_and_latches_nothing(ros, check):
    with tempfile.TemporaryDirectory() as d:
        lockstep_rise, _ = scenario_run(ros, pathlib.Path(d))
    runs = []
    for attempt in range(2):
        rise, end = realtime_step(ros, f"/cl{attempt}")
        runs.append(rise)
        print(f"FIGURE P-MB-50 rise time: realtime from rclpy {rise}, lockstep (scenario) {lockstep_rise:.4f} s; end {end}")
        check("closed loop", end["lifecycle"] == "active", f"plant {end['lifecycle']} at the end")
        check("closed loop", end["faults"] and all(f == "0" for f in end["faults"]), f"latched faults: {end['faults']}")
        if rise is not None and abs(rise - lockstep_rise) <= 0.3 * lockstep_rise:
            break
    check("closed loop", runs[-1] is not None and abs(runs[-1] - lockstep_rise) <= 0.3 * lockstep_rise,
          f"realtime rise times {runs} vs lockstep {lockstep_rise:.4f} s (±30 %)")


def test_lockstep_step_driven_from_rclpy_equals_the_scenario_node(ros, check):
    with tempfile.TemporaryDirectory() as d:
        _, rows = scenario_run(ros, pathlib.Path(d))
    # period k of the scenario's run is row k (its plant was reset first, so its stamps start one
    # period later than a fresh plant's; the states are the same)
    reference = [float(r["reference"]) for r in rows]
    expected_q = [float(r["meas_q_load_rad"]) for r in rows]
    ns = "/lsr"
    g = Graph()
    try:
        g.loop(ns, "lockstep")
        g.wait_up(ros)
        ros.node.set_parameters([Parameter("use_sim_time", value=True)])
        pub = ros.node.create_publisher(PositionReference, f"{ns}/position_reference", QoSProfile(depth=100))
        seen: list[tuple[int, float]] = []  # (stamp ns, q_load) of each new period
        lock = threading.Lock()

        def on_state(m: JointState):
            s = m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec
            with lock:
                if not seen or s > seen[-1][0]:
                    if len(seen) >= len(reference):
                        return
                    seen.append((s, m.position[1]))
                elif s != seen[-1][0]:
                    return  # an older period
                k = len(seen) - 1  # a new period, or the plant re-publishing the current one
            pub.publish(PositionReference(header=m.header.__class__(stamp=m.header.stamp), position_rad=reference[k]))

        sub = ros.node.create_subscription(JointState, f"{ns}/joint_states", on_state, QoSProfile(depth=100))
        assert wait_until(lambda: pub.get_subscription_count() > 0, 15.0), "position_controller not matched"
        done = wait_until(lambda: len(seen) >= len(reference), 120.0, 0.05)
        time.sleep(0.2)
        now = ros.node.get_clock().now().nanoseconds
        ros.node.destroy_subscription(sub)
        ros.node.destroy_publisher(pub)
        check("lockstep", done, f"{len(seen)} of {len(reference)} periods driven")
        diff = [k for k, (_, q) in enumerate(seen) if q != expected_q[k]]
        check("lockstep", not diff, f"{len(diff)} of {len(seen)} samples differ from the scenario's, first periods "
              f"{diff[:3]}: {[(seen[k][1], expected_q[k]) for k in diff[:3]]}")
        check("lockstep", 0 < seen[-1][0] - 10_000_000 <= now <= seen[-1][0] + 10_000_000,
              f"use_sim_time: rclpy's clock {now} ns, last state stamped {seen[-1][0]} ns")
        print(f"FIGURE lockstep from rclpy: {len(expected_q)} periods equal the scenario node's bit for bit")
    finally:
        ros.node.set_parameters([Parameter("use_sim_time", value=False)])
        g.close()
