"""The byte vectors the Rust side checks (msgs/tests/data/rclpy-cdr-vectors.json) are what real
rclpy serialises now, for every ROS type limbact_msgs defines or uses (issue 22, item 3)."""

import json
import sys

import pytest

sys.path.insert(0, str(__import__("pathlib").Path(__file__).resolve().parents[1]))
import gen_cdr_vectors  # noqa: E402


@pytest.mark.offline
def test_the_committed_vectors_are_rclpys_bytes_for_every_type():
    fresh = gen_cdr_vectors.generate()
    committed = json.loads(gen_cdr_vectors.OUT.read_text())
    types = {c["type"] for c in fresh["cases"]}
    assert set(gen_cdr_vectors.ros_types()) <= types, "a case for every type of msgs/src"
    assert any(t.startswith("limbact_interfaces/") for t in types) and len(types) >= 55, sorted(types)
    assert committed == fresh, "regenerate: .venv/bin/python tests/python/gen_cdr_vectors.py"
