"""Issue 25 item 1 (decision 0026): the nodes hosted in one `limbact_container` share one DDS
participant, and its ros_discovery_info still lists every node with its own endpoints, so `ros2
node list` / `ros2 node info` (computed here as ros2cli computes them) see each hosted node with its
topics and services."""

import pytest

from conftest import REPO, running
from ros2_harness import wait_until
from test_nodes import node_binary

NS = "/c25"
HOSTED = ("plant_sim", "torque_controller", "position_controller")
PARAMETER_SERVICES = ("get_parameters", "set_parameters", "set_parameters_atomically", "list_parameters",
                      "describe_parameters", "get_parameter_types")


@pytest.fixture(scope="module")
def container():
    params = REPO / "params"
    cmd = [str(node_binary("limbact_container")), "--nodes", ",".join(HOSTED), "--ros-args", "-r", f"__ns:={NS}",
           "-p", "time_mode:=realtime"]
    for n in HOSTED:
        cmd += ["--params-file", str(params / f"{n}.yaml")]
    yield from running(cmd)


def participants_of(graph, names):
    """GIDs of the participants whose ros_discovery_info lists any of the nodes `names` (in NS)."""
    graph.nodes()
    return {gid for gid, p in graph._participants.items()
            if any((n.node_namespace, n.node_name) in {(NS, x) for x in names} for n in p.node_entities_info_seq)}


def test_hosted_nodes_share_one_participant_and_each_is_listed(container, graph):
    want = {(NS, n) for n in HOSTED}
    assert wait_until(lambda: want <= set(graph.nodes()) or None, 20, period_s=0.1), graph.nodes()
    # one participant announces all three (before issue 25 each node had its own)
    owners = participants_of(graph, HOSTED)
    assert len(owners) == 1, f"{len(owners)} participants announce the hosted nodes"
    entry = graph._participants[next(iter(owners))]
    listed = sorted(n.node_name for n in entry.node_entities_info_seq if n.node_namespace == NS)
    assert listed == sorted(HOSTED), listed


@pytest.mark.parametrize("node", HOSTED)
def test_each_hosted_node_has_its_own_services_and_topics(container, graph, node):
    expected = {f"{NS}/{node}/{s}" for s in ("reset",) + PARAMETER_SERVICES}
    found = wait_until(lambda: expected <= graph.node_service_servers(NS, node) or None, 20, period_s=0.1)
    servers = graph.node_service_servers(NS, node)
    assert found, f"{node}: missing {sorted(expected - servers)}; node info shows {sorted(servers)}"
    # no service of another hosted node is listed under this one
    others = {f"{NS}/{o}/" for o in HOSTED if o != node}
    assert not [s for s in servers if any(s.startswith(o) for o in others)], sorted(servers)
    readers, writers = graph.node_endpoints(NS, node)
    if node == "plant_sim":
        assert {f"rt{NS}/joint_states", f"rt{NS}/hydraulic_state"} <= writers, sorted(writers)
    else:
        assert f"rt{NS}/valve_command" in writers, sorted(writers)
    assert "rt/rosout" in writers, sorted(writers)


@pytest.fixture(scope="module")
def lockstep_container():
    cmd = [str(node_binary("limbact_container")), "--nodes", "plant_sim", "--ros-args", "-r", "__ns:=/c25l",
           "--params-file", str(REPO / "params" / "plant_sim.yaml"), "-p", "time_mode:=lockstep"]
    yield from running(cmd)


def test_a_hosted_plant_writes_clock_for_a_reader_outside_the_process(lockstep_container, graph):
    """In the container `/clock` goes on DDS only while a reader outside the process is known
    (decision 0026): a `ros2 topic echo /clock` still gets it (the plant re-publishes its state, and
    the clock with it, while no controller answers)."""
    from ros2_harness import Clock
    got = graph.echo("/clock", Clock, timeout_s=20.0, reliable=False, count=2)
    assert len(got) == 2, f"{len(got)} /clock samples in 20 s"
