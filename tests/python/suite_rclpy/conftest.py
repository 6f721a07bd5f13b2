"""The rclpy / Fast DDS suite (decision 0020): limbact_testing's fixtures."""

import pathlib
import sys

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))

from limbact_testing.fixtures import *  # noqa: E402,F401,F403

import collections  # noqa: E402

import pytest  # noqa: E402

# checks done per node (fully qualified name → count), printed at the end of the run
CHECKS: collections.Counter = collections.Counter()


@pytest.fixture
def check():
    """`check(node, condition, message)`: an assertion that is also counted for `node`."""
    def _check(node: str, cond, msg: str = "") -> None:
        CHECKS[node] += 1
        assert cond, f"{node}: {msg}"
    return _check


def pytest_terminal_summary(terminalreporter):
    from limbact_testing.processes import STALLS
    terminalreporter.write_line(f"discovery stalls (graph started again): {len(STALLS)}"
                                + "".join(f"\n  {s}" for s in STALLS))
    if CHECKS:
        terminalreporter.write_line("rclpy checks per node: " + ", ".join(f"{n} {c}" for n, c in sorted(CHECKS.items()))
                                    + f" (total {sum(CHECKS.values())})")
