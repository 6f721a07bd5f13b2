"""The main job (scripts/run_experiments.sh) end to end on the reduced matrix (--quick): a valid
summary.json, rosbag2/MCAP files that rosbags reads back (counts and values against the CSV),
figures, index.html in headless Chromium with every figure loaded, a rerun with an identical
summary.json (apart from git), three more runs in a row that all pass with it (issue 11), and no
process left behind by a killed run.

Runs inside a loopback-only network namespace (conftest refuses otherwise); the script sees that
and starts the graph in it. Binaries come from $LIMBACT_BIN_DIR (scripts/test.sh sets it)."""

from __future__ import annotations

import csv
import json
import os
import pathlib
import re
import shutil
import signal
import subprocess
import time
import uuid

import pytest

from conftest import REPO

SCRIPT = REPO / "scripts" / "run_experiments.sh"
JOB_TIMEOUT_S = 900
SUMMARY_KEYS = {"git", "params", "experiments", "paper", "aggregates", "diagnostic"}


def run_job(out: pathlib.Path, *extra: str) -> subprocess.CompletedProcess:
    r = subprocess.run([str(SCRIPT), "--quick", "--out", str(out), *extra], capture_output=True, text=True,
                       timeout=JOB_TIMEOUT_S)
    assert r.returncode == 0, f"main job failed ({r.returncode}):\n{r.stderr[-6000:]}"
    return r


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory) -> pathlib.Path:
    out = tmp_path_factory.mktemp("quick")
    run_job(out)
    return out


def load_summary(out: pathlib.Path) -> dict:
    return json.loads((out / "summary.json").read_text())


def read_csv(path: pathlib.Path) -> list[dict[str, str]]:
    with path.open(newline="") as f:
        return list(csv.DictReader(f))


def test_summary_json_has_the_issue_keys_and_every_experiment(quick_run):
    s = load_summary(quick_run)
    assert set(s) == SUMMARY_KEYS
    ids = [e["id"] for e in s["experiments"]]
    assert ids == s["params"]["experiment_ids"]
    assert {"T-SEHA-5", "T-MB-50", "P-SEHA-10", "P-MB-50"} <= set(ids)
    for e in s["experiments"]:
        assert e["loop"] in ("torque", "position")
        assert isinstance(e["amplitude"], float)
        if e["loop"] == "torque":
            assert e["rms_error"] >= 0.0
            assert e["bode"], e["id"]
            for p in e["bode"]:
                assert set(p) == {"freq_hz", "gain_db", "phase_deg"}
        else:
            assert {"rise_time_s", "overshoot_ratio", "settling_time_s", "steady_state_error"} <= set(e)
    p_mb_50 = next(e for e in s["experiments"] if e["id"] == "P-MB-50")
    assert p_mb_50["controller"] == "mb" and p_mb_50["amplitude"] == 0.05
    assert 0.005 < p_mb_50["rise_time_s"] < 0.3
    for tag in ("SEHA", "MB"):
        steps = s["aggregates"][tag]["position_steps"]
        assert steps["overshoot_ratio"]["n"] == 2
        assert set(s["paper"]["position_steps"][tag]) == {"rise_time_s", "overshoot_ratio"}
    assert s["params"]["time_mode"] == "lockstep"


def test_bags_read_back_with_rosbags_match_the_csv(quick_run):
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    typestore = get_typestore(Stores.ROS2_JAZZY)
    runs = sorted((quick_run / "runs").iterdir())
    assert len(runs) == len(load_summary(quick_run)["experiments"])
    for run in runs:
        counts = json.loads((run / "messages.json").read_text())
        periods = counts["periods"]
        rows = read_csv(run / "signals.csv")
        assert len(rows) == periods, run.name
        with AnyReader([run / "bag"], default_typestore=typestore) as reader:
            by_topic = {c.topic: c for c in reader.connections}
            assert by_topic["/elbow/joint_states"].msgtype == "sensor_msgs/msg/JointState"
            assert by_topic["/elbow/valve_command"].msgtype == "limbact_interfaces/msg/ValveCommand"
            for c in counts["topics"]:
                if c["topic"] == "/clock":
                    # best effort by the QoS table (decision 0004): the recorder may miss a few,
                    # never more than one per period; the lockstep no-loss rule is for the rest
                    assert c["count"] <= periods, (run.name, c)
                    if c["count"]:
                        assert by_topic[c["topic"]].msgcount == c["count"], (run.name, c)
                    continue
                assert c["count"] in (0, periods), (run.name, c)
                if c["count"]:
                    assert by_topic[c["topic"]].msgcount == periods, (run.name, c["topic"])
            # no sample lost: one message per controller period on every reliable per-period topic
            # (/clock is best effort, checked above)
            for topic in ("/elbow/joint_states", "/elbow/hydraulic_state", "/elbow/valve_command",
                          "/elbow/chamber_a/pressure"):
                assert by_topic[topic].msgcount == periods, (run.name, topic)
            wanted = [by_topic[t] for t in ("/elbow/joint_states", "/elbow/valve_command", "/elbow/hydraulic_state")]
            seen: dict[str, list] = {"/elbow/joint_states": [], "/elbow/valve_command": [], "/elbow/hydraulic_state": []}
            for conn, timestamp, raw in reader.messages(connections=wanted):
                msg = reader.deserialize(raw, conn.msgtype)
                stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
                assert stamp == timestamp
                seen[conn.topic].append((stamp, msg))
        for topic, msgs in seen.items():
            assert len(msgs) == periods, (run.name, topic)
        for k in sorted({0, periods // 2, periods - 1}):
            row = rows[k]
            stamp_js, js = seen["/elbow/joint_states"][k]
            assert int(row["stamp_ns"]) == stamp_js
            assert float(row["meas_q_load_rad"]) == js.position[1]
            assert float(row["meas_effort_actuator_nm"]) == js.effort[0]
            _, valve = seen["/elbow/valve_command"][k]
            assert float(row["u_v"]) == valve.u_v
            _, h = seen["/elbow/hydraulic_state"][k]
            assert float(row["chamber_pressure_a_pa"]) == h.chamber_pressure_a_pa
            assert float(row["torque_act_nm"]) == h.actuator_torque_nm


def test_bags_pass_the_mcap_readers_crc_checks(quick_run):
    """Issue 12: every chunk is compressed and carries a CRC, the data and summary sections carry
    theirs, and the `mcap` package's reader validates all of them while reading every message."""
    from mcap.reader import make_reader
    from mcap.records import Chunk, DataEnd, Footer
    from mcap.stream_reader import StreamReader

    runs = sorted((quick_run / "runs").iterdir())
    assert runs
    for run in runs:
        counts = json.loads((run / "messages.json").read_text())
        (path,) = (run / "bag").glob("*.mcap")
        chunks, data_end, footer = [], None, None
        with path.open("rb") as f:
            # validate_crcs: chunk CRCs and the data section CRC are checked while streaming
            for record in StreamReader(f, validate_crcs=True, emit_chunks=True).records:
                if isinstance(record, Chunk):
                    chunks.append(record)
                elif isinstance(record, DataEnd):
                    data_end = record
                elif isinstance(record, Footer):
                    footer = record
        assert chunks, run.name
        for c in chunks:
            assert c.compression == "zstd" and c.uncompressed_crc != 0, (run.name, c.compression)
        assert data_end is not None and data_end.data_section_crc != 0, run.name
        assert footer is not None and footer.summary_crc != 0, run.name
        with path.open("rb") as f:
            reader = make_reader(f, validate_crcs=True)
            summary = reader.get_summary()
            assert summary is not None and len(summary.chunk_indexes) == len(chunks), run.name
            n = sum(1 for _ in reader.iter_messages())
        assert n == sum(c["count"] for c in counts["topics"]) == summary.statistics.message_count, run.name


def test_figures_report_and_index_are_written(quick_run):
    figs = sorted((quick_run / "figures").glob("*.svg"))
    stems = {f.stem for f in figs}
    for expected in ("fig8_torque_SEHA", "fig8_torque_MB", "fig9_steps_SEHA", "fig9_steps_MB", "bode_5Nm", "bode_50Nm"):
        assert expected in stems
    for f in figs:
        assert "<svg" in f.read_text()[:500]
        png = f.with_suffix(".png")
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", png
    report = (quick_run / "report.md").read_text()
    assert "rise time, paper" in report and "P-MB-50" in report
    assert report.count("**Reproduced.**") + report.count("Not reproduced") + report.count("Not (fully) reproduced") >= 4
    index = (quick_run / "index.html").read_text()
    for f in figs:
        assert f"figures/{f.name}" in index and f"figures/{f.stem}.png" in index


def test_the_diagnostic_experiments_are_in_the_summary_and_the_report(quick_run):
    # issue 16: D-* in the main job (--quick: the relaxed arm, the three families)
    d = load_summary(quick_run)["diagnostic"]
    ids = [e["id"] for e in d["experiments"]]
    assert ids == ["D-RELAXED-SEHA", "D-RELAXED-MB", "D-RELAXED-MBFF"]
    assert d["targets"]["transparent_rms_nm"] == 0.5
    for e in d["experiments"]:
        truth, ident = e["truth"], e["identification"]
        # the identification against the simulated arm's true values, within the issue's targets
        assert abs(ident["stiffness_nm_per_rad"]["mean"] / truth["stiffness_nm_per_rad"] - 1) <= 0.10, e["id"]
        assert abs(ident["damping_nm_s_per_rad"]["mean"] / truth["damping_nm_s_per_rad"] - 1) <= 0.10, e["id"]
        assert abs(ident["inertia_kg_m2"]["mean"] / truth["inertia_kg_m2"] - 1) <= 0.20, e["id"]
        assert abs(ident["reflex_delay_s"]["mean"] - truth["reflex_delay_s"]) <= 0.005, e["id"]
        assert e["targets_met"]["stiffness_and_damping"] and e["targets_met"]["delay"], e
        assert 0.0 < e["transparency"]["rms_nm"] <= e["transparency"]["peak_nm"]
    # the best family meets the transparency target on the relaxed arm
    assert min(e["transparency"]["rms_nm"] for e in d["experiments"]) <= 0.5
    report = (quick_run / "report.md").read_text()
    assert "## Diagnostic measurement (D-*)" in report and "D-RELAXED-MBFF" in report
    index = (quick_run / "index.html").read_text()
    for stem in ("diag_reach", "diag_perturbation", "diag_estimates"):
        svg = quick_run / "diagnostic" / "figures" / f"{stem}.svg"
        assert "<svg" in svg.read_text()[:500], svg
        assert f"diagnostic/figures/{stem}.svg" in index
    for family in ("seha", "mb", "mbff"):
        rows = read_csv(quick_run / "diagnostic" / "relaxed" / family / "perturbed.csv")
        assert len(rows) > 1000 and {"q_rad", "torque_interaction_measured_nm"} <= set(rows[0])


def chromium() -> str | None:
    for name in ("chromium", "chromium-browser"):
        if shutil.which(name):
            return shutil.which(name)
    return None


def test_index_html_shows_every_figure_in_headless_chromium(quick_run, tmp_path):
    exe = chromium()
    if exe is None:
        if os.environ.get("CI"):
            pytest.fail("chromium is not installed (.ci/run installs Debian's chromium)")
        pytest.skip("chromium not installed (apt-get install chromium)")
    # every matrix figure as SVG and PNG, the diagnostic figures as SVG
    figures = len(list((quick_run / "figures").glob("*.svg"))) * 2 \
        + len(list((quick_run / "diagnostic" / "figures").glob("*.svg")))
    r = subprocess.run(
        [exe, "--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
         "--disable-component-update", "--disable-sync", "--no-first-run", f"--user-data-dir={tmp_path / 'profile'}",
         "--virtual-time-budget=15000", "--dump-dom", (quick_run / "index.html").as_uri()],
        capture_output=True, text=True, timeout=120)
    m = re.search(r"figures loaded: (\d+) of (\d+)([^<]*)", r.stdout)
    assert m, f"no figure check in the page:\n{r.stdout[-2000:]}\n{r.stderr[-2000:]}"
    assert (int(m.group(1)), int(m.group(2))) == (figures, figures), m.group(0)


def test_a_rerun_gives_an_identical_summary(quick_run, tmp_path):
    run_job(tmp_path / "again")
    first = load_summary(quick_run)
    second = load_summary(tmp_path / "again")
    first.pop("git")
    second.pop("git")
    assert first == second


# issue 11: the quick job lost one sample per topic at a run's start or end now and then; three more
# runs in a row (36 resets) with identical summaries each time (about 50 s on an idle machine)
REPEATS = 3


def test_the_quick_job_passes_every_time_with_the_same_numbers(quick_run, tmp_path):
    first = load_summary(quick_run)
    first.pop("git")
    for i in range(REPEATS):
        out = tmp_path / f"repeat-{i}"
        run_job(out)
        again = load_summary(out)
        again.pop("git")
        assert again == first, f"repeat {i + 1} of {REPEATS} gave a different summary"


def marked_processes(marker: str) -> list[str]:
    found = []
    for proc in pathlib.Path("/proc").iterdir():
        if not proc.name.isdigit():
            continue
        try:
            if marker.encode() in (proc / "environ").read_bytes():
                cmdline = (proc / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
                found.append(f"{proc.name}: {cmdline}")
        except OSError:
            continue
    return found


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGKILL])
def test_a_killed_run_leaves_no_process_behind(tmp_path, sig):
    marker = f"LIMBACT_TEST_MARKER={uuid.uuid4().hex}"
    key, value = marker.split("=")
    out = tmp_path / "killed"
    job = subprocess.Popen([str(SCRIPT), "--quick", "--out", str(out)], env=dict(os.environ, **{key: value}),
                           stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 60
        # wait until the graph is running a few experiments
        while time.monotonic() < deadline and job.poll() is None:
            runs = out / "runs"
            if runs.is_dir() and len(list(runs.iterdir())) >= 2:
                break
            time.sleep(0.1)
        assert job.poll() is None, "the job ended before it could be killed"
        # the script (outside and inside the namespace) and limbact_container (every node, the
        # scenario too: the lockstep default, decision 0017)
        running = marked_processes(marker)
        assert len(running) >= 3 and any("limbact_container" in p for p in running), running
        job.send_signal(sig)
        job.wait(timeout=30)
        deadline = time.monotonic() + 15
        while time.monotonic() < deadline and marked_processes(marker):
            time.sleep(0.1)
        assert marked_processes(marker) == []
    finally:
        if job.poll() is None:
            job.kill()
            job.wait()


# -- issue 26 item 5: the viewer layouts of docs/layouts/ name only what a main-job bag holds --

LAYOUT_DIR = REPO / "docs" / "layouts"


def quick_bag(quick_run: pathlib.Path):
    import layout_check

    runs = sorted((quick_run / "runs").iterdir())
    assert runs, "the main job recorded no run"
    return layout_check.Bag([next((run / "bag").glob("*.mcap")) for run in runs])


def test_the_layouts_name_only_topics_and_fields_a_main_job_bag_holds(quick_run):
    import layout_check

    bag = quick_bag(quick_run)
    foxglove, plotjuggler = layout_check.load(LAYOUT_DIR)
    assert layout_check.check_layouts(bag, foxglove, plotjuggler, REPO) == []
    # what item 5 asks to see: the joint, the pressures, the torques, the 3D view from the URDF
    paths, topics = layout_check.foxglove_references(foxglove)
    curves = layout_check.plotjuggler_curves(plotjuggler)
    for prefix in ("/elbow/joint_states", "/elbow/chamber_a/pressure", "/elbow/chamber_b/pressure",
                   "/elbow/hydraulic_state", "/elbow/torque_controller/state", "/elbow/torque_reference"):
        assert any(p.startswith(prefix + ".") for p, _ in paths), ("foxglove", prefix)
        assert any(c.startswith(prefix + "/") for c in curves), ("plotjuggler", prefix)
    layers = [layer for panel_id, cfg in foxglove["configById"].items() if panel_id.startswith("3D!")
              for layer in cfg["layers"].values() if layer["layerId"] == "foxglove.Urdf"]
    assert [layer["jointStatesTopic"] for layer in layers] == ["/elbow/joint_states"]
    assert "/elbow/joint_states" in topics


def test_the_layout_check_refuses_a_missing_topic_field_joint_or_urdf(quick_run):
    import copy

    import layout_check

    bag = quick_bag(quick_run)
    foxglove, plotjuggler = layout_check.load(LAYOUT_DIR)

    def problems(fox=foxglove, pj=plotjuggler):
        return layout_check.check_layouts(bag, fox, pj, REPO)

    def with_plot_path(value, label=""):
        fox = copy.deepcopy(foxglove)
        fox["configById"]["Plot!joint"]["paths"].append({"value": value, "label": label, "enabled": True})
        return fox

    assert any("topic /elbow/no_such_topic is in no recorded bag" in p
               for p in problems(with_plot_path("/elbow/no_such_topic.data")))
    assert any("has no field 'chamber_pressure_c_pa'" in p
               for p in problems(with_plot_path("/elbow/hydraulic_state.chamber_pressure_c_pa")))
    assert any("position[2] is past the array's 2 elements" in p
               for p in problems(with_plot_path("/elbow/joint_states.position[2]", "elbow_load")))
    assert any("position[0] is joint 'elbow_actuator'" in p
               for p in problems(with_plot_path("/elbow/joint_states.position[0]", "elbow_load position")))
    assert any("is not a number" in p for p in problems(with_plot_path("/elbow/torque_controller/state.mode")))
    # the live-only topics (docs/layouts/README.md) are not in a main-job bag
    fox = copy.deepcopy(foxglove)
    fox["configById"]["RawMessages!hydraulic"]["topicPath"] = "/elbow/robot_description"
    assert any("topic /elbow/robot_description is in no recorded bag" in p for p in problems(fox))
    fox = copy.deepcopy(foxglove)
    fox["configById"]["3D!elbow"]["layers"]["elbow-urdf"]["url"] = "package://limbact_description/urdf/arm.urdf"
    assert any("is no file of a package" in p for p in problems(fox))
    fox = copy.deepcopy(foxglove)
    fox["configById"]["3D!elbow"]["followTf"] = "world"
    assert any("followTf 'world'" in p for p in problems(fox))
    fox = copy.deepcopy(foxglove)
    fox["configById"]["Plot!orphan"] = {"paths": []}
    assert any("Plot!orphan is configured but not placed" in p for p in problems(fox))

    def with_curve(name):
        return plotjuggler.replace("<limitY/>", f'<limitY/>\n       <curve name="{name}" color="#000000"/>', 1)

    assert any("no joint 'elbow_wrist'" in p
               for p in problems(pj=with_curve("/elbow/joint_states/elbow_wrist/position")))
    assert any("has no field 'fluid_pressure_pa'" in p
               for p in problems(pj=with_curve("/elbow/chamber_a/pressure/fluid_pressure_pa")))
    assert any("its topic is in no recorded bag" in p
               for p in problems(pj=with_curve("/shoulder/joint_states/shoulder_load/position")))


def test_the_layout_picture_is_drawn_from_a_bag_of_the_run(quick_run):
    """docs/layouts/view-P-MBFF-50.svg is `layout_check.py render` of a --quick run's bag: drawing
    it again from this run's bag gives every plot of the Foxglove layout one sample per period, and
    the committed picture has the same panels and curves (its numbers change with the gains)."""
    import xml.etree.ElementTree as ET

    import layout_check

    run = quick_run / "runs" / "P-MBFF-50"
    periods = json.loads((run / "messages.json").read_text())["periods"]
    foxglove, _ = layout_check.load(LAYOUT_DIR)
    panels = layout_check.plot_series(run / "bag", foxglove)
    assert len(panels) == sum(1 for p in foxglove["configById"] if p.startswith("Plot!"))
    for title, series in panels:
        for label, pts in series:
            assert len(pts) == periods, (title, label)
            assert pts[0][0] == 0.0 and pts[-1][0] > 0.0, (title, label)
    drawn = ET.fromstring(layout_check.render_svg(panels, "x"))
    committed = ET.parse(LAYOUT_DIR / "view-P-MBFF-50.svg").getroot()

    def texts(svg):
        return [t.text for t in svg.iter("{http://www.w3.org/2000/svg}text") if t.text and not t.text.endswith(" s")
                and not re.fullmatch(r"[-+0-9.e]+", t.text)][1:]

    def lines(svg):
        return [len(p.attrib["points"].split()) for p in svg.iter("{http://www.w3.org/2000/svg}polyline")]

    assert texts(drawn) == texts(committed), "regenerate: .venv/bin/python tests/python/layout_check.py render ..."
    assert lines(drawn) == [periods] * sum(len(s) for _, s in panels)
    assert lines(committed) == lines(drawn)
