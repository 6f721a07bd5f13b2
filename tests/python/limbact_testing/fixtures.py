"""pytest fixtures of limbact_testing; a suite's conftest.py does `from limbact_testing.fixtures import *`.

`ros`            session: one RosSession (an rclpy node spinning in the background)
`graph`          a fresh processes.Graph, closed after the test
`plant`          plant_sim (realtime, rigid, /elbow), found with its services; yields its name
`realtime_loop`  plant_sim + torque_controller + position_controller, realtime, in /rt
`lockstep_loop`  the same loop in lockstep, in /ls (the plant waits for each period's command)
`container`      limbact_container hosting the three loop nodes (realtime) in /ct
`driver`         joint_driver on the emulated EtherCAT segment in /drv (needs root)
"""

from __future__ import annotations

import os

import pytest

from .env import in_loopback_namespace
from .processes import Graph
from .ros import PARAMETER_SERVICES, RosSession

__all__ = ["ros", "graph", "plant", "realtime_loop", "lockstep_loop", "container", "driver", "module_graph"]


def _require_namespace() -> None:
    if not in_loopback_namespace():
        pytest.exit("refusing to start DDS outside a loopback-only network namespace; run: "
                    "scripts/netns_run.sh py -- .venv/bin/python -m pytest tests/python/suite_rclpy", returncode=2)


@pytest.fixture(scope="session")
def ros():
    _require_namespace()
    s = RosSession()
    yield s
    s.close()


@pytest.fixture
def graph(ros):
    g = Graph()
    yield g
    g.close()


@pytest.fixture(scope="module")
def module_graph(ros):
    g = Graph()
    yield g
    g.close()


def _up(ros, g: Graph, names=None, timeout_s: float = 15.0) -> None:
    g.wait_up(ros, timeout_s)


@pytest.fixture(scope="module")
def plant(ros, module_graph):
    p = module_graph.node("plant_sim", "/elbow", {"time_mode": "realtime", "mechanics": "rigid"})
    _up(ros, module_graph, p.node_names)
    yield p.node_names[0]


@pytest.fixture(scope="module")
def realtime_loop(ros, module_graph):
    procs = module_graph.loop("/rt", "realtime")
    _up(ros, module_graph, [n for p in procs for n in p.node_names])
    yield "/rt"


@pytest.fixture(scope="module")
def lockstep_loop(ros, module_graph):
    procs = module_graph.loop("/ls", "lockstep")
    _up(ros, module_graph, [n for p in procs for n in p.node_names])
    yield "/ls"


@pytest.fixture(scope="module")
def container(ros, module_graph):
    p = module_graph.container(["plant_sim", "torque_controller", "position_controller"], "/ct",
                               {"time_mode": "realtime"})
    _up(ros, module_graph, p.node_names)
    yield p


@pytest.fixture(scope="module")
def driver(ros, module_graph):
    if os.geteuid() != 0:
        pytest.fail("joint_driver on the emulated segment needs root (veth pair, raw socket)")
    p = module_graph.emulated_driver("/drv")
    _up(ros, module_graph, p.node_names)
    yield p.node_names[0]
