"""The plant as a managed (lifecycle) node, driven the way `ros2 lifecycle` does (Cyclone DDS style):
get_state, get_available_states, change_state (deactivate / activate), transition_event, and the
latched e-stop that forces `inactive` and refuses `activate` until released and reset."""


import time
from dataclasses import dataclass, field

import cyclonedds.idl.types as t
import pytest
from cyclonedds.idl import IdlStruct
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic

from conftest import REPO, running
from ros2_harness import TriggerRequest, TriggerResponse, qos, wait_until
from test_nodes import node_binary

NODE = "/arm/plant_sim"


@dataclass
class State(IdlStruct, typename="lifecycle_msgs::msg::dds_::State_"):
    id: t.uint8 = 0
    label: str = ""


@dataclass
class Transition(IdlStruct, typename="lifecycle_msgs::msg::dds_::Transition_"):
    id: t.uint8 = 0
    label: str = ""


@dataclass
class TransitionEvent(IdlStruct, typename="lifecycle_msgs::msg::dds_::TransitionEvent_"):
    timestamp: t.uint64 = 0
    transition: Transition = field(default_factory=Transition)
    start_state: State = field(default_factory=State)
    goal_state: State = field(default_factory=State)


@dataclass
class ChangeStateRequest(IdlStruct, typename="lifecycle_msgs::srv::dds_::ChangeState_Request_"):
    client_id: t.uint64 = 0
    seq: t.int64 = 0
    transition: Transition = field(default_factory=Transition)


@dataclass
class ChangeStateResponse(IdlStruct, typename="lifecycle_msgs::srv::dds_::ChangeState_Response_"):
    client_id: t.uint64 = 0
    seq: t.int64 = 0
    success: bool = False


@dataclass
class GetStateRequest(IdlStruct, typename="lifecycle_msgs::srv::dds_::GetState_Request_"):
    client_id: t.uint64 = 0
    seq: t.int64 = 0
    structure_needs_at_least_one_member: t.uint8 = 0


@dataclass
class GetStateResponse(IdlStruct, typename="lifecycle_msgs::srv::dds_::GetState_Response_"):
    client_id: t.uint64 = 0
    seq: t.int64 = 0
    current_state: State = field(default_factory=State)


@dataclass
class GetAvailableStatesRequest(IdlStruct, typename="lifecycle_msgs::srv::dds_::GetAvailableStates_Request_"):
    client_id: t.uint64 = 0
    seq: t.int64 = 0
    structure_needs_at_least_one_member: t.uint8 = 0


@dataclass
class GetAvailableStatesResponse(IdlStruct, typename="lifecycle_msgs::srv::dds_::GetAvailableStates_Response_"):
    client_id: t.uint64 = 0
    seq: t.int64 = 0
    available_states: t.sequence[State] = field(default_factory=list)


@dataclass
class Bool(IdlStruct, typename="std_msgs::msg::dds_::Bool_"):
    data: bool = False


@pytest.fixture(scope="module")
def plant():
    yield from running([str(node_binary("plant_sim")), "--ros-args", "--params-file", str(REPO / "params" / "plant_sim.yaml"),
                        "-r", "__ns:=/arm", "-p", "time_mode:=realtime"])


def get_state(graph) -> State:
    r = graph.call(f"{NODE}/get_state", GetStateRequest, GetStateResponse, GetStateRequest(), 15.0)
    assert r is not None, "get_state answered"
    return r.current_state


def change(graph, label: str) -> bool:
    r = graph.call(f"{NODE}/change_state", ChangeStateRequest, ChangeStateResponse,
                   ChangeStateRequest(transition=Transition(id=0, label=label)), 15.0)
    assert r is not None, "change_state answered"
    return r.success


def test_lifecycle_transitions_and_events(plant, graph):
    events = DataReader(graph.dp, Topic(graph.dp, f"rt{NODE}/transition_event", TransitionEvent), qos=qos(True, False, 50))
    # autostart: configured and activated (armed) at start
    assert get_state(graph).label == "active"
    r = graph.call(f"{NODE}/get_available_states", GetAvailableStatesRequest, GetAvailableStatesResponse, GetAvailableStatesRequest(), 15.0)
    assert {s.label for s in r.available_states} >= {"unconfigured", "inactive", "active", "finalized"}
    # ros2 lifecycle set /arm/plant_sim deactivate
    assert change(graph, "deactivate")
    assert get_state(graph).label == "inactive"
    assert not change(graph, "deactivate"), "no deactivate from inactive"
    assert change(graph, "activate")
    assert get_state(graph).label == "active"
    seen = []
    def both():
        seen.extend((e.start_state.label, e.goal_state.label, e.transition.label) for e in events.take(N=50))
        return {("active", "inactive", "deactivate"), ("inactive", "active", "activate")} <= set(seen) or None
    assert wait_until(both, 10.0), f"transition events seen: {seen}"


def test_estop_forces_inactive_and_blocks_activation_until_released_and_reset(plant, graph):
    estop = DataWriter(graph.dp, Topic(graph.dp, "rt/arm/estop", Bool), qos=qos(True, True, 1))
    estop.write(Bool(data=True))
    assert wait_until(lambda: get_state(graph).label == "inactive" or None, 15.0), "the e-stop did not disarm"
    assert not change(graph, "activate"), "activate must be refused while the e-stop is latched"
    reset = graph.call(f"{NODE}/reset", TriggerRequest, TriggerResponse, TriggerRequest(), 15.0)
    assert reset is not None and not reset.success and "e-stop" in reset.message
    estop.write(Bool(data=False))
    time.sleep(0.3)
    assert not change(graph, "activate"), "releasing the e-stop alone does not re-arm"
    reset = graph.call(f"{NODE}/reset", TriggerRequest, TriggerResponse, TriggerRequest(), 15.0)
    assert reset is not None and reset.success, reset.message if reset else None
    assert get_state(graph).label == "active", "reset re-arms with autostart"


def test_node_info_lists_the_plants_service_servers(plant, graph):
    """Issue 12: `ros2 node info /arm/plant_sim` showed no service servers, because the services
    were not in ros_discovery_info. Computed here as ros2cli computes them."""
    expected = {f"{NODE}/{s}" for s in (
        "reset", "change_state", "get_state", "get_available_states", "get_available_transitions",
        "get_parameters", "set_parameters", "set_parameters_atomically", "list_parameters",
        "describe_parameters", "get_parameter_types")}
    found = wait_until(lambda: expected <= graph.node_service_servers("/arm", "plant_sim"), 15, period_s=0.1)
    servers = graph.node_service_servers("/arm", "plant_sim")
    assert found, f"missing {sorted(expected - servers)}; node info shows {sorted(servers)}"
    # the publishers and subscriptions ros2-client announces are still in the node's entry
    readers, writers = graph.node_endpoints("/arm", "plant_sim")
    assert {"rt/arm/hydraulic_state", "rt/arm/joint_states", "rt/rosout"} <= writers, sorted(writers)
    assert "rt/arm/valve_command" in readers, sorted(readers)
