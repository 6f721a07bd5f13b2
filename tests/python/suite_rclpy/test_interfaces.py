"""Every node's whole interface from real rclpy on Fast DDS (issue 22, item 2): graph entry,
services, publishers and subscriptions with their types, QoS as rclpy's defaults and
`qos_profile_sensor_data` see it, rates, the parameter services (list, get, types, describe with
ranges and read-only flags, set, set_atomically, refusals with their reasons), /parameter_events,
/rosout, /diagnostics, ~/reset; the bytes of every stream against rclpy's own serialisation."""

from __future__ import annotations

import math
import time

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import Log, ParameterEvent, ParameterType
from rclpy.qos import (DurabilityPolicy, QoSCompatibility, QoSProfile, ReliabilityPolicy, qos_check_compatible,
                       qos_profile_sensor_data)
from rclpy.serialization import deserialize_message, serialize_message
from std_srvs.srv import Trigger

from limbact_testing.cdr import message_type as get_message, same_cdr
from limbact_testing.processes import Graph
from limbact_testing.ros import LIFECYCLE_SERVICES, PARAMETER_SERVICES, param, value_of, wait_until
from nodes import COMMAND, DIAG, EVENTS, GROUPS, ROSOUT, STATE, TRANSITION, resolve, start_group

RCLPY_DEFAULT = QoSProfile(depth=10)  # what create_subscription(…, 10) asks for: reliable, volatile


@pytest.fixture(scope="module", params=GROUPS)
def hosted(request, ros):
    """One group of nodes, up with all their parameter services (Graph.wait_up)."""
    g = Graph()
    nodes = start_group(g, request.param)
    try:
        g.wait_up(ros)
    except AssertionError:
        g.close()
        raise
    yield nodes
    g.check_alive()
    g.close()


def test_services_are_listed_with_their_types(ros, hosted, check):
    for h in hosted:
        want = {f"{h.fqn}/{s}" for s in PARAMETER_SERVICES + ("reset",)}
        if h.spec.lifecycle:
            want |= {f"{h.fqn}/{s}" for s in LIFECYCLE_SERVICES}
        extra = {resolve(r, h.fqn): t for r, t in h.spec.services.items()}
        want |= set(extra)
        got = wait_until(lambda: (s := ros.services_of(h.fqn)) and want <= set(s) and s, 20.0) or ros.services_of(h.fqn)
        check(h.fqn, set(got) == want, f"services {sorted(got)} ≠ {sorted(want)}")
        check(h.fqn, got[f"{h.fqn}/reset"] == ["std_srvs/srv/Trigger"], got[f"{h.fqn}/reset"])
        check(h.fqn, got[f"{h.fqn}/describe_parameters"] == ["rcl_interfaces/srv/DescribeParameters"])
        if h.spec.lifecycle:
            check(h.fqn, got[f"{h.fqn}/change_state"] == ["lifecycle_msgs/srv/ChangeState"])
        for name, ty in extra.items():
            check(h.fqn, got.get(name) == [ty], f"service {name}: {got.get(name)} (want {ty})")


def test_publishers_and_subscriptions_with_their_types(ros, hosted, check):
    for h in hosted:
        want_pub = {resolve(r, h.fqn): t for r, (t, _) in h.spec.pubs.items()}
        pubs = wait_until(lambda: (p := ros.publishers_of(h.fqn)) and set(want_pub) <= set(p) and p, 20.0) \
            or ros.publishers_of(h.fqn)
        for name, ty in want_pub.items():
            check(h.fqn, pubs.get(name) == [ty], f"publisher {name}: {pubs.get(name)} (want {ty}); all: {sorted(pubs)}")
        want_sub = {resolve(r, h.fqn): t for r, t in h.spec.subs.items()}
        subs = ros.subscriptions_of(h.fqn)
        for name, ty in want_sub.items():
            if h.in_container and name not in subs:
                continue  # fed in-process by the container (decision 0017)
            check(h.fqn, subs.get(name) == [ty], f"subscription {name}: {subs.get(name)} (want {ty}); all: {sorted(subs)}")


def _offered(ros, topic: str, fqn: str):
    ns, name = fqn.rsplit("/", 1)
    infos = [i for i in ros.node.get_publishers_info_by_topic(topic)
             if i.node_name == name and i.node_namespace == (ns or "/")]
    return infos[0].qos_profile if infos else None


def test_qos_as_rclpy_defaults_and_sensor_data_see_it(ros, hosted, check):
    """Decision 0008 / README QoS table: realtime state and command streams are best effort (a
    default rclpy subscription — reliable — is incompatible, `qos_profile_sensor_data` matches);
    /diagnostics, /parameter_events, ~/transition_event reliable volatile; /rosout reliable
    transient local with a 10 s lifespan. Both rclpy profiles match every reliable topic."""
    for h in hosted:
        for rel, (_ty, kind) in h.spec.pubs.items():
            topic = resolve(rel, h.fqn)
            q = _offered(ros, topic, h.fqn)
            check(h.fqn, q is not None, f"no publisher info for {topic}")
            sensor = qos_check_compatible(q, qos_profile_sensor_data)[0]
            default = qos_check_compatible(q, RCLPY_DEFAULT)[0]
            check(h.fqn, sensor != QoSCompatibility.ERROR, f"{topic}: sensor-data QoS incompatible with {q}")
            if kind in (STATE, COMMAND):
                check(h.fqn, q.reliability == ReliabilityPolicy.BEST_EFFORT, f"{topic}: realtime stream offered {q.reliability}")
                check(h.fqn, default == QoSCompatibility.ERROR, f"{topic}: a reliable reader must not match a best-effort stream")
            else:
                check(h.fqn, q.reliability == ReliabilityPolicy.RELIABLE, f"{topic}: {q.reliability}")
                # WARNING: rclpy cannot tell (Fast DDS reports a remote writer's history as UNKNOWN)
                check(h.fqn, default != QoSCompatibility.ERROR, f"{topic}: default rclpy QoS: {default}")
            if kind == ROSOUT:
                check(h.fqn, q.durability == DurabilityPolicy.TRANSIENT_LOCAL and q.lifespan.nanoseconds == 10_000_000_000,
                      f"/rosout offered {q}")
            elif kind == EVENTS:
                # rcl's rmw_qos_profile_parameter_events: reliable, volatile, keep last 1000; the node's
                # events writer offers that. ros2-client's Node also makes a writer of its own
                # (transient local, keep last 1) that never publishes here: printed, not required
                ns, name = h.fqn.rsplit("/", 1)
                offered = [i.qos_profile for i in ros.node.get_publishers_info_by_topic(topic)
                           if i.node_name == name and i.node_namespace == (ns or "/")]
                check(h.fqn, any(o.durability == DurabilityPolicy.VOLATILE and o.reliability == ReliabilityPolicy.RELIABLE
                                 for o in offered), f"/parameter_events: no reliable volatile writer in {offered}")
                print(f"FIGURE {h.fqn}: /parameter_events writers offer {sorted(o.durability.name for o in offered)}")
            else:
                check(h.fqn, q.durability == DurabilityPolicy.VOLATILE, f"{topic}: {q.durability}")


def test_periodic_streams_arrive_at_their_rate_with_rclpys_bytes(ros, hosted, check):
    """Each periodic stream is received with sensor-data QoS (the rate received is printed, not
    asserted: a timed figure on this shared VM), and every sample's bytes are exactly what rclpy's
    serialize_message makes of the message it decodes (alignment padding excepted)."""
    for h in hosted:
        for rel, nominal_hz in h.spec.periodic.items():
            topic = resolve(rel, h.fqn)
            msg_type = get_message(h.spec.pubs[rel][0])
            got = ros.collect(topic, msg_type, count=500, timeout_s=10.0, raw=True)
            check(h.fqn, len(got) >= 50, f"{topic}: {len(got)} samples in 10 s")
            span = got[-1][0] - got[0][0]
            rate = (len(got) - 1) / span if span > 0 else math.inf
            print(f"FIGURE {topic}: {rate:.0f} Hz received ({len(got)} samples, nominal {nominal_hz:.0f} Hz)")
            for _, raw in got[:50]:
                msg = deserialize_message(raw, msg_type)
                check(h.fqn, same_cdr(serialize_message(msg), raw, msg_type),
                      f"{topic}: rclpy re-serialises {msg} differently:\nours  {raw.hex()}\nrclpy {serialize_message(msg).hex()}")


def _descriptors(ros, fqn):
    names = list(ros.list_parameters(fqn).names)
    return names, ros.get_parameters(fqn, names), ros.get_parameter_types(fqn, names), ros.describe(fqn, names)


def test_parameters_list_get_types_describe(ros, hosted, check):
    for h in hosted:
        names, values, types, descs = _descriptors(ros, h.fqn)
        check(h.fqn, len(names) >= 20 and {"use_sim_time", "time_mode"} <= set(names), f"{len(names)} parameters: {names[:10]}…")
        check(h.fqn, len(values) == len(names) and all(v.type != ParameterType.PARAMETER_NOT_SET for v in values),
              "every listed parameter has a value")
        check(h.fqn, types == [v.type for v in values], "get_parameter_types agrees with get_parameters")
        check(h.fqn, [d.name for d in descs] == names and [d.type for d in descs] == types, "descriptors name and type")
        ranged = [d for d in descs if d.floating_point_range or d.integer_range]
        check(h.fqn, ranged, "some parameters are described with a range")
        for d in ranged:
            r = (d.floating_point_range or d.integer_range)[0]
            check(h.fqn, r.from_value <= r.to_value, f"{d.name}: range {r}")
        read_only = {d.name for d in descs if d.read_only}
        check(h.fqn, "time_mode" in read_only and "use_sim_time" not in read_only, f"read-only: {sorted(read_only)}")
        check(h.fqn, all(d.description for d in descs if d.name != "use_sim_time"),
              f"undescribed: {[d.name for d in descs if not d.description]}")
        print(f"FIGURE {h.fqn}: {len(names)} parameters, {len(ranged)} with a range, {len(read_only)} read-only")


def _writable_double(ros, fqn):
    """A live double parameter, one with a range if there is one: (name, value, range or None)."""
    names, values, _types, descs = _descriptors(ros, fqn)
    live = [(n, v.double_value, d.floating_point_range[0] if d.floating_point_range else None)
            for n, v, d in zip(names, values, descs) if v.type == ParameterType.PARAMETER_DOUBLE and not d.read_only]
    live.sort(key=lambda x: x[2] is None)
    if not live:
        raise AssertionError(f"{fqn}: no live double parameter")
    return live[0]


def test_set_refusals_and_parameter_events(ros, hosted, check):
    for h in hosted:
        name, value, rng = _writable_double(ros, h.fqn)
        events: list = []
        sub = ros.node.create_subscription(ParameterEvent, "/parameter_events", events.append, 1000)
        try:
            time.sleep(0.5)  # matched before the set
            if rng is None or rng.from_value == rng.to_value:
                new = value * 0.9 if value else 0.5
            else:  # a value inside the range, other than the current one
                new = next(x for x in (rng.from_value + f * (rng.to_value - rng.from_value) for f in (0.37, 0.41)) if x != value)
            r = ros.set(h.fqn, name, new)
            check(h.fqn, r.successful, f"set {name}={new}: {r.reason}")
            check(h.fqn, ros.get(h.fqn, name) == new, f"{name} after set")
            ev = wait_until(lambda: [e for e in events if e.node == h.fqn and
                                     any(p.name == name for p in e.changed_parameters)], 10.0)
            check(h.fqn, ev, f"/parameter_events: no change of {name} from {h.fqn} (seen: {[e.node for e in events]})")
            check(h.fqn, value_of([p for p in ev[0].changed_parameters if p.name == name][0].value) == new)
            # refusals, each naming the parameter; nothing changes
            wrong = ros.set(h.fqn, name, "fast")
            check(h.fqn, not wrong.successful and name in wrong.reason and "string" in wrong.reason, wrong.reason)
            if rng is not None:
                beyond = ros.set(h.fqn, name, rng.to_value + 1.0 + abs(rng.to_value))
                check(h.fqn, not beyond.successful and name in beyond.reason and "outside" in beyond.reason, beyond.reason)
            unknown = ros.set(h.fqn, "no_such_parameter", 1.0)
            check(h.fqn, not unknown.successful and "no_such_parameter" in unknown.reason, unknown.reason)
            ro = ros.set(h.fqn, "time_mode", "lockstep")
            check(h.fqn, not ro.successful and "read-only" in ro.reason, ro.reason)
            atomic = ros.set_atomically(h.fqn, [param(name, value), param("no_such_parameter", 1.0)])
            check(h.fqn, not atomic.successful and "no_such_parameter" in atomic.reason, atomic.reason)
            check(h.fqn, ros.get(h.fqn, name) == new, "refused sets changed nothing")
            ok = ros.set_atomically(h.fqn, [param(name, value)])
            check(h.fqn, ok.successful and ros.get(h.fqn, name) == value, ok.reason)
        finally:
            ros.node.destroy_subscription(sub)


def test_rosout_and_diagnostics(ros, hosted, check):
    for h in hosted:
        ns, name = h.fqn.rsplit("/", 1)
        diag = ros.samples("/diagnostics", DiagnosticArray, count=1, timeout_s=15.0, qos=10,
                           until=lambda ms: any(s.name.startswith(f"{name}:") for m in ms for s in m.status))
        statuses = [s for m in diag for s in m.status if s.name.startswith(f"{name}:")]
        arrays = ros.collect("/diagnostics", DiagnosticArray, count=200, timeout_s=15.0, qos=10,
                             until=lambda ms: any(s.name.startswith(f"{name}:") for m in ms for s in m.status))
        statuses += [s for _, m in arrays for s in m.status if s.name.startswith(f"{name}:")]
        check(h.fqn, statuses, f"/diagnostics: no status of {name}")
        check(h.fqn, all(s.values for s in statuses), "diagnostic statuses carry key/values")
        # /rosout: a refused set is logged by the node (rcl's Log with the node's name)
        logs: list = []
        sub = ros.node.create_subscription(Log, "/rosout", logs.append,
                                           QoSProfile(depth=1000, durability=DurabilityPolicy.TRANSIENT_LOCAL))
        try:
            got = wait_until(lambda: [m for m in logs if m.name in (name, h.fqn.lstrip("/").replace("/", "."))], 10.0)
            check(h.fqn, got, f"/rosout: nothing from {h.fqn} (names seen: {sorted({m.name for m in logs})})")
        finally:
            ros.node.destroy_subscription(sub)


def test_reset_service_answers(ros, hosted, check):
    for h in hosted:
        r = ros.call(Trigger, f"{h.fqn}/reset")
        check(h.fqn, r.success or r.message, f"~/reset: {r}")
        print(f"FIGURE {h.fqn}/reset: success={r.success} message={r.message!r}")
