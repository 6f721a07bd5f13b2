"""Independent check of the EtherCAT segment emulator (issue 14): SOEM, through pysoem, is a
MainDevice that is not ours. It scans the emulated reference rig on one end of a veth pair inside a
network namespace this test makes (nothing else is in it), reads the identities, brings every
SubDevice to OP and exchanges process data: a valve command written by SOEM reaches the emulated
valve, and the pressures and encoder counts it reads are the plant's.

The SOEM side runs in a child process inside the namespace (`ip netns exec`), so this process never
opens a raw socket itself. Needs root (ip netns).

SOEM's own expected working counter (`expected_wkc`) is 5 here while every LRW comes back with 7,
which is right: an ESC adds 2 to an LRW's counter when any of its FMMUs is written and 1 when any is
read, so the two output terminals give 4 and the three input terminals 3. The SOEM in pysoem 1.1.13
counts an output SubDevice only when its outputs advance the logical byte address; the EL2004's
4 output bits share the byte after the EL4132's image (no byte alignment of sub-byte SubDevices in
that version), so it is not counted (2·1 + 3 = 5). Checked: with the EL2004 given 8 output bits
(a 4-bit gap) SOEM expects 7. Newer SOEM aligns sub-byte SubDevices to a byte and counts 7. The
emulator is not changed; SOEM's figure is printed."""

from __future__ import annotations

import os
import pathlib
import subprocess
import sys
import time
import uuid

import pytest

REPO = pathlib.Path(__file__).resolve().parents[2]


def node_binary(name: str) -> pathlib.Path:
    for c in [pathlib.Path(os.environ.get("LIMBACT_BIN_DIR", "/nonexistent")) / name, REPO / "target" / "release" / name]:
        if c.is_file():
            return c
    raise pytest.UsageError(f"{name} not built; run: cargo build --release --workspace")

pysoem = pytest.importorskip("pysoem")

# the reference rig of params/joint_driver.yaml
EXPECTED = [
    ("EK1100", 0x044C2C52),
    ("EL4132", 0x10243052),
    ("EL2004", 0x07D43052),
    ("EL3102", 0x0C1E3052),
    ("EL3102", 0x0C1E3052),
    ("EL5002", 0x138A3052),
]

SOEM_SIDE = r'''
import struct, sys, time
import pysoem
m = pysoem.Master()
m.open(sys.argv[1])
n = m.config_init()
print("found", n, "SubDevices")
for i, s in enumerate(m.slaves):
    print("slot %d: %s vendor 0x%08x product 0x%08x revision 0x%08x" % (i, s.name, s.man, s.id, s.rev))
size = m.config_map()
print("process image", size, "bytes")
assert m.state_check(pysoem.SAFEOP_STATE, 500000) == pysoem.SAFEOP_STATE, "SAFE-OP"
print("all in SAFE-OP")
expected_wkc = m.expected_wkc
m.state = pysoem.OP_STATE
m.send_processdata(); m.receive_processdata(2000)
m.write_state()
for _ in range(200):
    m.send_processdata(); wkc = m.receive_processdata(2000)
    if m.state_check(pysoem.OP_STATE, 5000) == pysoem.OP_STATE:
        break
assert m.read_state() == pysoem.OP_STATE, "OP: " + ", ".join("%s 0x%x" % (s.name, s.state) for s in m.slaves)
print("all in OP; SOEM's own expected working counter", expected_wkc)
valve, enable, pressures, supply, enc = m.slaves[1], m.slaves[2], m.slaves[3], m.slaves[4], m.slaves[5]
valve.output = struct.pack("<hh", 16384, 0)   # 5 V on channel 1
enable.output = bytes([0x01])
bad = 0
seen = set()
for k in range(300):
    m.send_processdata(); wkc = m.receive_processdata(2000)
    seen.add(wkc)
    # ESC rule: +2 per SubDevice written, +1 per SubDevice read (2 output, 3 input terminals)
    if wkc != 7:
        bad += 1
    time.sleep(0.001)
print("working counters seen", sorted(seen))
for i, s in enumerate(m.slaves):
    print("slot %d image: %d output bytes, %d input bytes" % (i, len(s.output), len(s.input)))
pa = struct.unpack("<BhBh", pressures.input)
ps = struct.unpack("<BhBh", supply.input)
qa = struct.unpack("<HI", enc.input[0:6])[1]
ql = struct.unpack("<HI", enc.input[6:12])[1]
print("300 cycles, working counter other than 7:", bad)
print("chamber A %.3f MPa, chamber B %.3f MPa, supply %.3f MPa, spool %.4f mm" % (
    pa[1] * 1e7 / 32767 / 1e6, pa[3] * 1e7 / 32767 / 1e6, ps[1] * 1e7 / 32767 / 1e6, ps[3] * 5e-4 / 32767 * 1e3))
print("encoder counts q_act %d q_load %d" % (qa, ql))
m.state = pysoem.INIT_STATE
m.write_state()
m.close()
print("RESULT", n, bad, pa[1], ps[1], ps[3])
'''


def sh(*cmd: str) -> None:
    subprocess.run(cmd, check=True, capture_output=True, text=True)


@pytest.fixture
def segment():
    if os.geteuid() != 0:
        pytest.skip("needs root for ip netns")
    ns = "limbact-soem-" + uuid.uuid4().hex[:8]
    sh("ip", "netns", "add", ns)
    emu = None
    try:
        sh("ip", "-n", ns, "link", "set", "lo", "up")
        sh("ip", "-n", ns, "link", "add", "ecm", "type", "veth", "peer", "name", "ecs")
        sh("ip", "-n", ns, "link", "set", "ecm", "up")
        sh("ip", "-n", ns, "link", "set", "ecs", "up")
        emu = subprocess.Popen(
            ["ip", "netns", "exec", ns, str(node_binary("limbact-sim")), "ethercat", "--interface", "ecs",
             "--params", str(REPO / "params" / "joint_driver.yaml"), "--params", str(REPO / "params" / "plant_sim.yaml")],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        time.sleep(0.5)
        yield ns, emu
    finally:
        if emu is not None:
            emu.kill()
            emu.wait()
        subprocess.run(["ip", "netns", "del", ns], capture_output=True)


def test_soem_scans_reaches_op_and_exchanges_process_data(segment):
    ns, emu = segment
    r = subprocess.run(["ip", "netns", "exec", ns, sys.executable, "-c", SOEM_SIDE, "ecm"],
                       capture_output=True, text=True, timeout=120)
    print(r.stdout)
    print(r.stderr, file=sys.stderr)
    emu.kill()
    log = emu.communicate()[0]
    print("--- emulator log ---")
    print(log)
    assert r.returncode == 0, r.stderr
    lines = r.stdout.splitlines()
    assert lines[0] == "found 6 SubDevices"
    for i, (name, product) in enumerate(EXPECTED):
        assert f"slot {i}: {name} vendor 0x00000002 product 0x{product:08x}" in r.stdout
    result = [l for l in lines if l.startswith("RESULT")][0].split()
    n, bad, p_a_raw, p_s_raw, spool_raw = map(int, result[1:])
    assert n == 6 and bad == 0
    # supply 70 bar on a 0-100 bar / 0-10 V transducer
    assert p_s_raw == round(7.0e6 / (1e7 / 32767))
    # the valve opened (5 V, enabled): the spool moved towards +, chamber A rose above B's start
    assert spool_raw > 1000, spool_raw
    assert "valve 5.000 V (command 5.000 V, enable on)" in log
