"""Fixtures of the interop harness. DDS runs only inside a loopback-only network namespace:
run this suite through `scripts/netns_run.sh NAME -- .venv/bin/python -m pytest tests/python`."""

from __future__ import annotations

import os
import pathlib
import subprocess
import sys
import time

import pytest

REPO = pathlib.Path(__file__).resolve().parents[2]
sys.path.insert(0, str(pathlib.Path(__file__).parent))
os.environ.setdefault("CYCLONEDDS_URI", f"file://{REPO}/scripts/cyclonedds-loopback.xml")
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")

DOMAIN_ID = 23


def in_loopback_namespace() -> bool:
    try:
        return sorted(os.listdir("/sys/class/net")) == ["lo"]
    except OSError:
        return False


def pytest_collection_modifyitems(config, items):
    """Tests marked `offline` start no DDS and run anywhere; any other selected test needs a
    loopback-only network namespace."""
    dds = [i for i in items if i.get_closest_marker("offline") is None]
    if dds and not in_loopback_namespace():
        raise pytest.UsageError(
            f"refusing to start DDS outside a loopback-only network namespace ({dds[0].nodeid} and "
            f"{len(dds) - 1} more need it); run: scripts/netns_run.sh py -- .venv/bin/python -m pytest tests/python"
        )


def running(cmd: list[str], settle_s: float = 0.3):
    """A node process for a fixture (``yield from running(cmd)``): started on the test domain,
    checked alive after ``settle_s``, then stopped with SIGTERM (SIGKILL after 5 s)."""
    env = dict(os.environ, ROS_DOMAIN_ID=str(DOMAIN_ID))
    p = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=env)
    time.sleep(settle_s)
    assert p.poll() is None, p.stderr.read() if p.stderr else ""
    try:
        yield p
    finally:
        p.terminate()
        try:
            p.wait(timeout=5)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait(timeout=5)


def example_binary(name: str) -> pathlib.Path:
    candidates = []
    if os.environ.get("LIMBACT_EXAMPLES_DIR"):
        candidates.append(pathlib.Path(os.environ["LIMBACT_EXAMPLES_DIR"]) / name)
    if os.environ.get("CARGO_TARGET_DIR"):
        candidates.append(pathlib.Path(os.environ["CARGO_TARGET_DIR"]) / "debug" / "examples" / name)
    candidates += [REPO / "target" / "debug" / "examples" / name, pathlib.Path("/work/target-glue/debug/examples") / name]
    for c in candidates:
        if c.is_file():
            return c
    raise pytest.UsageError(f"{name} not built; run: cargo build -p limbact_ros --examples (looked in {', '.join(map(str, candidates))})")


class DemoNode:
    """The glue crate's demo node as a child process."""

    def __init__(self, *args: str, ready_timeout_s: float = 20.0):
        env = dict(os.environ, ROS_DOMAIN_ID=str(DOMAIN_ID))
        self.proc = subprocess.Popen([str(example_binary("demo_node")), *args], stdout=subprocess.PIPE,
                                     stderr=subprocess.PIPE, text=True, env=env)
        deadline = time.monotonic() + ready_timeout_s
        self.name = None
        while time.monotonic() < deadline and self.proc.poll() is None:
            line = self.proc.stdout.readline()
            if line.startswith("READY "):
                self.name = line.split()[1]
                break
        if self.name is None:
            self.stop()
            raise RuntimeError(f"demo_node did not start: {self.proc.stderr.read() if self.proc.stderr else ''}")

    def stop(self) -> str:
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(timeout=5)
        return self.proc.stderr.read() if self.proc.stderr else ""


@pytest.fixture(scope="module")
def demo():
    node = DemoNode("--publish-clock", "--ros-args", "-r", "__ns:=/elbow", "-p", "gain_v_per_nm:=0.2",
                    "-r", "joint_states:=/sim/joint_states")
    yield node
    node.stop()


@pytest.fixture(scope="module")
def graph():
    from ros2_harness import RosGraph
    g = RosGraph(DOMAIN_ID)
    yield g
    g.close()
