"""scripts/limbact.launch.py, read as Python source (no ROS needed): every package, executable,
parameter file, parameter name and mode it mentions exists.

- packages: nodes/<pkg>/package.xml names the package, is ament_cargo, and its Cargo.toml builds a
  binary of the executable's name (what colcon installs as install/<pkg>/lib/<pkg>/<exe>);
- parameter files: params/<node>.yaml exists and holds a section for that node;
- parameter names set by the launch file, and every name in params/<node>.yaml: declared by the
  node, according to docs/parameters.md (generated from the nodes' specs and kept current by
  test_parameter_docs.py);
- launch arguments: every LaunchConfiguration is declared; the mode choices are the controllers'
  modes (the snake_case variants of TorqueMode / PositionMode in libs/control) and the defaults are
  the values in params/.
"""

from __future__ import annotations

import ast
import os
import pathlib
import re
import tomllib
import xml.etree.ElementTree as ET

import pytest

from conftest import REPO

LAUNCH = REPO / "scripts" / "limbact.launch.py"
NODE_PARAMS = {"time_mode", "joint_prefix", "period_s", "lockstep_republish_s", "use_sim_time"}


def call_name(node: ast.Call) -> str:
    f = node.func
    return f.id if isinstance(f, ast.Name) else f.attr if isinstance(f, ast.Attribute) else ""


def const(node):
    return node.value if isinstance(node, ast.Constant) else None


def keywords(node: ast.Call) -> dict:
    return {k.arg: k.value for k in node.keywords if k.arg}


@pytest.fixture(scope="module")
def tree():
    source = LAUNCH.read_text(encoding="utf-8")
    compile(source, str(LAUNCH), "exec")
    return ast.parse(source)


def calls(tree, name):
    return [n for n in ast.walk(tree) if isinstance(n, ast.Call) and call_name(n) == name]


def launched_nodes(tree) -> list:
    """(package, executable, name, parameters-argument) of every launch_ros Node(...)."""
    out = []
    for c in calls(tree, "Node"):
        kw = keywords(c)
        out.append((const(kw.get("package")), const(kw.get("executable")), const(kw.get("name")),
                    kw.get("parameters")))
    return out


def yaml_leaves(path) -> dict:
    """Dotted leaf names -> value text of a ROS 2 parameter file (the simple block style of params/)."""
    leaves, stack = {}, []
    for raw in path.read_text(encoding="utf-8").splitlines():
        line = re.sub(r"\s+#.*$", "", raw) if not raw.lstrip().startswith("#") else ""
        if not line.strip():
            continue
        indent = len(line) - len(line.lstrip())
        key, _, value = line.strip().partition(":")
        while stack and stack[-1][0] >= indent:
            stack.pop()
        if value.strip():
            leaves[".".join([k for _, k in stack] + [key])] = value.strip()
        else:
            stack.append((indent, key))
    return leaves


def node_parameters(path, node: str) -> dict:
    """The parameters of `node` in a parameter file (keys `<ns-pattern>/node.ros__parameters.*`)."""
    out = {}
    for name, value in yaml_leaves(path).items():
        head, sep, rest = name.partition(".ros__parameters.")
        if sep and (head == node or head.endswith("/" + node) or head == "/**"):
            out[rest] = value
    return out


def documented_parameters() -> dict:
    """node -> {parameter name: allowed-values text} from docs/parameters.md."""
    text = (REPO / "docs" / "parameters.md").read_text(encoding="utf-8")
    out, node = {}, None
    for line in text.splitlines():
        if line.startswith("## "):
            node = line[3:].strip()
            out[node] = {}
        m = re.match(r"\| `([^`]+)` \| [^|]+ \| [^|]+ \| `[^`]*` \| ((?:[^|\\]|\\.)*) \|", line)
        if node and m:
            out[node][m.group(1)] = m.group(2).strip()
    return out


def rust_modes(file: str, enum: str) -> list:
    src = (REPO / "libs" / "control" / "src" / file).read_text(encoding="utf-8")
    body = re.search(r"pub enum " + enum + r" \{(.*?)\n\}", src, re.S).group(1)
    variants = re.findall(r"^\s*([A-Z][A-Za-z0-9]*),", body, re.M)
    return [re.sub(r"(?<!^)([A-Z])", r"_\1", v).lower() for v in variants]


def launch_arguments(tree) -> dict:
    out = {}
    for c in calls(tree, "DeclareLaunchArgument"):
        kw = keywords(c)
        name = const(c.args[0]) if c.args else const(kw.get("name"))
        choices = kw.get("choices")
        if isinstance(choices, ast.Name):  # a module-level list
            choices = next(a.value for a in ast.walk(tree) if isinstance(a, ast.Assign)
                           and any(isinstance(t, ast.Name) and t.id == choices.id for t in a.targets))
        out[name] = (const(kw.get("default_value")),
                     [const(e) for e in choices.elts] if isinstance(choices, ast.List) else None)
    return out


def test_the_launch_file_imports_only_launch_and_the_standard_library(tree):
    modules = {a.name.split(".")[0] for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
    modules |= {n.module.split(".")[0] for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)}
    assert modules <= {"os", "shlex", "launch", "launch_ros"}, modules
    assert any(isinstance(n, ast.FunctionDef) and n.name == "generate_launch_description" for n in tree.body)


def test_every_package_and_executable_exists(tree):
    nodes = launched_nodes(tree)
    packages = {p for p, _, _, _ in nodes}
    expected = {"plant_sim", "torque_controller", "position_controller", "joint_driver", "limbact_container"}
    if (REPO / "nodes" / "scenario" / "package.xml").exists():
        expected.add("scenario")
    assert packages == expected, f"launched {packages}, node packages {expected}"
    for package, executable, name, _ in nodes:
        xml = REPO / "nodes" / package / "package.xml"
        assert xml.is_file(), f"{package}: no {xml}"
        root = ET.parse(xml).getroot()
        assert root.get("format") == "3" and root.findtext("name") == package
        assert root.findtext("export/build_type") == "ament_cargo"
        cargo = tomllib.loads((REPO / "nodes" / package / "Cargo.toml").read_text(encoding="utf-8"))
        assert cargo["package"]["name"] == package, "colcon-ros-cargo installs under the crate name"
        bins = {b["name"] for b in cargo.get("bin", [])} or {package}
        assert executable in bins, f"{package}: executable {executable} not among {bins}"
        if package == "limbact_container":
            # a name would be a `__node` remap of every hosted node; they keep their own names
            assert name is None, "the container's Node(...) must not set a name"
            continue
        assert name == executable, "node name = executable name: the params/ files are keyed by it"


def test_every_parameter_file_exists_and_has_the_node_section(tree):
    used = [const(c.args[0]) for c in calls(tree, "params_file")]
    assert set(used) >= {"plant_sim", "torque_controller", "position_controller"}, used
    for node in used:
        path = REPO / "params" / f"{node}.yaml"
        assert path.is_file(), f"launch file names {path}, which does not exist"
        assert node_parameters(path, node), f"{path} has no '/**/{node}: ros__parameters' section"
    # params_file() looks in params_dir, whose default is computed from the launch file's path
    default = next(keywords(c)["default_value"] for c in calls(tree, "DeclareLaunchArgument")
                   if const(c.args[0]) == "params_dir")
    assign = next(a for a in tree.body if isinstance(a, ast.Assign)
                  and any(isinstance(t, ast.Name) and t.id == default.id for t in a.targets))
    value = eval(compile(ast.Expression(assign.value), str(LAUNCH), "eval"), {"os": os, "__file__": str(LAUNCH)})
    assert pathlib.Path(value) == REPO / "params"


def test_every_parameter_name_is_declared_by_its_node(tree):
    docs = documented_parameters()
    for package, _, name, parameters in launched_nodes(tree):
        if package in ("scenario", "limbact_container"):
            # the container's dict goes to every hosted node: only what all of them declare
            declared = {"time_mode", "use_sim_time"}
        else:
            file_names = set(node_parameters(REPO / "params" / f"{name}.yaml", name))
            if name == "joint_driver":  # the bus.* group is declared from the file itself
                file_names = {n for n in file_names if not n.startswith("bus.")}
            if name in docs:  # the node's own spec
                declared = set(docs[name])
                assert file_names <= declared, f"params/{name}.yaml sets undeclared {file_names - declared}"
            else:  # no generated table for it yet: its file plus the node-level names
                declared = file_names | NODE_PARAMS
        for d in ast.walk(parameters) if parameters is not None else []:
            if isinstance(d, ast.Dict):
                for k in d.keys:
                    assert const(k) in declared, f"{name}: launch file sets '{const(k)}', not declared by the node"


def test_launch_arguments_are_declared_and_match_the_nodes(tree):
    args = launch_arguments(tree)
    used = {const(c.args[0]) for c in calls(tree, "LaunchConfiguration")}
    assert used <= set(args), f"undeclared launch arguments: {used - set(args)}"
    assert args["namespace"][0] == "/elbow"
    docs = documented_parameters()
    for node, arg in [("plant_sim", "time_mode"), ("torque_controller", "time_mode"), ("position_controller", "time_mode")]:
        allowed = docs[node]["time_mode"]
        assert allowed == "one of: " + ", ".join(args[arg][1]), (node, allowed, args[arg][1])
    assert args["time_mode"][0] == "lockstep"
    assert args["actuator"] == ("plant_sim", ["plant_sim", "joint_driver"])
    assert args["interface"][0] == node_parameters(REPO / "params" / "joint_driver.yaml", "joint_driver")["interface"]
    for node, arg, file, enum in [("torque_controller", "torque_mode", "torque.rs", "TorqueMode"),
                                  ("position_controller", "position_mode", "position.rs", "PositionMode")]:
        default, choices = args[arg]
        assert choices == rust_modes(file, enum), f"{arg}: {choices} vs the library's {rust_modes(file, enum)}"
        in_file = node_parameters(REPO / "params" / f"{node}.yaml", node)["mode"]
        assert default == in_file, f"{arg} default {default} differs from params/{node}.yaml mode {in_file}"
