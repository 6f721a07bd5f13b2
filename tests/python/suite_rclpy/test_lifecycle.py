"""Lifecycle, ~/reset and the e-stop of every managed node from rclpy (issue 22, item 2 and bad
input): get_state, get_available_states/transitions, change_state, ~/transition_event, a transition
that does not exist refused, the latched e-stop. The managed nodes are
limbact_testing.processes.ACTUATORS (the controllers' lifecycle: tests/tests/lifecycle.rs,
tests/python/test_ordered_bringup.py)."""

from __future__ import annotations

import time

import pytest
from lifecycle_msgs.msg import TransitionEvent
from rcl_interfaces.msg import Log
from rclpy.qos import DurabilityPolicy, QoSProfile
from std_msgs.msg import Bool
from std_srvs.srv import Trigger

from limbact_testing.processes import ACTUATORS, Graph
from limbact_testing.ros import wait_until


@pytest.fixture(scope="module", params=ACTUATORS)
def managed(request, ros):
    g = Graph()
    if request.param == "joint_driver":
        p = g.emulated_driver("/lcd", link="lc")
    else:
        p = g.node(request.param, "/lc", {"time_mode": "realtime", "mechanics": "rigid"})
    fqn = p.node_names[0]
    try:
        g.wait_up(ros)
    except AssertionError:
        g.close()
        raise
    yield fqn
    g.close()


def test_states_transitions_and_events(ros, managed, check):
    fqn = managed
    events: list = []
    sub = ros.node.create_subscription(TransitionEvent, f"{fqn}/transition_event", events.append, 10)
    logs: list = []
    logger = fqn.lstrip("/").replace("/", ".")
    rosout = ros.node.create_subscription(Log, "/rosout", lambda m: m.name == logger and logs.append(m.msg),
                                          QoSProfile(depth=1000, durability=DurabilityPolicy.TRANSIENT_LOCAL))
    try:
        check(fqn, wait_until(lambda: ros.lifecycle_state(fqn) == "active", 10.0), "autostart: active")
        check(fqn, {"unconfigured", "inactive", "active", "finalized"} <= set(ros.available_states(fqn)))
        check(fqn, "deactivate" in ros.available_transitions(fqn), ros.available_transitions(fqn))
        time.sleep(0.5)  # the event reader matched
        check(fqn, ros.change_state(fqn, "deactivate"), "deactivate")
        check(fqn, ros.lifecycle_state(fqn) == "inactive")
        check(fqn, "activate" in ros.available_transitions(fqn), ros.available_transitions(fqn))
        # transitions that do not exist (from here, or at all) are refused
        check(fqn, not ros.change_state(fqn, "deactivate"), "no deactivate from inactive")
        check(fqn, not ros.change_state(fqn, "no_such_transition"), "an unknown label is refused")
        check(fqn, not ros.change_state(fqn, transition_id=77), "an unknown id is refused")
        check(fqn, ros.lifecycle_state(fqn) == "inactive", "a refused transition changes nothing")
        # ChangeState's answer has no text: each refusal is a /rosout line that names it (as rcl's)
        for named in ("no transition 'deactivate' from the state 'inactive'",
                      "no transition 'no_such_transition' from the state 'inactive'",
                      "no transition id 77 from the state 'inactive'"):
            check(fqn, wait_until(lambda: any("change_state refused" in m and named in m for m in logs), 10.0),
                  f"/rosout: no refusal naming {named!r}; lines from {logger}: {logs[-10:]}")
        check(fqn, ros.change_state(fqn, "activate"), "activate")
        check(fqn, ros.lifecycle_state(fqn) == "active")
        seen = wait_until(lambda: {(e.start_state.label, e.goal_state.label) for e in events}
                          >= {("active", "inactive"), ("inactive", "active")} and events, 10.0)
        check(fqn, seen, f"transition events: {[(e.start_state.label, e.goal_state.label) for e in events]}")
    finally:
        ros.node.destroy_subscription(rosout)
        ros.node.destroy_subscription(sub)


def test_estop_latches_until_released_and_reset(ros, managed, check):
    fqn = managed
    ns = fqn.rsplit("/", 1)[0]
    latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    pub = ros.node.create_publisher(Bool, f"{ns}/estop", latched)
    try:
        check(fqn, wait_until(lambda: pub.get_subscription_count() > 0, 10.0), "the node subscribes estop")
        pub.publish(Bool(data=True))
        check(fqn, wait_until(lambda: ros.lifecycle_state(fqn) == "inactive", 10.0), "the e-stop disarms")
        check(fqn, not ros.change_state(fqn, "activate"), "activate refused while the e-stop is latched")
        r = ros.call(Trigger, f"{fqn}/reset")
        check(fqn, not r.success and "e-stop" in r.message, f"reset while pressed: {r}")
        pub.publish(Bool(data=False))
        time.sleep(0.3)
        check(fqn, not ros.change_state(fqn, "activate"), "releasing alone does not re-arm")
        r = ros.call(Trigger, f"{fqn}/reset")
        check(fqn, r.success, f"reset after release: {r}")
        check(fqn, wait_until(lambda: ros.lifecycle_state(fqn) == "active", 10.0), "reset re-arms (autostart)")
    finally:
        ros.node.destroy_publisher(pub)
