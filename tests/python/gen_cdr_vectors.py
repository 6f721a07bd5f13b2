#!/usr/bin/env python3
"""Writes msgs/tests/data/rclpy-cdr-vectors.json: for every ROS type the limbact_msgs crate defines
or uses (every `=> "pkg/msg|srv/Name"` in msgs/src/*.rs), a value and the bytes real rclpy's
`serialize_message` makes of it (limbact_interfaces through the rosidl of build_interfaces.sh).
The Rust test msgs/tests/cdr_vectors.rs encodes and decodes every case byte for byte;
suite_rclpy/test_cdr_vectors.py regenerates the file in memory and fails if the committed one differs.

Bytes: the 4-byte encapsulation header and the content; alignment padding zeroed and the trailing
alignment cut (Fast CDR leaves stale bytes there, CDR gives them no value: limbact_testing.cdr).
The 13 cases of shared/design/cdr-vectors.json keep their names and values.

    .venv/bin/python tests/python/gen_cdr_vectors.py [--check]
"""

from __future__ import annotations

import json
import pathlib
import re
import sys

HERE = pathlib.Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from limbact_testing import env  # noqa: E402,F401
from limbact_testing.cdr import content, message_type  # noqa: E402
from rclpy.serialization import serialize_message  # noqa: E402
from rosidl_parser.definition import NamespacedType  # noqa: E402,F401

REPO = HERE.parents[1]
OUT = REPO / "msgs" / "tests" / "data" / "rclpy-cdr-vectors.json"
SEED = REPO / "msgs" / "tests" / "data" / "rclpy-cdr-vectors.seed.json"


def ros_types() -> list[str]:
    found = []
    for f in sorted((REPO / "msgs" / "src").glob("*.rs")):
        for m in re.finditer(r'=>\s*"([a-z_]+/(?:msg|srv|action)/[A-Za-z0-9_]+)"', f.read_text()):
            name = m.group(1)
            pkg, kind, ty = name.split("/")
            if kind == "srv" and not ty.endswith(("_Request", "_Response")):
                continue  # the service itself; its two parts are listed
            found.append(name)
    return list(dict.fromkeys(found))


def cls_of(name: str):
    pkg, kind, ty = name.split("/")
    if kind == "srv":
        srv, part = ty.rsplit("_", 1)
        return getattr(message_type(f"{pkg}/srv/{srv}"), part)
    return message_type(name)


def sample(cls, seed: int):
    """A value of `cls` with every field set, deterministically, to something not its default."""
    msg = cls()
    for i, (field, ty) in enumerate(cls.get_fields_and_field_types().items()):
        k = seed + i
        setattr(msg, field, _value(ty, k, getattr(msg, field)))
    return msg


def _value(ty: str, k: int, current):
    m = re.fullmatch(r"sequence<(.+?)(?:, (\d+))?>", ty)
    if m:
        n = 1 if m.group(2) else 2
        return [_value(m.group(1), k + j, None) for j in range(n)]
    m = re.fullmatch(r"(.+)\[(\d+)\]", ty)
    if m:
        return [_value(m.group(1), k + j, None) for j in range(int(m.group(2)))]
    if ty == "boolean":
        return k % 2 == 0
    if ty in ("double", "float"):
        return 0.25 * (k + 1) * (-1) ** k
    if ty in ("int8", "int16", "int32", "int64"):
        return -(k + 1)
    if ty in ("uint8", "octet", "byte", "char"):
        return (k + 1) % 4 if ty == "uint8" else bytes([k + 1])
    if ty in ("uint16", "uint32", "uint64"):
        return k + 2
    if ty.startswith("string"):
        return f"s{k}"
    return sample(message_type(ty), k)


def to_json(msg):
    if hasattr(msg, "get_fields_and_field_types"):
        return {f: to_json(getattr(msg, f)) for f in msg.get_fields_and_field_types()}
    if isinstance(msg, (list, tuple)) or type(msg).__name__ in ("array", "ndarray"):
        return [to_json(x) for x in msg]
    if isinstance(msg, bytes):
        return msg[0]
    if hasattr(msg, "item"):
        return msg.item()
    return msg


def from_json(cls, value: dict):
    msg = cls()
    for f, ty in cls.get_fields_and_field_types().items():
        if f in value:
            setattr(msg, f, _from(ty, value[f], getattr(msg, f)))
    return msg


def _from(ty: str, v, current):
    m = re.fullmatch(r"sequence<(.+?)(?:, \d+)?>", ty) or re.fullmatch(r"(.+)\[\d+\]", ty)
    if m:
        return [_from(m.group(1), x, None) for x in v]
    if ty in ("octet", "byte", "char"):
        return bytes([v])
    if "/" in ty:
        return from_json(message_type(ty), v)
    return v


def generate() -> dict:
    seed_cases = json.loads(SEED.read_text())["cases"]
    by_type = {}
    cases = []
    for c in seed_cases:  # the shared design file's values, re-serialised by this rclpy
        cls = cls_of(c["type"])
        msg = from_json(cls, c["value"])
        cases.append({"name": c["name"], "type": c["type"], "value": c["value"],
                      "cdr_hex": content(serialize_message(msg), cls).hex()})
        by_type.setdefault(c["type"], c)
    for k, name in enumerate(ros_types()):
        if name in by_type:
            continue
        cls = cls_of(name)
        msg = sample(cls, 3 * k)
        cases.append({"name": name.split("/")[-1].lower(), "type": name, "value": to_json(msg),
                      "cdr_hex": content(serialize_message(msg), cls).hex()})
    import rclpy
    version = getattr(rclpy, "__version__", None)
    if version is None:
        from importlib.metadata import version as v
        version = v("ros-rclpy")
    return {"produced_by": f"rclpy {version} (ROS 2 Jazzy wheels, rmw_fastrtps_cpp) rclpy.serialization.serialize_message "
                           "by tests/python/gen_cdr_vectors.py; bytes include the 4-byte CDR encapsulation header; "
                           "alignment padding zeroed and trailing alignment cut (CDR gives it no value)",
            "cases": cases}


def main() -> int:
    text = json.dumps(generate(), indent=1, ensure_ascii=False) + "\n"
    if "--check" in sys.argv:
        if OUT.read_text() != text:
            print(f"{OUT} is not what rclpy makes now: run {pathlib.Path(__file__).name}", file=sys.stderr)
            return 1
        return 0
    OUT.write_text(text)
    print(f"{OUT}: {len(json.loads(text)['cases'])} cases")
    return 0


if __name__ == "__main__":
    sys.exit(main())
