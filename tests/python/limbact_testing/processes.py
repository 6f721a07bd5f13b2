"""The limbact node executables as child processes (the Rust release build)."""

from __future__ import annotations

import atexit
import os
import pathlib
import subprocess
import tempfile
import time
from dataclasses import dataclass, field
from typing import Iterable, Optional

from .env import DOMAIN_ID

REPO = pathlib.Path(__file__).resolve().parents[3]
PARAMS = REPO / "params"
# the nodes that are managed (lifecycle) nodes: every node of the joint since issue 29 (decision 0019)
LIFECYCLE_NODES = ("plant_sim", "joint_driver", "torque_controller", "position_controller", "diagnostic_controller")
# the managed nodes next to the actuator: active = armed, the e-stop disarms them (decision 0007)
ACTUATORS = ("plant_sim", "joint_driver")
# every discovery stall that made a Graph start again, in this process (the suite prints them)
STALLS: list[str] = []


def binary(name: str) -> pathlib.Path:
    """A node executable: LIMBACT_BIN_DIR (scripts/test.sh sets it), else target/release."""
    candidates = []
    if os.environ.get("LIMBACT_BIN_DIR"):
        candidates.append(pathlib.Path(os.environ["LIMBACT_BIN_DIR"]) / name)
    candidates.append(REPO / "target" / "release" / name)
    for c in candidates:
        if c.is_file():
            return c
    raise FileNotFoundError(f"{name} not built; run: cargo build --release --workspace --locked --bins "
                            f"(looked in {', '.join(map(str, candidates))})")


@dataclass
class Proc:
    label: str
    popen: subprocess.Popen
    log: pathlib.Path
    node_names: list = field(default_factory=list)  # fully qualified ROS names it hosts

    def alive(self) -> bool:
        return self.popen.poll() is None

    def log_text(self) -> str:
        try:
            return self.log.read_text(errors="replace")
        except OSError:
            return ""


class Graph:
    """Node processes started by a test; `close()` (or the fixture's teardown) ends them.

    Every process gets ROS_DOMAIN_ID of the suite and ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST; it
    inherits the caller's network namespace (the suite refuses to start outside a loopback-only one).
    """

    def __init__(self) -> None:
        self.procs: list[Proc] = []
        self._links: list[str] = []
        self._dir = pathlib.Path(tempfile.mkdtemp(prefix="limbact-graph-"))
        # what was started, in order, to start it again (wait_up); a veth pair is ("link", name)
        self._plan: list[tuple] = []
        self.restarts = 0
        # a script that dies before close() must not leave 1 kHz nodes running
        atexit.register(self.close)

    # ------------------------------------------------------------------ starting
    def start(self, exe: str, args: Iterable[str], label: Optional[str] = None, node_names=(),
              stdin: bool = False) -> Proc:
        label = label or exe
        self._plan.append(("proc", exe, list(args), label, list(node_names), stdin))
        return self._launch(exe, args, label, node_names, stdin)

    def _launch(self, exe, args, label, node_names, stdin) -> Proc:
        log = self._dir / f"{len(self.procs):02d}-{label.replace('/', '_')}.log"
        env = dict(os.environ, ROS_DOMAIN_ID=str(DOMAIN_ID), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
        with open(log, "w") as f:
            p = subprocess.Popen([str(binary(exe)), *args], stdout=f, stderr=subprocess.STDOUT,
                                 stdin=subprocess.PIPE if stdin else subprocess.DEVNULL, env=env, cwd=REPO)
        proc = Proc(label, p, log, list(node_names))
        self.procs.append(proc)
        return proc

    def node(self, exe: str, ns: str = "/elbow", params: Optional[dict] = None, params_file: bool = True,
             own_args: Iterable[str] = ()) -> Proc:
        """`exe [own_args] --ros-args --params-file params/<exe>.yaml -r __ns:=NS -p k:=v …`"""
        ros = ["--ros-args"]
        if params_file and (PARAMS / f"{exe}.yaml").is_file():
            ros += ["--params-file", str(PARAMS / f"{exe}.yaml")]
        ros += ["-r", f"__ns:={ns}"]
        for k, v in (params or {}).items():
            ros += ["-p", f"{k}:={_param_text(v)}"]
        return self.start(exe, [*own_args, *ros], label=f"{ns}/{exe}", node_names=[f"{ns.rstrip('/')}/{exe}"])

    def loop(self, ns: str = "/elbow", time_mode: str = "realtime", torque_mode: str = "mb",
             position_mode: str = "mb_cascade", plant: Optional[dict] = None) -> list[Proc]:
        """The three-node loop: plant_sim, torque_controller, position_controller (the plant rigid
        with a free load unless `plant` says otherwise; `plant={}` keeps params/plant_sim.yaml's)."""
        common = {"time_mode": time_mode}
        plant = {"mechanics": "rigid", "load": "free"} if plant is None else plant
        return [
            self.node("plant_sim", ns, {**common, **plant}),
            self.node("torque_controller", ns, {**common, "mode": torque_mode}),
            self.node("position_controller", ns, {**common, "mode": position_mode}),
        ]

    def container(self, nodes: Iterable[str], ns: str = "/elbow", params: Optional[dict] = None) -> Proc:
        """`limbact_container --nodes a,b,…` with every hosted node's parameter file (as the Rust
        tests' `container_ros_args`), `-p k:=v` applying to all of them."""
        nodes = list(nodes)
        ros = ["--ros-args", "-r", f"__ns:={ns}"]
        for n in nodes:
            if n != "scenario":
                ros += ["--params-file", str(PARAMS / f"{n}.yaml")]
        for k, v in (params or {}).items():
            ros += ["-p", f"{k}:={_param_text(v)}"]
        return self.start("limbact_container", ["--nodes", ",".join(nodes), *ros], label=f"{ns}/container",
                          node_names=[f"{ns.rstrip('/')}/{n}" for n in nodes])

    def emulated_driver(self, ns: str = "/drv", link: str = "lt", params: Optional[dict] = None) -> Proc:
        """joint_driver on the emulated EtherCAT segment: a veth pair `<link>m` ↔ `<link>s` made here
        (inside the caller's own namespace, no address on either end), `limbact-sim ethercat` on
        one end, the driver on the other. Needs root."""
        master, slave = f"{link}m", f"{link}s"
        self._plan.append(("link", master, slave))
        self._link(master, slave)
        self.start("limbact-sim", ["ethercat", "--interface", slave, "--mechanics", "rigid", "--load", "blocked"],
                   label="ethercat-emulator", stdin=True)
        time.sleep(0.3)
        # the safe state must not depend on this VM's stalls while nobody commands the driver
        return self.node("joint_driver", ns, {"interface": master, "mechanics": "rigid", "frame_deadline_s": 0.05,
                                              **(params or {})})

    def _link(self, master: str, slave: str) -> None:
        _sh("ip", "link", "add", master, "type", "veth", "peer", "name", slave)
        self._links.append(master)
        _sh("ip", "link", "set", master, "up")
        _sh("ip", "link", "set", slave, "up")

    def node_names(self) -> list[str]:
        return [n for p in self.procs for n in p.node_names]

    def wait_up(self, ros, timeout_s: float = 15.0, attempts: int = 4) -> list[str]:
        """Waits until rclpy sees every node started here with its parameter services (and the
        lifecycle services of a managed node); returns their names.

        Fast DDS sometimes does not learn some of a node's endpoints from rustdds's discovery for
        a long time (decision 0020): then every process is stopped and started again, at most
        `attempts` times in all; each restart is printed (`FIGURE discovery stall`) and counted in
        `restarts`. Fails the test if the last attempt stalls too."""
        from .ros import LIFECYCLE_SERVICES, PARAMETER_SERVICES
        for attempt in range(attempts):
            try:
                for n in self.node_names():
                    managed = n.rsplit("/", 1)[1] in LIFECYCLE_NODES
                    ros.wait_for_services(n, PARAMETER_SERVICES + (LIFECYCLE_SERVICES if managed else ()), timeout_s)
                self.check_alive()
                return self.node_names()
            except AssertionError as e:
                if attempt + 1 == attempts:
                    raise AssertionError(f"{e}\n{self.logs()}") from None
                udp = udp_counters()
                print(f"FIGURE discovery stall (attempt {attempt + 1}, starting the graph again): {e}; "
                      f"UDP counters of this namespace: {udp}")
                STALLS.append(str(e).split(";", 1)[0] + f" (UDP {udp})")
                self.restarts += 1
                self._relaunch()
        return []

    def _relaunch(self) -> None:
        plan = list(self._plan)
        self.close()
        for step in plan:
            if step[0] == "link":
                self._link(step[1], step[2])
            else:
                _, exe, args, label, names, stdin = step
                self._launch(exe, args, label, names, stdin)
                if exe == "limbact-sim":
                    time.sleep(0.3)

    # ------------------------------------------------------------------ checks
    def check_alive(self) -> None:
        dead = [p for p in self.procs if not p.alive()]
        if dead:
            raise AssertionError("; ".join(f"{p.label} exited ({p.popen.returncode}): {p.log_text()[-2000:]}" for p in dead))

    def logs(self) -> str:
        return "\n".join(f"--- {p.label}\n{p.log_text()[-3000:]}" for p in self.procs)

    def close(self) -> None:
        for p in reversed(self.procs):
            if p.alive():
                p.popen.terminate()
        for p in reversed(self.procs):
            try:
                p.popen.wait(timeout=5)
            except subprocess.TimeoutExpired:
                p.popen.kill()
                p.popen.wait(timeout=5)
        self.procs.clear()
        for link in self._links:
            subprocess.run(["ip", "link", "del", link], capture_output=True)
        self._links.clear()


def udp_counters() -> dict:
    """The kernel's UDP counters of this network namespace (/proc/net/snmp): `RcvbufErrors` counts
    datagrams dropped because a socket's receive buffer was full."""
    try:
        lines = [l.split() for l in pathlib.Path("/proc/net/snmp").read_text().splitlines() if l.startswith("Udp:")]
        return {k: int(v) for k, v in zip(lines[0][1:], lines[1][1:])
                if k in ("InDatagrams", "RcvbufErrors", "SndbufErrors", "InErrors")}
    except (OSError, IndexError, ValueError):
        return {}


def _param_text(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    return str(v)


def _sh(*cmd: str) -> None:
    subprocess.run(cmd, check=True, capture_output=True, text=True)
