"""The launch files as `ros2 launch` runs them, and the YAML rule on every documented value.

`launch` and `launch_ros` cannot be installed here, so tests/launchshim stands in for them
(it mirrors launch 3.4.3 / launch_ros 0.26.6: launch arguments, substitutions, and the
exact command line and parameter files launch_ros builds for each node). The graph is
then started from those command lines as real processes.
"""
import ast
import functools
import os
import pathlib
import re
import tempfile
import time

import pytest
import yaml

rclpy = pytest.importorskip("rclpy")

import doccommands  # noqa: E402
import launchshim  # noqa: E402
from launch.actions import EmitEvent  # noqa: E402
from launch.conditions import InvalidConditionExpressionError  # noqa: E402
from launch.event_handlers import OnProcessExit  # noqa: E402
from launch.events import Shutdown  # noqa: E402
from launch.substitutions import LaunchConfiguration  # noqa: E402
from launch_ros.actions import Node  # noqa: E402
from launch_ros.parameter_descriptions import ParameterValue  # noqa: E402
from rosutil import ROOT, Launched  # noqa: E402

AGENT_LAUNCH = ROOT / "ros_ws" / "src" / "intuphys_agent" / "launch" / "intuphys.launch.py"
SIM_LAUNCH = ROOT / "ros_ws" / "src" / "intuphys_sim" / "launch" / "simulator.launch.py"
LAUNCH_FILES = {("intuphys_agent", "intuphys.launch.py"): AGENT_LAUNCH,
                ("intuphys_sim", "simulator.launch.py"): SIM_LAUNCH}
README = ROOT / "README.md"
NODES = ["simulator", "predictor", "motivator", "actor", "recorder"]


@pytest.fixture(autouse=True)
def in_tmp(tmp_path, monkeypatch):
    """Run where the recorder's default output may land, with launch_ros's temporary
    parameter files (NamedTemporaryFile) in the same folder."""
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))


def node_classes():
    from intuphys_agent.nodes.actor import ActorNode
    from intuphys_agent.nodes.foxglove import FoxgloveNode
    from intuphys_agent.nodes.motivator import MotivatorNode
    from intuphys_agent.nodes.predictor import PredictorNode
    from intuphys_agent.nodes.recorder import RecorderNode
    from intuphys_sim.nodes.simulator import SimulatorNode

    return {"simulator": SimulatorNode, "predictor": PredictorNode, "motivator": MotivatorNode,
            "actor": ActorNode, "recorder": RecorderNode, "foxglove": FoxgloveNode}


def launched_params(process) -> dict:
    """The parameters the launch gives the node, merged over its files in order as rcl does
    (a section applies if keyed by /** or by the node's name)."""
    merged = {}
    for f in process.params_files:
        for key, section in (yaml.safe_load(pathlib.Path(f).read_text()) or {}).items():
            if key in ("/**", process.node_name, f"/**/{process.node_name.rsplit('/', 1)[-1]}") or (
                    key == process.node_name.lstrip("/") and process.node_name.count("/") == 1):
                merged.update(section["ros__parameters"])
    return merged


def own_params(process) -> dict:
    """Only what the launch file itself sets (its parameter dicts), not the shipped params file."""
    merged = {}
    for f in process.params_files:
        if pathlib.Path(f).name.startswith("launch_params_"):
            (section,) = yaml.safe_load(pathlib.Path(f).read_text()).values()  # /** or the node's full name
            merged.update(section["ros__parameters"])
    return merged


def ros_args(process) -> list:
    return process.cmd[process.cmd.index("--ros-args"):]


def construct(name, args):
    """The node class built in this process with `args` as its command line; destroyed by the caller."""
    rclpy.init(args=args)
    try:
        return node_classes()[name]()
    except BaseException:
        rclpy.shutdown()
        raise


def destroy(node):
    node.destroy_node()
    rclpy.shutdown()


@functools.lru_cache(maxsize=None)
def declared(name) -> dict:
    """{parameter: default} as the node declares it (its type is the default's type)."""
    cwd = os.getcwd()
    with tempfile.TemporaryDirectory() as tmp:
        os.chdir(tmp)  # the recorder creates its default output here
        try:
            node = construct(name, ["--ros-args"])
            try:
                return {n: node.get_parameter(n).value for n in node._parameters}
            finally:
                destroy(node)
        finally:
            os.chdir(cwd)


# -- the documented examples ----------------------------------------------------------------
def docs() -> dict:
    """README.md, the documentation pages (doccommands.pages) and each launch file's docstring."""
    out = {str(p.relative_to(ROOT)): p.read_text() for p in doccommands.pages()}
    for path in LAUNCH_FILES.values():
        out[path.name] = ast.get_docstring(ast.parse(path.read_text()))
    return out


LAUNCH_CMD = re.compile(r"ros2 launch (\w+) (\S+\.launch\.py)((?: [\w.]+:=[^\s`]+)*)")
RUN_CMD = re.compile(r"ros2 run (\w+) (\w+) --ros-args((?: -p [\w.]+:=[^\s`]+)+)")
ASSIGNMENT = re.compile(r"([\w.]+):=([^\s`)]+)")
# `:=` mentions in the README outside a full command: which nodes they are about.
MENTIONS = {
    ("use_sim_time", "true"): NODES,  # "Every node accepts use_sim_time:=true"
    ("gui", "true"): ["simulator"],
    ("initial_checkpoint", "pred.pt"): ["predictor"],
    ("max_force", "10"): ["simulator", "actor"],  # "max_force:=10 is 10.0"
    ("publish_clock", "false"): ["simulator"],
    ("append", "true"): ["recorder"],
}
PLACEHOLDERS = {("name", "value")}  # "`-p name:=value`": the form, not an example
REMAPS = {("__ns", "/env0")}  # `-r` rules, not parameters


def launch_examples():
    """(launch file, [name:=value, ...]) of every documented `ros2 launch`, once each."""
    seen = []
    for text in docs().values():
        for pkg, file, args in LAUNCH_CMD.findall(text):
            example = (LAUNCH_FILES[(pkg, file)], tuple(args.split()))
            if example not in seen:
                seen.append(example)
    return seen


def run_examples():
    """(node, (name:=value, ...)) of every documented `ros2 run ... --ros-args -p`."""
    return [(exe, tuple(args.split()[1::2])) for text in docs().values() for _, exe, args in RUN_CMD.findall(text)]


def test_every_documented_assignment_is_one_of_the_tested_examples():
    covered = {a for _, args in launch_examples() for a in args} | {a for _, args in run_examples() for a in args}
    covered |= {f"{k}:={v}" for k, v in MENTIONS} | {f"{k}:={v}" for k, v in REMAPS | PLACEHOLDERS}
    found = {f"{k}:={v}" for text in docs().values() for k, v in ASSIGNMENT.findall(text)}
    assert found - covered == set(), "a documented name:=value that no test runs"
    assert len(launch_examples()) >= 4 and len(run_examples()) >= 3


def argument_of(value):
    """The launch argument a (normalized, not yet evaluated) parameter value comes from."""
    if isinstance(value, ParameterValue):
        value = value.value
    if isinstance(value, (list, tuple)) and len(value) == 1 and isinstance(value[0], LaunchConfiguration):
        return "".join(s.text for s in value[0].variable_name)
    return None


def argument_targets(path) -> dict:
    """{launch argument: [(node, parameter), ...]} as the launch file wires them."""
    out = {}
    # The Nodes as launch executes them: an OpaqueFunction's (the simulators) included.
    for entity in (p.action for p in launchshim.evaluate(path).processes):
        if isinstance(entity, Node):
            for params in entity.parameters:
                if isinstance(params, dict):
                    for key, value in params.items():
                        if (arg := argument_of(value)) is not None:
                            out.setdefault(arg, []).append((entity.node_executable, "".join(s.text for s in key)))
    return out


def defaults(path) -> dict:
    return {a.name: "".join(s.text for s in a.default_value) for a in launchshim.load(path).get_launch_arguments()
            if all(hasattr(s, "text") for s in a.default_value)}


def yaml_rule_cases():
    """(id, node, [(parameter, text), ...]): one node construction per case."""
    cases = []
    for path in LAUNCH_FILES.values():
        targets = argument_targets(path)
        sets = [("defaults", defaults(path))] + [
            (" ".join(args), launchshim.parse_launch_arguments(args)) for p, args in launch_examples() if p == path]
        for label, values in sets:
            by_node = {}
            for arg, text in values.items():
                for node, param in targets.get(arg, []):
                    by_node.setdefault(node, []).append((param, text))
            cases += [(f"{path.name} {label}: {node}", node, assigns) for node, assigns in by_node.items()]
    for node, args in run_examples():
        cases.append((f"ros2 run {node} " + " ".join(args), node, [tuple(a.split(":=", 1)) for a in args]))
    for (param, text), nodes in MENTIONS.items():
        cases += [(f"{param}:={text}: {node}", node, [(param, text)]) for node in nodes]
    return cases


def intended(text: str, default):
    """What a node should read back for `name:=text` given its declared default: YAML's
    value, read as the declared type (an int for a string parameter is that text, an int
    for a float parameter that float)."""
    value = yaml.safe_load(text)
    if isinstance(default, bool):
        return value
    if isinstance(default, str):
        return value if isinstance(value, str) else text
    if isinstance(default, float):
        return float(text)
    return value


# pybullet's GUI needs a display, and the predictor refuses an initial_checkpoint that does not exist
# (tests/agent/test_node_params.py): these are checked on the declaration, not the running node.
SIDE_EFFECTS = {("simulator", "gui", "true"), ("predictor", "initial_checkpoint", "pred.pt")}


@pytest.mark.parametrize("label, node, assigns", yaml_rule_cases(), ids=[c[0] for c in yaml_rule_cases()])
def test_every_documented_value_is_accepted_under_the_yaml_rule(label, node, assigns):
    """`ros2 run ... -p name:=value` types the value by YAML, and so would a launch file that
    forgot ParameterValue: the node itself must take `action_set:=75` as '75' and an int
    for a float parameter as that float."""
    # rcl reads `-p name:=value` with the same YAML rule launch_ros applies to a substituted
    # value; an empty value is written '' as launch_ros does (an empty `-p a:=` does not parse).
    args = ["--ros-args"] + [x for p, t in assigns for x in ("-p", f"{p}:={t or chr(39) * 2}")]
    expect = {p: intended(t or "''", declared(node)[p]) for p, t in assigns}
    if any((node, p, t) in SIDE_EFFECTS for p, t in assigns):
        from rclpy.node import Node as RclpyNode

        rclpy.init(args=args)
        try:
            probe = RclpyNode(node)
            for p in expect:
                probe.declare_parameter(p, declared(node)[p])
            got = {p: probe.get_parameter(p).value for p in expect}
            probe.destroy_node()
        finally:
            rclpy.shutdown()
    else:
        n = construct(node, args)
        try:
            got = {p: n.get_parameter(p).value for p in expect}
        finally:
            destroy(n)
    assert got == expect and all(type(got[p]) is type(expect[p]) for p in expect), label


# -- the launch description ------------------------------------------------------------------
EXAMPLE_SETS = [(path, ()) for path in LAUNCH_FILES.values()] + launch_examples()


@pytest.mark.parametrize("path, args", EXAMPLE_SETS, ids=[f"{p.name} {' '.join(a)}" for p, a in EXAMPLE_SETS])
def test_launched_parameters_have_the_declared_types(path, args):
    launch = launchshim.evaluate(path, args)
    assert launch.processes
    for process in launch.processes:
        for key, value in own_params(process).items():
            if key in declared(process.executable):
                want = type(declared(process.executable)[key])
                assert type(value) is want, (process.executable, key, value, want)


@pytest.mark.parametrize("path, args", EXAMPLE_SETS, ids=[f"{p.name} {' '.join(a)}" for p, a in EXAMPLE_SETS])
def test_each_node_starts_from_its_launch_command_line(path, args):
    """rcl reads the very files and arguments launch_ros would pass."""
    launch = launchshim.evaluate(path, args)
    for process in launch.processes:
        n = construct(process.executable, ros_args(process))
        try:
            assert n.get_fully_qualified_name() == process.node_name
            for key, value in own_params(process).items():
                if n.has_parameter(key):
                    assert n.get_parameter(key).value == value, (process.executable, key)
        finally:
            destroy(n)


@pytest.mark.parametrize("name", NODES)
def test_the_launch_gives_each_node_only_parameters_it_declares(name):
    from intuphys_sim.plumbing.node_utils import warn_unknown_parameters

    process = launchshim.evaluate(AGENT_LAUNCH).process(name)
    n = construct(name, ros_args(process))
    try:
        assert warn_unknown_parameters(n) == []
    finally:
        destroy(n)


@pytest.mark.parametrize("preset", ["paper", "rollouts", "transfer"])
def test_a_preset_argument_reaches_the_nodes_with_the_cores_values(preset):
    """preset:=X gives each learner the file config/presets/X.yaml: the values rcl reads from the
    command line are core/presets.py's, field by field (the expectation does not come from the file,
    so a missing, stale or mis-keyed preset file fails here), and every field reaches some node."""
    from intuphys_agent.core.presets import PRESETS, preset_overrides

    assert set(PRESETS) == {"paper", "rollouts", "transfer"}  # a new preset joins the parametrization
    want = {k: (list(v) if isinstance(v, tuple) else v) for k, v in preset_overrides(preset, graph=True).items()}
    launch = launchshim.evaluate(AGENT_LAUNCH, [f"preset:={preset}"])
    reached = set()
    for name in ("predictor", "motivator", "actor"):
        process = launch.process(name)
        assert any(pathlib.Path(f).name == f"{preset}.yaml" for f in process.params_files), name
        n = construct(name, ros_args(process))
        try:
            got = {k: n.get_parameter(k).value for k in want if n.has_parameter(k)}
        finally:
            destroy(n)
        assert got == {k: want[k] for k in got}, name
        reached |= set(got)
    assert reached == set(want)


def test_string_arguments_reach_the_nodes_as_strings():
    launch = launchshim.evaluate(AGENT_LAUNCH, ["actions:=75", "scene:=six_objects", "seed:=3", "mode:=stationary"])
    actor = own_params(launch.process("actor"))
    assert actor["action_set"] == "75" and actor["seed"] == 3 and actor["exit_when_done"] is True
    assert own_params(launch.process("simulator")) == {"scene": "six_objects", "mode": "stationary",
                                                       "transition_readers": 3}
    assert "seed" not in own_params(launch.process("motivator"))
    sim = launchshim.evaluate(SIM_LAUNCH, ["scene:=six_objects", "gui:=false"])
    assert own_params(sim.process("simulator")) == {"scene": "six_objects", "mode": "stationary", "gui": False}


def test_a_second_launch_in_the_same_folder_gets_its_own_recording(tmp_path):
    """The recorder refuses an output folder that exists: with the default `output` ('')
    each recorder names a new runs/recording-<date>-<time> itself."""
    from intuphys_agent.nodes.recorder import PARAMETERS

    outputs = [launched_params(launchshim.evaluate(AGENT_LAUNCH).process("recorder"))["output"] for _ in range(2)]
    assert outputs == ["", ""]
    assert PARAMETERS["output"].default == "" and "recording-<date>-<time>" in PARAMETERS["output"].description
    assert not (tmp_path / "intuphys_recording").exists()


@pytest.mark.parametrize("returncode, shuts_down", [(0, True), (1, True), (-9, False), (-11, False)])
def test_the_launch_shuts_down_when_the_actor_exits_but_not_when_it_is_killed(returncode, shuts_down):
    """Done (0), an error or a clean stop: the run is over. SIGKILLed: the others go on, so that an
    actor restarted by hand (`ros2 run`) continues the run, and the launch says how."""
    from launch.actions import LogInfo

    launch = launchshim.evaluate(AGENT_LAUNCH)
    actor = launch.process("actor")
    (handler,) = [h for h in launch.event_handlers if isinstance(h, OnProcessExit)]
    assert handler.target_action is actor.action
    event = type("ProcessExited", (), {"returncode": returncode})()
    (action,) = handler.on_exit(event, launch.context)
    if shuts_down:
        assert isinstance(action, EmitEvent) and isinstance(action.event, Shutdown)
    else:
        assert isinstance(action, LogInfo) and "ros2 run intuphys_agent actor" in action.msg[0].text
    assert own_params(actor)["exit_when_done"] is True


def test_respawn_argument_restarts_every_node_but_the_actor():
    assert all(not p.respawn for p in launchshim.evaluate(AGENT_LAUNCH).processes)
    launch = launchshim.evaluate(AGENT_LAUNCH, ["respawn:=true"])
    assert {p.executable: p.respawn for p in launch.processes} == {n: n != "actor" for n in NODES}
    assert {p.respawn_delay for p in launch.processes if p.respawn} == {1.0}
    assert launchshim.evaluate(SIM_LAUNCH, ["respawn:=true"]).process("simulator").respawn is True


@pytest.mark.parametrize("args, folder", [
    ([], None), (["respawn:=true"], "tmp"), (["respawn:=True", "envs:=2"], "tmp"),
    (["checkpoint_dir:=ck"], "ck"), (["checkpoint_dir:=ck", "respawn:=true", "envs:=2"], "ck")])
def test_a_respawned_or_resumed_simulator_gets_an_id_file_to_continue_the_ids(args, folder):
    """With respawn or a checkpoint_dir each simulator keeps its next interaction id in its own file
    (simulator parameter id_file): one respawned after a crash continues the ids instead of 0."""
    sims = [p for p in launchshim.evaluate(AGENT_LAUNCH, args).processes if p.executable == "simulator"]
    files = [own_params(p).get("id_file") for p in sims]
    if folder is None:
        assert files == [None]
        return
    names = ["simulator.id"] if len(sims) == 1 else ["env0_simulator.id", "env1_simulator.id"]
    assert [pathlib.Path(f).name for f in files] == names
    parents = {pathlib.Path(f).parent for f in files}
    assert len(parents) == 1
    (parent,) = parents
    if folder == "ck":
        assert parent == pathlib.Path("ck")
    else:  # a fresh folder of this launch
        assert parent.is_dir() and parent.name.startswith("intuphys-ids-") and not any(parent.iterdir())


@pytest.mark.parametrize("args, readers", [([], 3), (["record:=false"], 2), (["record:=True", "envs:=2"], 3),
                                           (["foxglove:=true"], 4)])
def test_each_simulator_waits_for_the_transition_readers_the_launch_starts(args, readers):
    """predictor, motivator and (with record, foxglove) the recorder, the foxglove node: a respawned
    simulator takes commands only once they have matched its new transition publisher (simulator
    parameter transition_readers)."""
    sims = [p for p in launchshim.evaluate(AGENT_LAUNCH, args).processes if p.executable == "simulator"]
    assert [own_params(p)["transition_readers"] for p in sims] == [readers] * len(sims)


@pytest.mark.parametrize("args, record", [([], 1), (["record:=false"], 0), (["record:=True", "envs:=2"], 1),
                                          (["foxglove:=true"], 2), (["record:=false", "foxglove:=True"], 1)])
def test_every_learner_holds_its_first_messages_for_the_readers_the_launch_starts(args, record):
    """prediction_loss: the motivator; intrinsic_reward: the actor; force_command: the simulator;
    agent_status: nobody but the recorder and the foxglove node, which read every topic when started
    (intuphys_sim.plumbing.readers: a late reader of a volatile topic misses the first messages; a gate counts
    readers, whichever they are, so every reader the launch starts is counted)."""
    launch = launchshim.evaluate(AGENT_LAUNCH, args)
    assert own_params(launch.process("predictor"))["loss_readers"] == 1 + record
    assert own_params(launch.process("motivator"))["reward_readers"] == 1 + record
    actor = own_params(launch.process("actor"))
    assert (actor["command_readers"], actor["status_readers"]) == (1 + record, record)


@pytest.mark.parametrize("argv, record", [([], 1), (["--no-record"], 0), (["--envs", "2"], 1), (["--foxglove"], 2),
                                          (["--no-record", "--foxglove"], 1)])
def test_the_experiment_counts_its_monitor_among_the_readers(tmp_path, argv, record):
    """The runner's monitor reads prediction_loss and agent_status (its losses.csv and progress): one
    more reader of each than the launch file's graph has; it reads no transition, so the simulator waits
    for the launch's count. The foxglove node reads every topic: left out of the count, it and the
    recorder opened agent_status before the monitor matched."""
    from intuphys_agent.experiment import node_params, parse_args

    params = {k.rsplit("/", 1)[-1]: v["ros__parameters"]
              for k, v in node_params(parse_args(argv), tmp_path, tmp_path / "rec").items() if k.startswith("/**/")}
    assert params["simulator"]["transition_readers"] == 2 + record
    assert params["predictor"]["loss_readers"] == 2 + record
    assert params["motivator"]["reward_readers"] == 1 + record
    assert (params["actor"]["command_readers"], params["actor"]["status_readers"]) == (1 + record, 1 + record)


def test_record_argument_is_a_launch_condition():
    assert "recorder" not in {p.executable for p in launchshim.evaluate(AGENT_LAUNCH, ["record:=false"]).processes}
    with pytest.raises(InvalidConditionExpressionError):
        launchshim.evaluate(AGENT_LAUNCH, ["record:=yes"])


def test_foxglove_argument_adds_the_foxglove_node_only_when_true():
    assert "foxglove" not in {p.executable for p in launchshim.evaluate(AGENT_LAUNCH).processes}
    launch = launchshim.evaluate(AGENT_LAUNCH, ["foxglove:=true"])
    assert {p.executable for p in launch.processes} == {*NODES, "foxglove"}
    fox = launch.process("foxglove")
    assert fox.node_name.lstrip("/") == "foxglove" and own_params(fox) == {"envs": 1}
    # It serves on the loopback interface unless the params file says otherwise.
    assert "host" not in launched_params(fox) and "port" not in launched_params(fox)
    with pytest.raises(InvalidConditionExpressionError):
        launchshim.evaluate(AGENT_LAUNCH, ["foxglove:=yes"])


# -- the graph, started from the launch's command lines ---------------------------------------
def run_graph(tmp_path, args, until, timeout=90.0):
    """Start the launch's processes, wait for an agent_status that satisfies `until`, stop them."""
    from intuphys_msgs.msg import AgentStatus
    from intuphys_sim.plumbing.qos import STREAM

    launch = launchshim.evaluate(AGENT_LAUNCH, args)
    logs = tmp_path / "logs"
    logs.mkdir()
    graph = Launched(launch, logs, cwd=tmp_path)  # the recorder's default output lands in tmp_path
    rclpy.init()
    try:
        node = rclpy.create_node("launch_test")
        got = []
        node.create_subscription(AgentStatus, "agent_status", got.append, STREAM)
        deadline = time.monotonic() + timeout
        while not any(until(m) for m in got) and not graph.dead() and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.1)
        node.destroy_node()
    finally:
        rclpy.shutdown()
        dead = graph.dead()
        codes = graph.stop()
    detail = "\n".join(f"--- {n}\n{graph.log(n)[-3000:]}" for n in graph.procs)
    assert not dead, f"died before the first agent_status: {dead}\n{detail}"
    assert any(until(m) for m in got), f"no agent_status within {timeout} s\n{detail}"
    assert codes == {n: 0 for n in graph.procs}, f"not a clean stop on SIGINT: {codes}\n{detail}"
    return launch, got, graph


@pytest.mark.slow
def test_the_default_launch_runs_the_graph(tmp_path):
    launch, got, graph = run_graph(tmp_path, [], lambda m: m.interactions >= 1)
    assert {p.executable for p in launch.processes} == set(NODES)
    status = next(m for m in got if m.interactions >= 1)
    assert (status.num_objects, status.num_actions) == (3, 27)
    (bag,) = (tmp_path / "runs").iterdir()
    assert bag.name.startswith("recording-") and (bag / "metadata.yaml").is_file()


@pytest.mark.slow
def test_the_launch_arguments_reach_the_running_graph(tmp_path):
    launch, got, graph = run_graph(tmp_path, ["scene:=six_objects", "actions:=75", "seed:=3"],
                                   lambda m: m.interactions >= 1)
    status = next(m for m in got if m.interactions >= 1)
    assert (status.num_objects, status.num_actions) == (6, 75)
    assert "actor for 6 spheres, 75 actions" in graph.log("actor")
    assert launched_params(launch.process("actor"))["seed"] == 3


# -- roles for hosts, the stopping rule, values as users type them ----------------------------
LEARNER = {"predictor", "motivator", "actor", "recorder"}


@pytest.mark.parametrize("args, started", [
    ([], [*LEARNER, "simulator"]),
    (["role:=all"], [*LEARNER, "simulator"]),
    (["role:=learner"], LEARNER),
    (["role:=learner", "foxglove:=true", "envs:=2"], [*LEARNER, "foxglove"]),
    (["role:=learner", "record:=false"], LEARNER - {"recorder"}),
    (["role:=simulators"], ["simulator"]),
    (["role:=simulators", "envs:=3", "foxglove:=true"], ["simulator"] * 3),
    (["role:='learner'"], LEARNER),  # quoted as a YAML string
])
def test_a_role_starts_its_part_of_the_graph(args, started):
    launch = launchshim.evaluate(AGENT_LAUNCH, args)
    assert sorted(p.executable for p in launch.processes) == sorted(started)
    assert bool([h for h in launch.event_handlers if isinstance(h, OnProcessExit)]) == ("actor" in started)


def test_the_simulators_side_waits_for_the_readers_of_the_learners_side():
    """The same count as with role all: the predictor, the motivator and the recorder (record, the
    default, on both hosts), so the simulator takes no command before they all listen."""
    for args in (["role:=simulators"], ["role:=simulators", "envs:=2"]):
        sims = launchshim.evaluate(AGENT_LAUNCH, args).processes
        assert [own_params(p)["transition_readers"] for p in sims] == [3] * len(sims)
        assert [p.node_name for p in sims] == (["/simulator"] if len(sims) == 1 else ["/env0/simulator",
                                                                                         "/env1/simulator"])


@pytest.mark.parametrize("value", ["observer", "''", "'simulator'"])
def test_an_unknown_role_stops_the_launch_with_the_choices(value):
    with pytest.raises(RuntimeError, match="launch argument role: .* is not one of all, learner, simulators"):
        launchshim.evaluate(AGENT_LAUNCH, [f"role:={value}"])


@pytest.mark.parametrize("args, cap, stop", [([], 75000, True),
                                             (["max_interactions:=500", "stop_at_full_coverage:=false"], 500, False),
                                             (["stop_at_full_coverage:=False"], 75000, False)])
def test_the_stopping_rule_reaches_the_actor(args, cap, stop):
    process = launchshim.evaluate(AGENT_LAUNCH, args).process("actor")
    n = construct("actor", ros_args(process))
    try:
        got = n.get_parameter("max_interactions").value, n.get_parameter("stop_at_full_coverage").value
        assert got == (cap, stop)
    finally:
        destroy(n)


def test_every_entry_point_has_one_stopping_default():
    """ros2 launch, ros2 run actor, experiment and the no-ROS loop: full coverage, at most 75000."""
    from intuphys_agent.core.config import ExperimentConfig
    from intuphys_agent.experiment import parse_args

    want = (ExperimentConfig().max_interactions, ExperimentConfig().stop_at_full_coverage)
    assert want == (75000, True)
    launch_defaults = defaults(AGENT_LAUNCH)
    assert (int(launch_defaults["max_interactions"]), yaml.safe_load(launch_defaults["stop_at_full_coverage"])) == want
    assert (declared("actor")["max_interactions"], declared("actor")["stop_at_full_coverage"]) == want
    args = parse_args([])
    assert (args.max_interactions, not args.no_stop_at_full_coverage) == want
    shipped = yaml.safe_load((ROOT / "ros_ws/src/intuphys_agent/config/intuphys.yaml").read_text())
    assert not {"max_interactions", "stop_at_full_coverage"} & set(shipped["/**/actor"]["ros__parameters"])


@pytest.mark.parametrize("source", ["launch argument", "-p", "params file"])
@pytest.mark.parametrize("typed", ["'75'", '"75"'])
def test_a_quoted_string_is_taken_as_its_content_from_every_source(tmp_path, source, typed):
    """`actions:="'75'"` reached the actor as the five characters '75' with the quotes, and it
    stopped: a node must accept what a user types, wherever it comes from."""
    if source == "launch argument":
        args = ros_args(launchshim.evaluate(AGENT_LAUNCH, [f"actions:={typed}"]).process("actor"))
    elif source == "-p":
        # What rcl gets from `-p action_set:=<typed>` once the shell has taken its own quotes off
        # (bash: action_set:="'75'" gives the YAML 'quoted' text, which rcl reads as 75, a string).
        args = ["--ros-args", "-p", f"action_set:={yaml.safe_dump(typed).strip()}"]
    else:
        f = tmp_path / "p.yaml"
        f.write_text(yaml.safe_dump({"/**/actor": {"ros__parameters": {"action_set": typed}}}))
        args = ["--ros-args", "--params-file", str(f)]
    n = construct("actor", args)
    try:
        assert n.get_parameter("action_set").value == "75"
    finally:
        destroy(n)


@pytest.mark.parametrize("argv, started", [([], {"recorder", "simulator", "predictor", "motivator", "actor"}),
                                           (["--role", "learner"], LEARNER),
                                           (["--role", "learner", "--no-record"], LEARNER - {"recorder"}),
                                           (["--role", "simulators", "--envs", "2"], {"simulator"})])
def test_the_experiment_starts_the_nodes_of_its_role(tmp_path, monkeypatch, argv, started):
    from intuphys_agent import experiment

    spawned = []
    monkeypatch.setattr(experiment.Graph, "spawn", lambda self, name, cmd: spawned.append(name))
    args = experiment.parse_args(argv)
    experiment.Graph(tmp_path, tmp_path / "params.yaml", False, not args.no_record, args.envs, args.role)
    assert {n.rsplit("/", 1)[-1] for n in spawned} == started
    assert len([n for n in spawned if n.endswith("simulator")]) == (args.envs if "simulator" in started else 0)
    params = {k.rsplit("/", 1)[-1]: v["ros__parameters"]
              for k, v in experiment.node_params(args, tmp_path, tmp_path / "rec").items() if k.startswith("/**/")}
    # The predictor, the motivator and the recorder, on either host (no runner's monitor reads transition).
    assert params["simulator"]["transition_readers"] == 2 + (not args.no_record)
