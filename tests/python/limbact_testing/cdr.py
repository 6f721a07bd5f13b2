"""Plain CDR (XCDR1, little endian) as rclpy lays it out, read field by field from a rosidl
Python message type, to tell content bytes from alignment padding.

Fast CDR does not clear the padding it skips, so `serialize_message` can leave stale bytes there
(seen: `73 3a 3a` after an empty frame_id); CDR gives padding no value. A comparison of our bytes
with rclpy's must therefore skip exactly the padding, and nothing else.
"""

from __future__ import annotations

import importlib
import re
import struct

_PRIM = {"boolean": 1, "octet": 1, "uint8": 1, "int8": 1, "char": 1, "byte": 1, "int16": 2, "uint16": 2,
         "int32": 4, "uint32": 4, "float": 4, "int64": 8, "uint64": 8, "double": 8}


def message_type(name: str):
    """'sensor_msgs/msg/JointState' (or 'std_msgs/Header', as rosidl names nested types) → the class.
    An action's parts ('control_msgs/action/FollowJointTrajectory_Goal', nested as
    'control_msgs/FollowJointTrajectory_Goal') live in the module of the action's class."""
    parts = name.split("/")
    kind = parts[1] if len(parts) == 3 else "msg"
    mod = importlib.import_module(f"{parts[0]}.{kind}")
    if hasattr(mod, parts[-1]):
        return getattr(mod, parts[-1])
    actions = importlib.import_module(f"{parts[0]}.action")
    for attr in dir(actions):
        owner = importlib.import_module(getattr(actions, attr).__module__) if isinstance(getattr(actions, attr), type) else None
        if owner is not None and hasattr(owner, parts[-1]):
            return getattr(owner, parts[-1])
    raise AttributeError(f"no interface type {name}")


class _Walker:
    def __init__(self, buf: bytes):
        if len(buf) < 4 or buf[:2] != b"\x00\x01":
            raise ValueError(f"not little-endian plain CDR: {buf[:4].hex()}")
        self.buf, self.pos, self.padding = buf, 4, set()

    def align(self, n: int) -> None:
        while (self.pos - 4) % n:
            self.padding.add(self.pos)
            self.pos += 1

    def u32(self) -> int:
        self.align(4)
        (v,) = struct.unpack_from("<I", self.buf, self.pos)
        self.pos += 4
        return v

    def field(self, ty: str) -> None:
        m = re.fullmatch(r"sequence<(.+?)(, \d+)?>", ty)
        if m:
            for _ in range(self.u32()):
                self.field(m.group(1))
            return
        m = re.fullmatch(r"(.+)\[(\d+)\]", ty)
        if m:
            for _ in range(int(m.group(2))):
                self.field(m.group(1))
            return
        if ty in _PRIM:
            self.align(_PRIM[ty])
            self.pos += _PRIM[ty]
        elif ty.startswith(("string", "wstring")):
            n = self.u32()
            self.pos += n
        else:
            self.struct(message_type(ty))
        if self.pos > len(self.buf):
            raise ValueError(f"CDR ends inside a {ty}")

    def struct(self, msg_type) -> None:
        fields = msg_type.get_fields_and_field_types()
        if not fields:  # rosidl's structure_needs_at_least_one_member
            self.field("uint8")
        for ty in fields.values():
            self.field(ty)


def layout(buf: bytes, msg_type) -> tuple[int, set[int]]:
    """(end of the content, positions of alignment padding) of `buf` read as `msg_type`."""
    w = _Walker(buf)
    w.struct(msg_type)
    return w.pos, w.padding


def content(buf: bytes, msg_type) -> bytes:
    """The bytes of `buf` with alignment padding set to zero and anything after the content cut."""
    end, pad = layout(buf, msg_type)
    return bytes(0 if i in pad else b for i, b in enumerate(buf[:end]))


def same_cdr(a: bytes, b: bytes, msg_type) -> bool:
    """Equal field for field (padding and trailing alignment ignored)."""
    return content(a, msg_type) == content(b, msg_type)
