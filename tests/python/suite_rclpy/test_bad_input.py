"""Bad input from rclpy (issue 22): a reference that is NaN, one with a stale stamp, one beyond the
joint's limits; each refused or counted with a message that names it, and nothing latches that
should not (the loop follows fresh references again, the plant stays active with no fault).
Wrong-typed and unknown parameters and a transition that does not exist: test_interfaces.py,
test_lifecycle.py."""

from __future__ import annotations

import math
import time

import pytest
from sensor_msgs.msg import JointState

from limbact_testing.processes import Graph
from limbact_testing.ros import ReferenceStream, latest_status, wait_until

NS = "/bad"


@pytest.fixture(scope="module")
def loop(ros):
    g = Graph()
    g.loop(NS, "realtime")
    try:
        g.wait_up(ros)
    except AssertionError:
        g.close()
        raise
    ref = ReferenceStream(ros, f"{NS}/position_reference")
    yield ref
    ref.close()
    g.check_alive()
    g.close()


def controller(ros):
    return latest_status(ros, "position_controller:")


def q_load(ros) -> float:
    return ros.samples(f"{NS}/joint_states", JointState, count=1)[0].position[1]


def following(ros) -> bool:
    msg, v = controller(ros)
    return v.get("armed") == "true" and v.get("holding") == "false"


def test_a_nan_reference_is_dropped_counted_and_named(ros, loop, check):
    check("position_controller", wait_until(lambda: following(ros), 15.0), f"armed on 0: {controller(ros)}")
    loop.value_rad = math.nan
    time.sleep(0.3)
    loop.value_rad = 0.0
    msg, v = controller(ros)
    check("position_controller", int(v["dropped_messages"]) > 0, v)
    check("position_controller", "position_reference NaN dropped" in v["last_error"], v["last_error"])
    check("position_controller", wait_until(lambda: following(ros), 5.0), "a NaN latches nothing")


def test_a_stale_reference_holds_the_loop_until_a_fresh_one(ros, loop, check):
    loop.stamp_offset_s = -1.0
    held = wait_until(lambda: (s := controller(ros)) and s[1].get("holding") == "true" and s, 10.0)
    check("position_controller", held, f"no hold on 1 s old references: {controller(ros)}")
    check("position_controller", "reference late" in held[0] and "ms old" in held[1]["last_fault"], held)
    loop.stamp_offset_s = 0.0
    check("position_controller", wait_until(lambda: following(ros), 10.0), f"fresh references resume: {controller(ros)}")


def test_a_reference_beyond_the_joint_limits_is_stopped_at_the_limit_and_counted(ros, loop, check):
    limit = ros.get(f"{NS}/plant_sim", "safety.position_max_rad")
    loop.value_rad = limit + 2.0
    hits = wait_until(lambda: (s := latest_status(ros, "plant_sim:")) and int(s[1].get("position_limit_hits", 0)) > 0 and s,
                      15.0)
    check("plant_sim", hits, f"no position limit hit: {latest_status(ros, 'plant_sim:')}")
    q = q_load(ros)
    check("plant_sim", q < limit + 0.1, f"q_load {q} rad beyond the soft limit {limit}")
    loop.value_rad = 0.0
    # a hold of the position controller here would come from a reference later than its 100 ms
    # timeout (this process stalled), and could then resume only near the measured 1.27 rad by
    # design (decision 0010): its status is in the message
    check("plant_sim", wait_until(lambda: abs(q_load(ros)) < 0.05, 15.0),
          f"the loop comes back from the limit; position_controller: {controller(ros)}")
    check("plant_sim", ros.lifecycle_state(f"{NS}/plant_sim") == "active", "a limit hit latches nothing")
    check("plant_sim", latest_status(ros, "plant_sim:")[1].get("faults") == "0", latest_status(ros, "plant_sim:"))
