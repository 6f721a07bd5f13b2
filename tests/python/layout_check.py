"""What the shipped viewer layouts (docs/layouts/) name, and whether a recorded bag holds it.

A layout names topics and field paths in its tool's own syntax:
- Foxglove: a message path `/topic.field.sub[index]` (Plot `paths[].value`), a bare topic
  (RawMessages `topicPath`, a 3D URDF layer's `jointStatesTopic`);
- PlotJuggler: a curve name `/topic/field/sub`, and for `sensor_msgs/msg/JointState`
  `/topic/<joint name>/<position|velocity|effort>` (its JointState parser names series that way).

`Bag` reads the channels and `ros2msg` schemas of rosbag2 MCAP files with the `mcap` package and
resolves such paths against the schema text (field names and types), and array indexes and joint
names against the first message, decoded with rosbags. Every problem found is returned as one line
naming the layout, the path and what is missing, so a test can assert the list is empty."""

from __future__ import annotations

import dataclasses
import json
import pathlib
import re
import sys
import xml.etree.ElementTree as ET

PRIMITIVES_NUMERIC = {
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
    "int32", "uint32", "int64", "uint64",
}
PRIMITIVES = PRIMITIVES_NUMERIC | {"string", "wstring"}
JOINT_STATE = "sensor_msgs/msg/JointState"
JOINT_STATE_FIELDS = ("position", "velocity", "effort")
# keys of a Foxglove layout whose string value is a bare topic name
FOXGLOVE_TOPIC_KEYS = {"topicPath", "jointStatesTopic", "topic", "diffTopicPath"}


@dataclasses.dataclass(frozen=True)
class Field:
    name: str
    type: str  # "pkg/Name" or a primitive
    array: bool


def _short(ros_type: str) -> str:
    """`pkg/msg/Name` -> `pkg/Name` (the form ros2msg dependency blocks use)."""
    parts = ros_type.split("/")
    return f"{parts[0]}/{parts[-1]}" if len(parts) == 3 else ros_type


def parse_ros2msg(root_type: str, text: str) -> dict[str, list[Field]]:
    """Message definitions by `pkg/Name`, from one `ros2msg` schema (root first, then `MSG:` blocks)."""
    blocks = re.split(r"^=+\s*$", text, flags=re.M)
    defs: dict[str, list[Field]] = {}
    for i, block in enumerate(blocks):
        lines = block.strip("\n").splitlines()
        if i == 0:
            name = _short(root_type)
        else:
            head = next((l for l in lines if l.strip()), "")
            if not head.startswith("MSG: "):
                raise ValueError(f"{root_type}: schema block {i} does not start with 'MSG: ': {head!r}")
            name = _short(head[5:].strip())
            lines = lines[lines.index(head) + 1:]
        pkg = name.split("/")[0]
        fields = []
        for line in lines:
            line = line.split("#", 1)[0].strip()
            if not line:
                continue
            parts = line.split()
            if len(parts) < 2 or "=" in parts[1] or (len(parts) > 2 and parts[2].startswith("=")):
                continue  # constant, not a field
            typ, fname = parts[0], parts[1]
            array = "[" in typ
            base = typ.split("[", 1)[0]
            base = re.sub(r"<=\d+$", "", base)  # bounded string
            if base not in PRIMITIVES and "/" not in base:
                base = "std_msgs/Header" if base == "Header" else f"{pkg}/{base}"
            fields.append(Field(fname, base, array))
        defs[name] = fields
    return defs


_SEGMENT = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*)((?:\[\d+\])*)$")


@dataclasses.dataclass
class Channel:
    topic: str
    ros_type: str
    defs: dict[str, list[Field]]
    messages: int
    first: object | None  # the first message, decoded (None without messages)


class Bag:
    """Channels of one or more runs' MCAP files: a topic counts if some run recorded messages on it."""

    def __init__(self, mcap_files: list[pathlib.Path]):
        from mcap.reader import make_reader

        self.channels: dict[str, Channel] = {}
        self.files = list(mcap_files)
        for path in self.files:
            with path.open("rb") as f:
                reader = make_reader(f)
                summary = reader.get_summary()
                if summary is None:
                    raise ValueError(f"{path}: no summary section")
                counts = summary.statistics.channel_message_counts if summary.statistics else {}
                for cid, ch in summary.channels.items():
                    schema = summary.schemas[ch.schema_id]
                    n = counts.get(cid, 0)
                    known = self.channels.get(ch.topic)
                    if known is not None and known.messages > 0:
                        continue
                    self.channels[ch.topic] = Channel(
                        ch.topic, schema.name, parse_ros2msg(schema.name, schema.data.decode()), n, None)
        self._decode_first()

    def _decode_first(self) -> None:
        from rosbags.highlevel import AnyReader
        from rosbags.typesys import Stores, get_typestore

        wanted = {t for t, c in self.channels.items() if c.messages > 0}
        for path in self.files:
            if not wanted:
                return
            with AnyReader([path.parent], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
                conns = [c for c in reader.connections if c.topic in wanted]
                seen = set()
                for conn, _t, raw in reader.messages(connections=conns):
                    if conn.topic in seen:
                        continue
                    self.channels[conn.topic].first = reader.deserialize(raw, conn.msgtype)
                    seen.add(conn.topic)
                    if seen == {c.topic for c in conns}:
                        break
                wanted -= seen

    # -- resolving --------------------------------------------------------------------------

    def check_topic(self, where: str, topic: str) -> list[str]:
        ch = self.channels.get(topic)
        if ch is None:
            return [f"{where}: topic {topic} is in no recorded bag"]
        if ch.messages == 0:
            return [f"{where}: topic {topic} is recorded with no messages in every run"]
        return []

    def check_fields(self, where: str, topic: str, segments: list[str], label: str = "") -> list[str]:
        """`segments`: field names, each optionally followed by `[index]`; the leaf must be numeric."""
        problems = self.check_topic(where, topic)
        if problems:
            return problems
        ch = self.channels[topic]
        typ, value, array_pending = _short(ch.ros_type), ch.first, False
        for seg in segments:
            m = _SEGMENT.match(seg)
            if m is None:
                return [f"{where}: {topic}: malformed path segment {seg!r}"]
            name, idx_text = m.group(1), m.group(2)
            if typ in PRIMITIVES:
                return [f"{where}: {topic}: {typ} has no field {name!r}"]
            fields = {f.name: f for f in ch.defs.get(typ, [])}
            if typ not in ch.defs:
                return [f"{where}: {topic}: schema holds no definition of {typ}"]
            f = fields.get(name)
            if f is None:
                return [f"{where}: {topic}: {typ} has no field {name!r} (fields: {', '.join(fields)})"]
            value = getattr(value, name, None) if value is not None else None
            indexes = [int(i) for i in re.findall(r"\[(\d+)\]", idx_text)]
            if indexes and not f.array:
                return [f"{where}: {topic}: {name} is not an array but is indexed"]
            if f.array and not indexes:
                array_pending = True
            for i in indexes:
                if value is None or i >= len(value):
                    n = "?" if value is None else len(value)
                    return [f"{where}: {topic}: {name}[{i}] is past the array's {n} elements"]
                if ch.ros_type == JOINT_STATE and name in JOINT_STATE_FIELDS and label:
                    joint = ch.first.name[i]
                    if not label.startswith(joint):
                        return [f"{where}: {topic}: {name}[{i}] is joint {joint!r}, the label says {label!r}"]
                value = value[i]
            typ = f.type
        if array_pending or typ not in PRIMITIVES_NUMERIC:
            return [f"{where}: {topic}: {'.'.join(segments)} is not a number ({typ})"]
        return []

    def check_foxglove_path(self, where: str, path: str, label: str = "") -> list[str]:
        topic, _, rest = path.partition(".")
        if not rest:
            return self.check_topic(where, topic)
        return self.check_fields(where, topic, rest.split("."), label)

    def check_plotjuggler_curve(self, where: str, curve: str) -> list[str]:
        # the topic is the longest recorded topic name that prefixes the curve
        candidates = [t for t in self.channels if curve.startswith(t + "/")]
        if not candidates:
            return [f"{where}: curve {curve}: its topic is in no recorded bag"]
        topic = max(candidates, key=len)
        rest = curve[len(topic) + 1:].split("/")
        ch = self.channels[topic]
        if ch.ros_type == JOINT_STATE:
            problems = self.check_topic(where, topic)
            if problems:
                return problems
            if len(rest) != 2 or rest[1] not in JOINT_STATE_FIELDS:
                return [f"{where}: curve {curve}: JointState series are /topic/<joint>/<position|velocity|effort>"]
            joint, field = rest
            if joint not in ch.first.name:
                return [f"{where}: curve {curve}: no joint {joint!r} in {topic} (joints: {list(ch.first.name)})"]
            if len(getattr(ch.first, field)) != len(ch.first.name):
                return [f"{where}: curve {curve}: {topic} carries no {field} per joint"]
            return []
        return self.check_fields(where, topic, rest)


# -- what the layouts name ------------------------------------------------------------------

def foxglove_references(layout: dict) -> tuple[list[tuple[str, str]], list[str]]:
    """(message paths with their labels from Plot panels, bare topics from any panel)."""
    paths: list[tuple[str, str]] = []
    topics: list[str] = []

    def walk(node):
        if isinstance(node, dict):
            for k, v in node.items():
                if k in FOXGLOVE_TOPIC_KEYS and isinstance(v, str) and v:
                    topics.append(v)
                walk(v)
        elif isinstance(node, list):
            for v in node:
                walk(v)

    for panel_id, cfg in layout["configById"].items():
        if panel_id.startswith("Plot!"):
            for p in cfg["paths"]:
                paths.append((p["value"], p.get("label", "")))
        walk(cfg)
    return paths, topics


def foxglove_panels_in_layout(tree) -> list[str]:
    """Panel ids the `layout` tree places (leaves of the mosaic)."""
    if isinstance(tree, str):
        return [tree]
    return foxglove_panels_in_layout(tree["first"]) + foxglove_panels_in_layout(tree["second"])


def plotjuggler_curves(xml_text: str) -> list[str]:
    root = ET.fromstring(xml_text)
    return [c.attrib["name"] for c in root.iter("curve")]


def check_urdf_layers(bag: Bag, foxglove: dict, repo: pathlib.Path) -> list[str]:
    """A 3D panel's URDF layer: its `package://` URL is a file of a shipped description package,
    its joints are the ones `jointStatesTopic` carries, the followed frame is one of its links."""
    problems: list[str] = []
    for panel_id, cfg in foxglove["configById"].items():
        if not panel_id.startswith("3D!"):
            continue
        links: set[str] = set()
        for layer in cfg.get("layers", {}).values():
            if layer.get("layerId") != "foxglove.Urdf":
                continue
            url = layer.get("url", "")
            m = re.match(r"^package://([A-Za-z0-9_]+)/(.+)$", url)
            if layer.get("sourceType") != "url" or m is None:
                problems.append(f"foxglove: {panel_id}: URDF layer source {url!r} is not a package:// URL")
                continue
            file = repo / "description" / m.group(1) / m.group(2)
            if not (repo / "description" / m.group(1) / "package.xml").is_file() or not file.is_file():
                problems.append(f"foxglove: {panel_id}: {url} is no file of a package in description/")
                continue
            robot = ET.parse(file).getroot()
            links |= {l.attrib["name"] for l in robot.iter("link")}
            joints = [j.attrib["name"] for j in robot.iter("joint") if j.attrib.get("type") != "fixed"]
            topic = layer.get("jointStatesTopic", "")
            if layer.get("controlMode") != "jointStates" or bag.check_topic(panel_id, topic):
                problems.append(f"foxglove: {panel_id}: URDF layer not driven by a recorded joint_states ({topic!r})")
                continue
            names = list(bag.channels[topic].first.name)
            if sorted(names) != sorted(joints):
                problems.append(f"foxglove: {panel_id}: {url} moves joints {joints}, {topic} carries {names}")
        follow = cfg.get("followTf")
        if follow and follow not in links:
            problems.append(f"foxglove: {panel_id}: followTf {follow!r} is no link of its URDF ({sorted(links)})")
    return problems


def check_layouts(bag: Bag, foxglove: dict, plotjuggler_xml: str, repo: pathlib.Path) -> list[str]:
    problems: list[str] = check_urdf_layers(bag, foxglove, repo)
    paths, topics = foxglove_references(foxglove)
    for p, label in paths:
        problems += bag.check_foxglove_path("foxglove", p, label)
    for t in topics:
        problems += bag.check_topic("foxglove", t)
    placed = set(foxglove_panels_in_layout(foxglove["layout"]))
    for panel_id in foxglove["configById"]:
        if panel_id not in placed:
            problems.append(f"foxglove: panel {panel_id} is configured but not placed in the layout")
    for c in plotjuggler_curves(plotjuggler_xml):
        problems += bag.check_plotjuggler_curve("plotjuggler", c)
    return problems


def load(layout_dir: pathlib.Path) -> tuple[dict, str]:
    foxglove = json.loads((layout_dir / "limbact.foxglove.json").read_text())
    plotjuggler = (layout_dir / "limbact.plotjuggler.xml").read_text()
    return foxglove, plotjuggler


# -- a picture of the Foxglove layout's plots, drawn from a recorded bag -------------------

PALETTE = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b")


def value_at(msg, segments: list[str]) -> float:
    """The number a resolved field path (`check_fields` said yes) points at in one message."""
    value = msg
    for seg in segments:
        m = _SEGMENT.match(seg)
        if m is None:
            raise ValueError(f"malformed path segment {seg!r}")
        value = getattr(value, m.group(1))
        for i in re.findall(r"\[(\d+)\]", m.group(2)):
            value = value[int(i)]
    return float(value)


def plot_series(bag_dir: pathlib.Path, foxglove: dict) -> list[tuple[str, list[tuple[str, list[tuple[float, float]]]]]]:
    """Per Plot panel of the layout (in layout order): its title and, per path, (label, [(t s, y)]);
    t is the header stamp from the run's first message, as the layout plots it."""
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    panels = [p for p in foxglove_panels_in_layout(foxglove["layout"]) if p.startswith("Plot!")]
    wanted: dict[str, list[tuple[int, int, list[str]]]] = {}
    out = []
    for k, panel_id in enumerate(panels):
        cfg = foxglove["configById"][panel_id]
        series = []
        for j, p in enumerate(cfg["paths"]):
            topic, _, rest = p["value"].partition(".")
            wanted.setdefault(topic, []).append((k, j, rest.split(".")))
            series.append((p.get("label") or p["value"], []))
        out.append((cfg.get("foxglovePanelTitle", panel_id), series))
    t0 = None
    with AnyReader([bag_dir], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        conns = [c for c in reader.connections if c.topic in wanted]
        for conn, _t, raw in reader.messages(connections=conns):
            msg = reader.deserialize(raw, conn.msgtype)
            stamp = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
            t0 = stamp if t0 is None else t0
            for k, j, segments in wanted[conn.topic]:
                out[k][1][j][1].append((stamp - t0, value_at(msg, segments)))
    return out


def _ticks(lo: float, hi: float, n: int = 5) -> list[float]:
    import math

    span = hi - lo
    if span <= 0:
        return [lo]
    raw = span / n
    mag = 10 ** math.floor(math.log10(raw))
    step = next(s * mag for s in (1, 2, 2.5, 5, 10) if s * mag >= raw)
    first = math.ceil(lo / step) * step
    return [first + i * step for i in range(int((hi - first) / step + 1e-9) + 1)]


def render_svg(panels, title: str, width: int = 1100, panel_h: int = 210) -> str:
    """An SVG of stacked time plots (one per panel, legend on the right); plain SVG, no fonts needed."""
    from xml.sax.saxutils import escape

    left, right, top, gap = 80, 300, 40, 34
    height = top + len(panels) * (panel_h + gap) + 20
    pw = width - left - right
    parts = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{width}" height="{height}" '
             f'viewBox="0 0 {width} {height}" font-family="sans-serif" font-size="12">',
             f'<rect width="{width}" height="{height}" fill="white"/>',
             f'<text x="{left}" y="22" font-size="15">{escape(title)}</text>']
    t_max = max((pts[-1][0] for _, series in panels for _, pts in series if pts), default=1.0) or 1.0
    for k, (ptitle, series) in enumerate(panels):
        y0 = top + k * (panel_h + gap) + 16
        ys = [y for _, pts in series for _, y in pts if y == y and abs(y) != float("inf")]
        lo, hi = (min(ys), max(ys)) if ys else (-1.0, 1.0)
        pad = max((hi - lo) * 0.08, 1e-12 if hi != lo else max(abs(hi) * 0.1, 1e-9))
        lo, hi = lo - pad, hi + pad

        def sx(t):
            return left + pw * t / t_max

        def sy(v):
            return y0 + panel_h * (hi - v) / (hi - lo)

        parts.append(f'<text x="{left}" y="{y0 - 5}" font-size="13">{escape(ptitle)}</text>')
        parts.append(f'<rect x="{left}" y="{y0}" width="{pw}" height="{panel_h}" fill="none" stroke="#888"/>')
        for v in _ticks(lo, hi):
            parts.append(f'<line x1="{left}" x2="{left + pw}" y1="{sy(v):.1f}" y2="{sy(v):.1f}" stroke="#eee"/>')
            parts.append(f'<text x="{left - 6}" y="{sy(v) + 4:.1f}" text-anchor="end">{v:.4g}</text>')
        for t in _ticks(0.0, t_max):
            parts.append(f'<text x="{sx(t):.1f}" y="{y0 + panel_h + 14}" text-anchor="middle">{t:.3g} s</text>')
        for j, (label, pts) in enumerate(series):
            color = PALETTE[j % len(PALETTE)]
            finite = [(t, y) for t, y in pts if y == y and abs(y) != float("inf")]
            coords = " ".join(f"{sx(t):.1f},{sy(y):.1f}" for t, y in finite)
            parts.append(f'<polyline fill="none" stroke="{color}" stroke-width="1.3" points="{coords}"/>')
            ly = y0 + 14 + 18 * j
            parts.append(f'<line x1="{left + pw + 12}" x2="{left + pw + 36}" y1="{ly - 4}" y2="{ly - 4}" '
                         f'stroke="{color}" stroke-width="2"/>')
            parts.append(f'<text x="{left + pw + 42}" y="{ly}">{escape(label)}</text>')
    parts.append("</svg>")
    return "\n".join(parts) + "\n"


def main(argv: list[str]) -> int:
    """`layout_check.py render RUN_BAG_DIR OUT.svg`: the Foxglove layout's plots of one run."""
    if len(argv) != 4 or argv[1] != "render":
        print("usage: layout_check.py render RUN_BAG_DIR OUT.svg", file=sys.stderr)
        return 2
    bag_dir, out = pathlib.Path(argv[2]), pathlib.Path(argv[3])
    layout_dir = pathlib.Path(__file__).resolve().parents[2] / "docs" / "layouts"
    foxglove, _ = load(layout_dir)
    panels = plot_series(bag_dir, foxglove)
    empty = [label for _, series in panels for label, pts in series if not pts]
    if empty:
        print(f"{bag_dir}: no samples for {empty}", file=sys.stderr)
        return 1
    out.write_text(render_svg(panels, f"{bag_dir.parent.name}: the Foxglove layout's plots, from its bag"))
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
