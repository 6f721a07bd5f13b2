"""One rclpy node for a test, spinning in a background thread, and the helpers a test needs."""

from __future__ import annotations

import math
import queue
import threading
import time
from typing import Any, Callable, Iterable, Optional, TypeVar

from . import env  # noqa: F401  (before rclpy)

import rclpy
from rclpy.executors import MultiThreadedExecutor, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, qos_profile_sensor_data
from rcl_interfaces.msg import ParameterType, ParameterValue
from rcl_interfaces.srv import (DescribeParameters, GetParameters, GetParameterTypes, ListParameters, SetParameters,
                                SetParametersAtomically)
from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState, GetAvailableStates, GetAvailableTransitions, GetState

T = TypeVar("T")

PARAMETER_SERVICES = ("describe_parameters", "get_parameter_types", "get_parameters", "list_parameters",
                      "set_parameters", "set_parameters_atomically")
LIFECYCLE_SERVICES = ("change_state", "get_available_states", "get_available_transitions", "get_state")


class NotFound(AssertionError):
    """A node, service or sample the test waited for did not come: the test fails."""


def wait_until(cond: Callable[[], Optional[T]], timeout_s: float, period_s: float = 0.01) -> Optional[T]:
    end = time.monotonic() + timeout_s
    while True:
        v = cond()
        if v:
            return v
        if time.monotonic() >= end:
            return None
        time.sleep(period_s)


def split(fqn: str) -> tuple[str, str]:
    """'/elbow/plant_sim' → ('/elbow', 'plant_sim')"""
    ns, _, name = fqn.rpartition("/")
    return ns or "/", name


def value_of(v: ParameterValue) -> Any:
    """A ParameterValue as a Python value (what `ros2 param get` prints)."""
    return {
        ParameterType.PARAMETER_NOT_SET: lambda: None,
        ParameterType.PARAMETER_BOOL: lambda: v.bool_value,
        ParameterType.PARAMETER_INTEGER: lambda: v.integer_value,
        ParameterType.PARAMETER_DOUBLE: lambda: v.double_value,
        ParameterType.PARAMETER_STRING: lambda: v.string_value,
        ParameterType.PARAMETER_BYTE_ARRAY: lambda: list(v.byte_array_value),
        ParameterType.PARAMETER_BOOL_ARRAY: lambda: list(v.bool_array_value),
        ParameterType.PARAMETER_INTEGER_ARRAY: lambda: list(v.integer_array_value),
        ParameterType.PARAMETER_DOUBLE_ARRAY: lambda: list(v.double_array_value),
        ParameterType.PARAMETER_STRING_ARRAY: lambda: list(v.string_array_value),
    }[v.type]()


def param(name: str, value: Any):
    """An rcl_interfaces Parameter message; the type follows the Python value (1.0 double, 1 integer)."""
    return Parameter(name, value=value).to_parameter_msg()


class RosSession:
    """An rclpy context and node (`node`), spun by a single-threaded executor in a daemon thread.

    Callbacks run one at a time on that thread and must not block (a test waits on its own
    thread: `call` waits for the future there). Single-threaded on purpose: rclpy's
    MultiThreadedExecutor hands every callback to a thread pool, and on this 2-core VM under load
    it delivered 236-719 of a 1 kHz topic's samples per second where the single-threaded one
    delivered 796-998 (decision 0020, "Session throughput"; `bench_rclpy.py --throughput-only`)."""

    def __init__(self, name: str = "limbact_test", executor_threads: int = 1):
        """`executor_threads` > 1: a MultiThreadedExecutor with that many threads instead (for a
        test whose callbacks block, and as the baseline of the throughput benchmark)."""
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node: Node = rclpy.create_node(name, context=self.context)
        self.executor = (MultiThreadedExecutor(num_threads=executor_threads, context=self.context)
                         if executor_threads > 1 else SingleThreadedExecutor(context=self.context))
        self.executor.add_node(self.node)
        self._closing = False
        # entities are destroyed on the spinner thread, between two waits: destroyed from another
        # thread while the executor waits on it, an entity's event handler stays in the wait set
        # and every later wait raises InvalidHandle (a hot loop that starved the whole session)
        self._pending: queue.SimpleQueue = queue.SimpleQueue()
        # wakes the executor's wait at once when something is pending (else it would run only
        # when the wait's 50 ms timeout ends: every fresh client's call would take 50 ms longer)
        self._wake = self.node.create_guard_condition(lambda: None)
        for name in ("destroy_subscription", "destroy_publisher", "destroy_client", "destroy_service",
                     "destroy_timer"):
            setattr(self.node, name, self._on_spinner_thread(getattr(self.node, name)))
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _on_spinner_thread(self, destroy):
        def call(entity):
            if threading.current_thread() is self._thread or not self._thread.is_alive():
                return destroy(entity)
            done, box = threading.Event(), {}
            self._pending.put((lambda: destroy(entity), done, box))
            self._wake.trigger()
            if not done.wait(10.0):
                raise TimeoutError(f"the spinner did not run {destroy.__name__} within 10 s")
            if "error" in box:
                raise box["error"]
            return box.get("result")
        return call

    def _run_pending(self) -> None:
        while True:
            try:
                fn, done, box = self._pending.get_nowait()
            except queue.Empty:
                return
            try:
                box["result"] = fn()
            except Exception as e:  # handed back to the caller
                box["error"] = e
            done.set()

    def _spin(self) -> None:
        """Spins until close(); an exception from one callback or wait (e.g. an entity destroyed
        while the executor waited on it) is printed and spinning goes on, so that the session
        never goes deaf for the rest of a run."""
        import sys
        import traceback
        while self.context.ok() and not self._closing:
            self._run_pending()
            try:
                self.executor.spin_once(timeout_sec=0.05)
            except Exception:
                if self._closing or not self.context.ok():
                    break
                sys.stderr.write("limbact_testing: the executor raised, spinning on:\n" + traceback.format_exc())
                time.sleep(0.01)  # never a hot loop
        self._run_pending()

    def close(self) -> None:
        self._closing = True
        self._thread.join(timeout=5)
        self.executor.shutdown(timeout_sec=2)
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)
        self._thread.join(timeout=5)

    # ------------------------------------------------------------------ graph
    def nodes(self) -> set[str]:
        return {f"{ns.rstrip('/')}/{n}" for n, ns in self.node.get_node_names_and_namespaces()}

    def wait_for_node(self, fqn: str, timeout_s: float = 20.0) -> None:
        if not wait_until(lambda: fqn in self.nodes(), timeout_s):
            raise NotFound(f"node {fqn} not seen within {timeout_s} s; nodes seen: {sorted(self.nodes())}")

    def services_of(self, fqn: str) -> dict[str, list[str]]:
        ns, name = split(fqn)
        try:
            return dict(self.node.get_service_names_and_types_by_node(name, ns))
        except Exception:  # the node is not (yet) in the graph
            return {}

    def publishers_of(self, fqn: str) -> dict[str, list[str]]:
        ns, name = split(fqn)
        try:
            return dict(self.node.get_publisher_names_and_types_by_node(name, ns))
        except Exception:
            return {}

    def subscriptions_of(self, fqn: str) -> dict[str, list[str]]:
        ns, name = split(fqn)
        try:
            return dict(self.node.get_subscriber_names_and_types_by_node(name, ns))
        except Exception:
            return {}

    def wait_for_services(self, fqn: str, names: Iterable[str] = PARAMETER_SERVICES, timeout_s: float = 20.0) -> dict:
        """Waits until the node's graph entry lists every `fqn/<name>`; returns all its services."""
        want = {f"{fqn}/{n}" for n in names}
        self.wait_for_node(fqn, timeout_s)
        got = wait_until(lambda: (s := self.services_of(fqn)) and want <= set(s) and s, timeout_s)
        if not got:
            missing = sorted(want - set(self.services_of(fqn)))
            topics = {t for t, _ in self.node.get_topic_names_and_types(no_demangle=True)}
            dds = {m: (f"rq{m}Request" in topics, f"rr{m}Reply" in topics) for m in missing}
            raise NotFound(f"{fqn}: services {missing} not in the node's graph entry within {timeout_s} s; "
                           f"their DDS request/reply topics known: {dds}")
        return got

    # ------------------------------------------------------------------ services
    def call(self, srv_type, name: str, request=None, timeout_s: float = 15.0):
        """Calls a service from a fresh client (as each `ros2 service call` is a new client), waits
        for the server first; raises NotFound when there is no server or no answer in time."""
        client = self.node.create_client(srv_type, name)
        try:
            start = time.monotonic()
            if not client.wait_for_service(timeout_sec=timeout_s):
                raise NotFound(f"no server of {name} within {timeout_s} s")
            future = client.call_async(request if request is not None else srv_type.Request())
            done = threading.Event()
            future.add_done_callback(lambda _f: done.set())
            if not done.wait(max(0.1, timeout_s - (time.monotonic() - start))):
                raise NotFound(f"{name}: no answer within {timeout_s} s")
            return future.result()
        finally:
            self.node.destroy_client(client)

    # parameters (`ros2 param …`)
    def list_parameters(self, fqn: str, prefixes=(), depth: int = 0):
        return self.call(ListParameters, f"{fqn}/list_parameters",
                         ListParameters.Request(prefixes=list(prefixes), depth=depth)).result

    def get_parameters(self, fqn: str, names: Iterable[str]) -> list:
        return list(self.call(GetParameters, f"{fqn}/get_parameters", GetParameters.Request(names=list(names))).values)

    def get(self, fqn: str, name: str) -> Any:
        return value_of(self.get_parameters(fqn, [name])[0])

    def get_parameter_types(self, fqn: str, names: Iterable[str]) -> list[int]:
        return list(self.call(GetParameterTypes, f"{fqn}/get_parameter_types",
                              GetParameterTypes.Request(names=list(names))).types)

    def describe(self, fqn: str, names: Iterable[str]) -> list:
        return list(self.call(DescribeParameters, f"{fqn}/describe_parameters",
                              DescribeParameters.Request(names=list(names))).descriptors)

    def set_parameters(self, fqn: str, params: dict | list) -> list:
        """Results (successful, reason) of `set_parameters`, one per parameter."""
        msgs = [param(k, v) for k, v in params.items()] if isinstance(params, dict) else list(params)
        return list(self.call(SetParameters, f"{fqn}/set_parameters", SetParameters.Request(parameters=msgs)).results)

    def set(self, fqn: str, name: str, value: Any):
        return self.set_parameters(fqn, {name: value})[0]

    def set_atomically(self, fqn: str, params: dict | list):
        msgs = [param(k, v) for k, v in params.items()] if isinstance(params, dict) else list(params)
        return self.call(SetParametersAtomically, f"{fqn}/set_parameters_atomically",
                         SetParametersAtomically.Request(parameters=msgs)).result

    # lifecycle (`ros2 lifecycle …`)
    def lifecycle_state(self, fqn: str) -> str:
        return self.call(GetState, f"{fqn}/get_state").current_state.label

    def available_transitions(self, fqn: str) -> list[str]:
        r = self.call(GetAvailableTransitions, f"{fqn}/get_available_transitions")
        return [t.transition.label for t in r.available_transitions]

    def available_states(self, fqn: str) -> list[str]:
        return [s.label for s in self.call(GetAvailableStates, f"{fqn}/get_available_states").available_states]

    def change_state(self, fqn: str, label: str = "", transition_id: int = 0) -> bool:
        r = self.call(ChangeState, f"{fqn}/change_state",
                      ChangeState.Request(transition=Transition(id=transition_id, label=label)))
        return r.success

    # ------------------------------------------------------------------ topics
    def collect(self, topic: str, msg_type, count: int = 1, timeout_s: float = 10.0,
                qos: QoSProfile | int = qos_profile_sensor_data, raw: bool = False,
                until: Optional[Callable[[list], bool]] = None) -> list:
        """Subscribes, returns the first `count` samples (fewer on timeout) as (receive time s, msg);
        `raw` gives the serialized CDR bytes instead of the message."""
        got: list = []
        lock = threading.Lock()
        enough = threading.Event()

        def cb(msg):
            with lock:
                if len(got) < count:
                    got.append((time.monotonic(), msg))
                if len(got) >= count or (until is not None and until([m for _, m in got])):
                    enough.set()

        sub = self.node.create_subscription(msg_type, topic, cb, qos, raw=raw)
        try:
            enough.wait(timeout_s)
        finally:
            self.node.destroy_subscription(sub)
        with lock:
            return list(got)

    def samples(self, topic: str, msg_type, count: int = 1, timeout_s: float = 10.0, **kw) -> list:
        """Like `collect`, the messages only; raises NotFound when fewer than `count` came."""
        got = [m for _, m in self.collect(topic, msg_type, count, timeout_s, **kw)]
        if len(got) < count:
            raise NotFound(f"{topic}: {len(got)} of {count} samples within {timeout_s} s")
        return got

    def stamp_now(self):
        """A fresh header stamp (wall clock, as a realtime node expects)."""
        return self.node.get_clock().now().to_msg()


def rise_time_s(t_s: list[float], y: list[float], y0: float, y1: float, t_step_s: float) -> Optional[float]:
    """10 % → 90 % rise time of a step from y0 to y1 applied at t_step_s, crossings linearly
    interpolated (the definition of limbact_experiments::metrics::step_metrics); None if not reached."""
    sign = math.copysign(1.0, y1 - y0)
    pts = [(t, (v - y0) * sign) for t, v in zip(t_s, y) if t >= t_step_s and math.isfinite(v)]
    size = abs(y1 - y0)

    def reach(level: float) -> Optional[float]:
        for i in range(1, len(pts)):
            (ta, ya), (tb, yb) = pts[i - 1], pts[i]
            if yb >= level:
                if ya >= level:
                    return ta
                return ta + (level - ya) / (yb - ya) * (tb - ta)
        return None

    t10, t90 = reach(0.1 * size), reach(0.9 * size)
    return None if t10 is None or t90 is None else t90 - t10


class ReferenceStream:
    """Publishes PositionReference at `rate_hz` from a background thread with fresh stamps;
    `value_rad` and `stamp_offset_s` (negative: a stale stamp) can be changed while it runs."""

    def __init__(self, session: "RosSession", topic: str, rate_hz: float = 100.0, value_rad: float = 0.0):
        from limbact_interfaces.msg import PositionReference
        from std_msgs.msg import Header
        self._msg, self._header = PositionReference, Header
        self.session, self.period_s = session, 1.0 / rate_hz
        self.value_rad, self.stamp_offset_s, self.sent = value_rad, 0.0, 0
        self.pub = session.node.create_publisher(PositionReference, topic, qos_profile_sensor_data)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        start = time.monotonic()
        while not self._stop.is_set():
            t = self.session.node.get_clock().now().nanoseconds + int(self.stamp_offset_s * 1e9)
            stamp = self._header().stamp.__class__(sec=t // 1_000_000_000, nanosec=t % 1_000_000_000)
            self.pub.publish(self._msg(header=self._header(stamp=stamp), position_rad=self.value_rad))
            self.sent += 1
            time.sleep(max(0.0, start + self.sent * self.period_s - time.monotonic()))

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2)
        self.session.node.destroy_publisher(self.pub)


def latest_status(session: "RosSession", name_prefix: str, timeout_s: float = 10.0):
    """The newest /diagnostics status whose name starts with `name_prefix` (within `timeout_s`),
    as (message, {key: value}); raises NotFound when none came."""
    from diagnostic_msgs.msg import DiagnosticArray
    got = session.collect("/diagnostics", DiagnosticArray, count=1000, timeout_s=timeout_s, qos=10,
                          until=lambda ms: any(s.name.startswith(name_prefix) for m in ms for s in m.status))
    # a node's /diagnostics also carries its `<node>: dds security` status (decision 0022); that one
    # only when asked for by name
    own = "dds security" in name_prefix
    found = [s for _, m in got for s in m.status
             if s.name.startswith(name_prefix) and (own or not s.name.endswith("dds security"))]
    if not found:
        raise NotFound(f"/diagnostics: no status named {name_prefix}… within {timeout_s} s")
    s = found[-1]
    return s.message, {kv.key: kv.value for kv in s.values}
