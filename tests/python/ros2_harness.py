"""A small stand-in for rclpy / ros2cli built on Eclipse Cyclone DDS's Python binding, speaking the
rmw_cyclonedds conventions: topic prefixes rt/ rq/ rr/, rosidl DDS type names, plain CDR, the
16-byte {client id, sequence} service header, and ros_discovery_info for the node graph.

Only what the interop tests need: list nodes, list topics with types, echo/publish a topic, and
call the rcl_interfaces parameter services.
"""



import itertools
import os
import time
from dataclasses import dataclass, field
from typing import Callable, List, Optional, TypeVar

import cyclonedds.idl.types as t
from cyclonedds.builtin import BuiltinDataReader, BuiltinTopicDcpsPublication, BuiltinTopicDcpsSubscription
from cyclonedds.core import Qos, Policy
from cyclonedds.domain import DomainParticipant
from cyclonedds.idl import IdlStruct
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration


# ---------------------------------------------------------------- message types (rosidl names)

@dataclass
class Time(IdlStruct, typename="builtin_interfaces::msg::dds_::Time_"):
    sec: t.int32 = 0
    nanosec: t.uint32 = 0


@dataclass
class Header(IdlStruct, typename="std_msgs::msg::dds_::Header_"):
    stamp: Time = field(default_factory=Time)
    frame_id: str = ""


@dataclass
class JointState(IdlStruct, typename="sensor_msgs::msg::dds_::JointState_"):
    header: Header = field(default_factory=Header)
    name: t.sequence[str] = field(default_factory=list)
    position: t.sequence[t.float64] = field(default_factory=list)
    velocity: t.sequence[t.float64] = field(default_factory=list)
    effort: t.sequence[t.float64] = field(default_factory=list)


@dataclass
class Clock(IdlStruct, typename="rosgraph_msgs::msg::dds_::Clock_"):
    clock: Time = field(default_factory=Time)


@dataclass
class KeyValue(IdlStruct, typename="diagnostic_msgs::msg::dds_::KeyValue_"):
    key: str = ""
    value: str = ""


@dataclass
class DiagnosticStatus(IdlStruct, typename="diagnostic_msgs::msg::dds_::DiagnosticStatus_"):
    level: t.uint8 = 0
    name: str = ""
    message: str = ""
    hardware_id: str = ""
    values: t.sequence[KeyValue] = field(default_factory=list)


@dataclass
class DiagnosticArray(IdlStruct, typename="diagnostic_msgs::msg::dds_::DiagnosticArray_"):
    header: Header = field(default_factory=Header)
    status: t.sequence[DiagnosticStatus] = field(default_factory=list)


@dataclass
class ValveCommand(IdlStruct, typename="limbact_interfaces::msg::dds_::ValveCommand_"):
    header: Header = field(default_factory=Header)
    u_v: t.float64 = 0.0


@dataclass
class HydraulicState(IdlStruct, typename="limbact_interfaces::msg::dds_::HydraulicState_"):
    header: Header = field(default_factory=Header)
    spool_position_m: t.float64 = 0.0
    spool_velocity_m_s: t.float64 = 0.0
    valve_port_flow_a_m3_s: t.float64 = 0.0  # into hose A
    valve_port_flow_b_m3_s: t.float64 = 0.0  # into hose B
    valve_port_pressure_a_pa: t.float64 = 0.0
    valve_port_pressure_b_pa: t.float64 = 0.0
    chamber_pressure_a_pa: t.float64 = 0.0
    chamber_pressure_b_pa: t.float64 = 0.0
    supply_pressure_pa: t.float64 = 0.0
    actuator_torque_nm: t.float64 = 0.0
    spring_torque_nm: t.float64 = 0.0
    valve_command_v: t.float64 = 0.0
    min_pressure_pa: t.float64 = 0.0
    cavitation: bool = False


# parameter types (rcl_interfaces)
NOT_SET, BOOL, INTEGER, DOUBLE, STRING = 0, 1, 2, 3, 4
BYTE_ARRAY, BOOL_ARRAY, INTEGER_ARRAY, DOUBLE_ARRAY, STRING_ARRAY = 5, 6, 7, 8, 9


@dataclass
class ParameterValue(IdlStruct, typename="rcl_interfaces::msg::dds_::ParameterValue_"):
    type: t.uint8 = 0
    bool_value: bool = False
    integer_value: t.int64 = 0
    double_value: t.float64 = 0.0
    string_value: str = ""
    byte_array_value: t.sequence[t.uint8] = field(default_factory=list)
    bool_array_value: t.sequence[bool] = field(default_factory=list)
    integer_array_value: t.sequence[t.int64] = field(default_factory=list)
    double_array_value: t.sequence[t.float64] = field(default_factory=list)
    string_array_value: t.sequence[str] = field(default_factory=list)


@dataclass
class Parameter(IdlStruct, typename="rcl_interfaces::msg::dds_::Parameter_"):
    name: str = ""
    value: ParameterValue = field(default_factory=ParameterValue)


@dataclass
class SetParametersResult(IdlStruct, typename="rcl_interfaces::msg::dds_::SetParametersResult_"):
    successful: bool = False
    reason: str = ""


@dataclass
class ListParametersResult(IdlStruct, typename="rcl_interfaces::msg::dds_::ListParametersResult_"):
    names: t.sequence[str] = field(default_factory=list)
    prefixes: t.sequence[str] = field(default_factory=list)


@dataclass
class FloatingPointRange(IdlStruct, typename="rcl_interfaces::msg::dds_::FloatingPointRange_"):
    from_value: t.float64 = 0.0
    to_value: t.float64 = 0.0
    step: t.float64 = 0.0


@dataclass
class IntegerRange(IdlStruct, typename="rcl_interfaces::msg::dds_::IntegerRange_"):
    from_value: t.int64 = 0
    to_value: t.int64 = 0
    step: t.uint64 = 0


@dataclass
class ParameterDescriptor(IdlStruct, typename="rcl_interfaces::msg::dds_::ParameterDescriptor_"):
    name: str = ""
    type: t.uint8 = 0
    description: str = ""
    additional_constraints: str = ""
    read_only: bool = False
    dynamic_typing: bool = False
    floating_point_range: t.sequence[FloatingPointRange, 1] = field(default_factory=list)
    integer_range: t.sequence[IntegerRange, 1] = field(default_factory=list)


@dataclass
class ParameterEvent(IdlStruct, typename="rcl_interfaces::msg::dds_::ParameterEvent_"):
    stamp: Time = field(default_factory=Time)
    node: str = ""
    new_parameters: t.sequence[Parameter] = field(default_factory=list)
    changed_parameters: t.sequence[Parameter] = field(default_factory=list)
    deleted_parameters: t.sequence[Parameter] = field(default_factory=list)


# Service parts as rmw_cyclonedds puts them on the wire: the 16-byte header, then the fields.
@dataclass
class GetParametersRequest(IdlStruct, typename="rcl_interfaces::srv::dds_::GetParameters_Request_"):
    client_id: t.uint64 = 0
    seq: t.int64 = 0
    names: t.sequence[str] = field(default_factory=list)


@dataclass
class GetParametersResponse(IdlStruct, typename="rcl_interfaces::srv::dds_::GetParameters_Response_"):
    client_id: t.uint64 = 0
    seq: t.int64 = 0
    values: t.sequence[ParameterValue] = field(default_factory=list)


@dataclass
class SetParametersRequest(IdlStruct, typename="rcl_interfaces::srv::dds_::SetParameters_Request_"):
    client_id: t.uint64 = 0
    seq: t.int64 = 0
    parameters: t.sequence[Parameter] = field(default_factory=list)


@dataclass
class SetParametersResponse(IdlStruct, typename="rcl_interfaces::srv::dds_::SetParameters_Response_"):
    client_id: t.uint64 = 0
    seq: t.int64 = 0
    results: t.sequence[SetParametersResult] = field(default_factory=list)


@dataclass
class ListParametersRequest(IdlStruct, typename="rcl_interfaces::srv::dds_::ListParameters_Request_"):
    client_id: t.uint64 = 0
    seq: t.int64 = 0
    prefixes: t.sequence[str] = field(default_factory=list)
    depth: t.uint64 = 0


@dataclass
class ListParametersResponse(IdlStruct, typename="rcl_interfaces::srv::dds_::ListParameters_Response_"):
    client_id: t.uint64 = 0
    seq: t.int64 = 0
    result: ListParametersResult = field(default_factory=ListParametersResult)


@dataclass
class DescribeParametersRequest(IdlStruct, typename="rcl_interfaces::srv::dds_::DescribeParameters_Request_"):
    client_id: t.uint64 = 0
    seq: t.int64 = 0
    names: t.sequence[str] = field(default_factory=list)


@dataclass
class DescribeParametersResponse(IdlStruct, typename="rcl_interfaces::srv::dds_::DescribeParameters_Response_"):
    client_id: t.uint64 = 0
    seq: t.int64 = 0
    descriptors: t.sequence[ParameterDescriptor] = field(default_factory=list)


@dataclass
class TriggerRequest(IdlStruct, typename="std_srvs::srv::dds_::Trigger_Request_"):
    client_id: t.uint64 = 0
    seq: t.int64 = 0
    structure_needs_at_least_one_member: t.uint8 = 0


@dataclass
class TriggerResponse(IdlStruct, typename="std_srvs::srv::dds_::Trigger_Response_"):
    client_id: t.uint64 = 0
    seq: t.int64 = 0
    success: bool = False
    message: str = ""


# graph (rmw_dds_common, Jazzy: 16-byte Gid)
@dataclass
class Gid(IdlStruct, typename="rmw_dds_common::msg::dds_::Gid_"):
    data: t.array[t.uint8, 16] = field(default_factory=lambda: [0] * 16)


@dataclass
class NodeEntitiesInfo(IdlStruct, typename="rmw_dds_common::msg::dds_::NodeEntitiesInfo_"):
    node_namespace: str = ""
    node_name: str = ""
    reader_gid_seq: t.sequence[Gid] = field(default_factory=list)
    writer_gid_seq: t.sequence[Gid] = field(default_factory=list)


@dataclass
class ParticipantEntitiesInfo(IdlStruct, typename="rmw_dds_common::msg::dds_::ParticipantEntitiesInfo_"):
    gid: Gid = field(default_factory=Gid)
    node_entities_info_seq: t.sequence[NodeEntitiesInfo] = field(default_factory=list)


# ---------------------------------------------------------------- QoS profiles

def qos(reliable: bool = True, transient_local: bool = False, depth: int = 10) -> Qos:
    return Qos(
        Policy.Reliability.Reliable(duration(milliseconds=100)) if reliable else Policy.Reliability.BestEffort,
        Policy.Durability.TransientLocal if transient_local else Policy.Durability.Volatile,
        Policy.History.KeepLast(depth),
        Policy.DataRepresentation(use_cdrv0_representation=True),
    )


SERVICE_QOS = qos(True, False, 10)

T = TypeVar("T")


def wait_until(cond: Callable[[], Optional[T]], timeout_s: float, period_s: float = 0.005) -> Optional[T]:
    """Polls `cond` until it returns something truthy or the timeout passes."""
    end = time.monotonic() + timeout_s
    while True:
        v = cond()
        if v:
            return v
        if time.monotonic() >= end:
            return None
        time.sleep(period_s)


def ros_type_of(dds_type: str) -> str:
    """`pkg::msg::dds_::Name_` → `pkg/msg/Name`."""
    parts = dds_type.split("::")
    if len(parts) == 4 and parts[2] == "dds_" and parts[3].endswith("_"):
        return f"{parts[0]}/{parts[1]}/{parts[3][:-1]}"
    return dds_type


class RosGraph:
    """One DDS participant playing a ROS 2 tool."""

    _client_ids = itertools.count(0x5EED_0000_0000_0001)

    def __init__(self, domain_id: int):
        self.dp = DomainParticipant(domain_id)
        self._discovery_topic = Topic(self.dp, "ros_discovery_info", ParticipantEntitiesInfo)
        self._discovery = DataReader(self.dp, self._discovery_topic, qos=qos(True, True, 100))
        self._participants: dict[bytes, ParticipantEntitiesInfo] = {}
        self._publications = BuiltinDataReader(self.dp, BuiltinTopicDcpsPublication)
        self._subscriptions = BuiltinDataReader(self.dp, BuiltinTopicDcpsSubscription)
        self._reader_topics: dict[bytes, str] = {}
        self._writer_topics: dict[bytes, str] = {}
        self._topics: dict[str, set[str]] = {}
        self._offered: dict[str, dict[bytes, Qos]] = {}

    # graph
    def nodes(self):
        """(namespace, name) of every node announced in ros_discovery_info."""
        for s in self._discovery.take(N=100):
            self._participants[bytes(s.gid.data)] = s
        return sorted({(n.node_namespace, n.node_name) for p in self._participants.values() for n in p.node_entities_info_seq})

    def node_endpoints(self, namespace: str, name: str) -> tuple[set[str], set[str]]:
        """(reader topics, writer topics) of one node, as rmw_dds_common's graph cache (what `ros2
        node info` reads) knows them: the last ros_discovery_info of each participant lists the
        node's reader and writer GIDs; the DDS discovery data gives each GID's topic."""
        self.nodes()
        for ep in self._subscriptions.take(N=500):
            self._reader_topics[bytes(ep.key.bytes)[:16]] = ep.topic_name
        for ep in self._publications.take(N=500):
            self._writer_topics[bytes(ep.key.bytes)[:16]] = ep.topic_name
            if ep.topic_name.startswith("rt/"):
                self._topics.setdefault(ep.topic_name[2:], set()).add(ros_type_of(ep.type_name))
                self._offered.setdefault(ep.topic_name[2:], {})[bytes(ep.key.bytes)] = ep.qos
        readers, writers = set(), set()
        for p in self._participants.values():
            for n in p.node_entities_info_seq:
                if (n.node_namespace, n.node_name) == (namespace, name):
                    readers |= {self._reader_topics.get(bytes(g.data)) for g in n.reader_gid_seq}
                    writers |= {self._writer_topics.get(bytes(g.data)) for g in n.writer_gid_seq}
        return readers - {None}, writers - {None}

    def node_service_servers(self, namespace: str, name: str) -> set[str]:
        """The service servers `ros2 node info` lists: a reader of `rq<name>Request` among the node's
        readers, with a writer of `rr<name>Reply` among its writers, serves `<name>`."""
        readers, writers = self.node_endpoints(namespace, name)
        return {t[2:-len("Request")] for t in readers
                if t.startswith("rq/") and t.endswith("Request") and f"rr{t[2:-len('Request')]}Reply" in writers}

    def topics(self):
        """ROS topic name → ROS type names, as `ros2 topic list -t` (publications seen so far)."""
        for ep in self._publications.take(N=200):
            name = ep.topic_name
            if name.startswith("rt/"):
                self._topics.setdefault(name[2:], set()).add(ros_type_of(ep.type_name))
                self._offered.setdefault(name[2:], {})[bytes(ep.key.bytes)] = ep.qos
        return self._topics

    def offered_qos(self, topic: str) -> list:
        """The QoS of every publisher of a ROS topic seen so far."""
        self.topics()
        return list(self._offered.get(topic, {}).values())

    def adapted_qos(self, topic: str, timeout_s: float = 10.0) -> Qos:
        """The QoS `ros2 topic echo` picks when none is given: waits for the topic's publishers,
        then reliable only if every publisher offers it, transient local likewise (ros2cli's
        choose_qos); best effort / volatile when no publisher is found in time."""
        offered = wait_until(lambda: self.offered_qos(topic), timeout_s) or []
        reliable = bool(offered) and all(not isinstance(q[Policy.Reliability], type(Policy.Reliability.BestEffort)) for q in offered)
        transient = bool(offered) and all(q[Policy.Durability] == Policy.Durability.TransientLocal for q in offered)
        return qos(reliable, transient, 10)

    # topics
    def echo(self, topic: str, msg_type: type, timeout_s: float = 10.0, reliable: Optional[bool] = None, count: int = 1) -> list:
        """Subscribes to a ROS topic and returns the first `count` messages (or fewer on timeout).
        `reliable=None` adapts to the publishers as `ros2 topic echo` does; True / False ask for
        reliable / best effort (`--qos-reliability`)."""
        tp = Topic(self.dp, "rt" + topic, msg_type)
        chosen = self.adapted_qos(topic, timeout_s) if reliable is None else qos(reliable, False, 10)
        reader = DataReader(self.dp, tp, qos=chosen)
        got: list = []

        def more():
            got.extend(reader.take(N=count))
            return len(got) >= count

        wait_until(more, timeout_s)
        return got[:count]

    def publisher(self, topic: str, msg_type: type, reliable: bool = True) -> DataWriter:
        return DataWriter(self.dp, Topic(self.dp, "rt" + topic, msg_type), qos=qos(reliable, False, 10))

    # services
    def call(self, service: str, req_type: type, resp_type: type, request, timeout_s: float = 10.0):
        """Calls a service the rmw_cyclonedds way from a fresh client: waits until the server is
        available (our request writer and reply reader both matched), sends one request with the
        16-byte header and returns the response whose header matches, or None on timeout."""
        writer = DataWriter(self.dp, Topic(self.dp, f"rq{service}Request", req_type), qos=SERVICE_QOS)
        reader = DataReader(self.dp, Topic(self.dp, f"rr{service}Reply", resp_type), qos=SERVICE_QOS)
        try:
            deadline = time.monotonic() + timeout_s
            available = wait_until(lambda: writer.get_matched_subscriptions() and reader.get_matched_publications(), timeout_s)
            if not available:
                return None
            request.client_id = next(self._client_ids)
            request.seq = 1
            writer.write(request)
            def answer():
                for r in reader.take(N=10):
                    if r.client_id == request.client_id and r.seq == request.seq:
                        return r
                return None
            return wait_until(answer, max(0.0, deadline - time.monotonic()))
        finally:
            # delete now (not at garbage collection): the next call starts with no reply reader
            reader.__del__()
            writer.__del__()

    def close(self):
        """Deletes the participant and everything in it."""
        for e in (self._discovery, self._publications):
            e.__del__()
        self.dp.__del__()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def double(name: str, x: float) -> Parameter:
    return Parameter(name=name, value=ParameterValue(type=DOUBLE, double_value=x))


def string(name: str, s: str) -> Parameter:
    return Parameter(name=name, value=ParameterValue(type=STRING, string_value=s))


class ParamClient:
    """`ros2 param` for one node."""

    def __init__(self, graph: RosGraph, node: str, timeout_s: float = 10.0):
        self.g, self.node, self.timeout_s = graph, node, timeout_s

    def list(self, prefixes=(), depth=0) -> Optional[ListParametersResult]:
        r = self.g.call(f"{self.node}/list_parameters", ListParametersRequest, ListParametersResponse,
                        ListParametersRequest(prefixes=list(prefixes), depth=depth), self.timeout_s)
        return r.result if r else None

    def get(self, *names: str) -> Optional[List[ParameterValue]]:
        r = self.g.call(f"{self.node}/get_parameters", GetParametersRequest, GetParametersResponse,
                        GetParametersRequest(names=list(names)), self.timeout_s)
        return r.values if r else None

    def set(self, *params: Parameter) -> Optional[List[SetParametersResult]]:
        r = self.g.call(f"{self.node}/set_parameters", SetParametersRequest, SetParametersResponse,
                        SetParametersRequest(parameters=list(params)), self.timeout_s)
        return r.results if r else None

    def describe(self, *names: str) -> Optional[List[ParameterDescriptor]]:
        r = self.g.call(f"{self.node}/describe_parameters", DescribeParametersRequest, DescribeParametersResponse,
                        DescribeParametersRequest(names=list(names)), self.timeout_s)
        return r.descriptors if r else None
