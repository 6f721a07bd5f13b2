"""The README's shell blocks that start nodes run as a user would paste them (issue 24: every
command in the README is run by a test). The `ros2 …` lines are test_readme_commands.py's; the main
job's line is test_experiments.py's; this file runs the "One node by hand" block: the build line and
the graph in its own loopback-only namespace, with only the results folder moved to a temporary
directory so that the test leaves nothing in the checkout."""

from __future__ import annotations

import json
import re
import subprocess

from conftest import REPO

README = REPO / "README.md"


def shell_blocks() -> list[str]:
    return re.findall(r"```sh\n(.*?)```", README.read_text(encoding="utf-8"), flags=re.S)


def by_hand_block() -> str:
    found = [b for b in shell_blocks() if "scripts/netns_run.sh limbact" in b]
    assert len(found) == 1, f"README has {len(found)} blocks that start the graph by hand"
    return found[0]


def test_the_by_hand_block_runs_the_graph_and_the_scenario_records_its_runs(tmp_path):
    block = by_hand_block()
    assert "results/by-hand" in block, "the block's results folder moved: update this test"
    out = tmp_path / "by-hand"
    script = block.replace("results/by-hand", str(out))
    # the block names its namespace `limbact`; a second run beside a user's must not collide
    script = script.replace("scripts/netns_run.sh limbact ", f"scripts/netns_run.sh limbact-readme-{tmp_path.name[-8:]} ")
    r = subprocess.run(["bash", "-euo", "pipefail", "-c", script], cwd=REPO, capture_output=True, text=True,
                       timeout=600)
    assert r.returncode == 0, f"the README block failed ({r.returncode}):\n{r.stdout[-3000:]}\n{r.stderr[-3000:]}"
    summary = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    ids = sorted(e["id"] for e in summary["experiments"])
    assert ids == ["P-MB-50", "T-MB-5"], ids
    for run in ids:
        counts = json.loads((out / "runs" / run / "messages.json").read_text(encoding="utf-8"))
        topics = {t["topic"]: t["count"] for t in counts["topics"]}
        assert topics.get("/elbow/joint_states") == counts["periods"] > 0, f"{run}: {counts}"
        assert topics.get("/elbow/valve_command") == counts["periods"], f"{run}: {counts}"
        # a topic the run does not use (the position loop's in a torque run) stays empty; any other
        # has one sample per period
        assert all(c in (0, counts["periods"]) for c in topics.values()), f"{run}: a sample lost: {topics}"
