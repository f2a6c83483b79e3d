"""The ROS reference of the documentation, generated from the code's own declarations at every build.

Each node class is constructed, as `ros2 run` would start it, in a child process with DDS discovery off
(ROS_AUTOMATIC_DISCOVERY_RANGE=OFF: it meets no graph and no graph meets it), and read back: every
parameter with its value at start (the default), its descriptor (what `ros2 param describe` shows:
description, read-only, range or choices), every publisher and subscription with its type and QoS, and its
services. The launch files' arguments are read from their DeclareLaunchArgument calls. Nothing here is
typed by hand, so the reference cannot drift from the code: a parameter added, removed or made live shows
up in the next `make docs`.

    python docs/_ext/rosref.py OUT.json      # the child: write what the nodes declare (tests use it too)

In a page (MyST): a fenced directive ```{ros-parameters} actor```, ```{ros-topics}```, ```{ros-services}```,
```{ros-live-parameters}``` or ```{ros-launch-arguments} intuphys_agent/launch/intuphys.launch.py```.
"""
from __future__ import annotations

import ast
import functools
import json
import os
import pathlib
import subprocess
import sys
import tempfile

ROOT = pathlib.Path(__file__).resolve().parents[2]
SRC = ROOT / "ros_ws" / "src"
# (node name, module, class): every node executable of the packages (intuphys_agent's `graph` composes these).
NODES = [
    ("simulator", "intuphys_sim.nodes.simulator", "SimulatorNode"),
    ("predictor", "intuphys_agent.nodes.predictor", "PredictorNode"),
    ("motivator", "intuphys_agent.nodes.motivator", "MotivatorNode"),
    ("actor", "intuphys_agent.nodes.actor", "ActorNode"),
    ("recorder", "intuphys_agent.nodes.recorder", "RecorderNode"),
    ("foxglove", "intuphys_agent.nodes.foxglove", "FoxgloveNode"),
]
PACKAGE = {"simulator": "intuphys_sim"}
# Started with another value than its default, so that building the docs binds no fixed port; the default
# shown is the node's declared one (its module's PARAMETERS).
OVERRIDES = {"foxglove": {"port": 0}}
LAUNCH_FILES = ["intuphys_agent/launch/intuphys.launch.py", "intuphys_sim/launch/simulator.launch.py"]
ROS_OWN = {"/parameter_events"}  # rclpy's own publisher on every node
RCLPY_PARAMETERS = {"use_sim_time", "start_type_description_service"}  # declared by rclpy on every node


# ----------------------------------------------------------------------------- the child: read the nodes
def _type_name(cls) -> str:
    """intuphys_msgs.msg._scene_state.SceneState -> intuphys_msgs/msg/SceneState."""
    parts = cls.__module__.split(".")
    return f"{parts[0]}/{parts[1]}/{cls.__name__}"


def _qos(profile, raw: bool = False) -> str:
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, ReliabilityPolicy

    words = ["reliable" if profile.reliability == ReliabilityPolicy.RELIABLE else "best effort",
             "transient local" if profile.durability == DurabilityPolicy.TRANSIENT_LOCAL else "volatile",
             "keep all" if profile.history == HistoryPolicy.KEEP_ALL else f"depth {profile.depth}"]
    return ", ".join(words) + (", serialized" if raw else "")


def _profile_name(profile) -> str | None:
    """The names of the intuphys_sim.plumbing.qos profiles this one equals (two may be equal), if any."""
    from intuphys_sim.plumbing import qos

    names = [n for n in ("LATCHED", "STREAM", "COMMANDS", "INBOX", "LATCHED_INBOX", "CLOCK")
             if getattr(qos, n) == profile]
    return " = ".join(names) or None


def _value_type(value) -> str:
    if isinstance(value, bool):
        return "bool"
    if isinstance(value, int):
        return "integer"
    if isinstance(value, float):
        return "double"
    if isinstance(value, str):
        return "string"
    if isinstance(value, (list, tuple)):
        return "string array" if all(isinstance(x, str) for x in value) else "array"
    return type(value).__name__


def _read(node, name: str, module) -> dict:
    specs = getattr(module, "PARAMETERS", {})
    names = list(node._parameters)
    out = {"name": name, "module": module.__name__,
           "summary": (module.__doc__ or "").strip().splitlines()[0] if module.__doc__ else "",
           "parameters": [], "publishers": [], "subscriptions": [], "services": []}
    for pname, desc in zip(names, node.describe_parameters(names)):
        value = node.get_parameter(pname).value
        if pname in OVERRIDES.get(name, {}):
            value = specs[pname].default
        out["parameters"].append({
            "name": pname, "type": _value_type(value), "default": list(value) if isinstance(value, tuple) else value,
            "constraint": desc.additional_constraints, "read_only": bool(desc.read_only),
            "description": desc.description, "rclpy": pname in RCLPY_PARAMETERS})
    for pub in node.publishers:
        if pub.topic_name not in ROS_OWN:
            out["publishers"].append({"topic": pub.topic_name, "type": _type_name(pub.msg_type),
                                      "qos": _qos(pub.qos_profile), "profile": _profile_name(pub.qos_profile)})
    for sub in node.subscriptions:
        out["subscriptions"].append({"topic": sub.topic_name, "type": _type_name(sub.msg_type),
                                     "qos": _qos(sub.qos_profile, sub.raw), "profile": _profile_name(sub.qos_profile)})
    for srv in node.services:
        if not srv.srv_name.startswith(f"{name}/"):  # rclpy's parameter and type-description services
            out["services"].append({"service": "/" + srv.srv_name.lstrip("/"), "type": _type_name(srv.srv_type)})
    return out


def dump(path: str) -> None:
    """Construct every node (and the experiment runner's monitor, a reader of the graph), write what each
    declares to `path` as JSON."""
    import importlib

    import rclpy

    records = []
    os.chdir(tempfile.mkdtemp(prefix="rosref-"))  # the recorder makes its default output folder here
    for name, module_name, cls_name in NODES:
        module = importlib.import_module(module_name)
        args = ["--ros-args"] + [x for k, v in OVERRIDES.get(name, {}).items() for x in ("-p", f"{k}:={v}")]
        rclpy.init(args=args)
        try:
            node = getattr(module, cls_name)()
            records.append({**_read(node, name, module), "package": PACKAGE.get(name, "intuphys_agent")})
            node.destroy_node()
        finally:
            rclpy.shutdown()
    from intuphys_agent.experiment import monitor

    rclpy.init(args=["--ros-args"])
    try:
        m = monitor.Monitor()
        records.append({**_read(m.node, "experiment_monitor", monitor), "package": "intuphys_agent",
                        "runner": True})
        m.node.destroy_node()
    finally:
        rclpy.shutdown()
    pathlib.Path(path).write_text(json.dumps({"nodes": records, "launch": launch_arguments()}, indent=1))


# ----------------------------------------------------------------------------- launch arguments (parsed)
def _text(node) -> str:
    if isinstance(node, ast.Constant):
        return str(node.value)
    return ast.unparse(node)  # a substitution, e.g. the shipped parameter file's path


def launch_arguments() -> dict:
    """{launch file: {"doc": first docstring line, "arguments": [{name, default, description, choices}]}}."""
    out = {}
    for rel in LAUNCH_FILES:
        tree = ast.parse((SRC / rel).read_text())
        args = []
        for call in ast.walk(tree):
            if isinstance(call, ast.Call) and getattr(call.func, "id", None) == "DeclareLaunchArgument":
                kw = {k.arg: k.value for k in call.keywords}
                args.append({"name": call.args[0].value,
                             "default": _text(kw["default_value"]) if "default_value" in kw else None,
                             "description": _text(kw["description"]) if "description" in kw else "",
                             "choices": ast.literal_eval(kw["choices"]) if "choices" in kw else None})
        out[rel] = {"doc": (ast.get_docstring(tree) or "").splitlines()[0], "arguments": args}
    return out


# ----------------------------------------------------------------------------- the build: tables
@functools.lru_cache(maxsize=None)
def declarations() -> dict:
    """What the nodes declare, read by a child process (rclpy stays out of the Sphinx process)."""
    with tempfile.TemporaryDirectory() as tmp:
        out = pathlib.Path(tmp) / "rosref.json"
        env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="OFF", PYTHONUNBUFFERED="1")
        p = subprocess.run([sys.executable, __file__, str(out)], env=env, capture_output=True, text=True, timeout=300)
        if p.returncode != 0 or not out.is_file():
            raise RuntimeError(f"rosref: reading the nodes' declarations failed (is the environment set up? "
                               f"`make setup`, then `. scripts/env.sh`):\n{p.stderr[-3000:]}")
        return json.loads(out.read_text())


def _show(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return f"'{value}'"
    if isinstance(value, list):
        return "[" + ", ".join(_show(x) for x in value) + "]"
    return repr(value)


def _nodes() -> dict:
    return {n["name"]: n for n in declarations()["nodes"]}


def setup(app):
    from docutils import nodes
    from docutils.parsers.rst import Directive

    def literal(text: str):
        return nodes.literal(text=text)

    def cell(content):
        entry = nodes.entry()
        para = nodes.paragraph()
        for part in content if isinstance(content, list) else [content]:
            para += part if isinstance(part, nodes.Node) else nodes.Text(str(part))
        entry += para
        return entry

    def table(head: list[str], rows: list[list], widths: list[int] | None = None):
        t = nodes.table(classes=["rosref"])
        group = nodes.tgroup(cols=len(head))
        t += group
        for w in widths or [1] * len(head):
            group += nodes.colspec(colwidth=w)
        thead = nodes.thead()
        row = nodes.row()
        for h in head:
            row += cell(h)
        thead += row
        group += thead
        body = nodes.tbody()
        for r in rows:
            row = nodes.row()
            for c in r:
                row += cell(c)
            body += row
        group += body
        return t

    class Parameters(Directive):
        """The parameters one node declares."""

        required_arguments = 1

        def run(self):
            node = _nodes()[self.arguments[0]]
            rows = []
            for p in node["parameters"]:
                desc = p["description"] or "use /clock as the time source"
                desc = f"(rclpy's own) {desc}" if p["rclpy"] else desc
                rows.append([[literal(p["name"])], p["type"], [literal(_show(p["default"]))],
                             p["constraint"] or "-", "read-only" if p["read_only"] else "live", desc])
            return [table(["parameter", "type", "default", "range or choices", "at run time", "description"], rows,
                          [18, 7, 12, 14, 7, 42])]

    class Topics(Directive):
        """Every topic of the graph: its type, who publishes it and who reads it, with the QoS of each side."""

        def run(self):
            topics: dict[str, dict] = {}
            for n in declarations()["nodes"]:
                who = n["name"] + (" (the experiment runner)" if n.get("runner") else "")
                for side in ("publishers", "subscriptions"):
                    for e in n[side]:
                        t = topics.setdefault(e["topic"], {"type": e["type"], "publishers": [], "subscriptions": []})
                        qos = e["qos"] + (f" ({e['profile']})" if e["profile"] else "")
                        t[side].append(f"{who}: {qos}")
            rows = [[[literal(name)], [literal(t["type"])], "; ".join(t["publishers"]) or "-",
                     "; ".join(t["subscriptions"]) or "-"] for name, t in sorted(topics.items())]
            return [table(["topic", "type", "published by (QoS)", "read by (QoS)"], rows, [14, 22, 28, 36])]

    class Services(Directive):
        def run(self):
            rows = [[[literal(s["service"])], [literal(s["type"])], n["name"]]
                    for n in declarations()["nodes"] for s in n["services"]]
            return [table(["service", "type", "served by"], rows)]

    class LiveParameters(Directive):
        """The parameters a node honours at run time (`ros2 param set`); every other one is read-only."""

        def run(self):
            rows = [[n["name"], [literal(p["name"])], p["description"]] for n in declarations()["nodes"]
                    if not n.get("runner") for p in n["parameters"] if not p["read_only"] and not p["rclpy"]]
            return [table(["node", "parameter", "what a change does"], rows, [10, 20, 70])]

    class LaunchArguments(Directive):
        required_arguments = 1

        def run(self):
            spec = declarations()["launch"][self.arguments[0]]
            rows = [[[literal(a["name"])], [literal(a["default"] if a["default"] is not None else "(required)")],
                     a["description"] + (f" (choices: {', '.join(a['choices'])})" if a["choices"] else "")]
                    for a in spec["arguments"]]
            return [table(["argument", "default", "description"], rows, [16, 30, 54])]

    class NodeSummary(Directive):
        """One line per node: package, executable, module and the first line of its docstring."""

        def run(self):
            rows = [[n["name"], [literal(f"ros2 run {n['package']} {n['name']}")], [literal(n["module"])],
                     n["summary"]] for n in declarations()["nodes"] if not n.get("runner")]
            return [table(["node", "start it alone", "module", "what it is"], rows, [10, 28, 28, 34])]

    class Messages(Directive):
        """Every interface file of intuphys_msgs, as the package defines it."""

        def run(self):
            out = []
            package = SRC / "intuphys_msgs"
            for path in sorted(package.glob("*/*.msg")) + sorted(package.glob("*/*.srv")):
                self.state.document.settings.record_dependencies.add(str(path))
                out.append(nodes.rubric(text=f"intuphys_msgs/{path.parent.name}/{path.stem}"))
                block = nodes.literal_block(text=path.read_text().rstrip())
                block["language"] = "text"
                out.append(block)
            return out

    for name, cls in (("ros-messages", Messages), ("ros-parameters", Parameters), ("ros-topics", Topics),
                      ("ros-services", Services), ("ros-live-parameters", LiveParameters),
                      ("ros-launch-arguments", LaunchArguments), ("ros-nodes", NodeSummary)):
        app.add_directive(name, cls)
    return {"version": "1", "parallel_read_safe": True}


if __name__ == "__main__":
    dump(sys.argv[1])
