"""The launch files and the documented commands under the real ROS 2 Jazzy tools (ros2cli 0.32.2,
launch 3.4.3, launch_ros 0.26.6), when a build of them is given (tests/realcli/realtools.py says how).

- The shim is checked against the real launch: for every argument set, tests/launchshim must start
  the same processes with the same command lines and parameter files as the real launch, and refuse
  exactly what it refuses. The shim once accepted a nested list that Jazzy's launch refuses at load
  time, and every launch test passed while `ros2 launch` failed; this test fails on such a gap.
- The documented ROS entry points run to their end: `ros2 launch` with no arguments, with envs:=2, with
  preset:=paper, with role:=learner / role:=simulators on one host (either started first), with a
  quoted value; every documented `ros2 run` (README.md and docs/, tests/doccommands.py); and the
  documented queries of a running graph (DOCUMENTED: `ros2 topic echo`, `ros2 param describe`, ...).
  tests/realcli/test_documented_commands.py checks, without the real tools, that the documentation
  gives no `ros2` command these tests do not run.
"""
import json
import pathlib
import sys
import time

import pytest
import yaml

import doccommands
import launchshim
from realtools import ROOT, Started, needs_real_ros2, run

pytestmark = [needs_real_ros2, pytest.mark.real_ros2]
AGENT_LAUNCH = ROOT / "ros_ws" / "src" / "intuphys_agent" / "launch" / "intuphys.launch.py"
SIM_LAUNCH = ROOT / "ros_ws" / "src" / "intuphys_sim" / "launch" / "simulator.launch.py"
DUMP = pathlib.Path(__file__).with_name("dump_process.py")
LAUNCH = {AGENT_LAUNCH: ("intuphys_agent", "intuphys.launch.py"), SIM_LAUNCH: ("intuphys_sim", "simulator.launch.py")}

ARGUMENT_SETS = [
    (AGENT_LAUNCH, ()), (AGENT_LAUNCH, ("scene:=six_objects", "actions:=75")), (AGENT_LAUNCH, ("envs:=2",)),
    (AGENT_LAUNCH, ("preset:=paper",)), (AGENT_LAUNCH, ("preset:=rollouts", "seed:=3", "mode:=non_stationary")),
    (AGENT_LAUNCH, ("preset:=transfer",)), (AGENT_LAUNCH, ("foxglove:=true", "record:=false", "envs:=3")),
    (AGENT_LAUNCH, ("respawn:=true", "checkpoint_dir:=ck")), (AGENT_LAUNCH, ("role:=learner",)),
    (AGENT_LAUNCH, ("role:=simulators", "envs:=2")), (AGENT_LAUNCH, ("role:='learner'", "actions:='75'")),
    (AGENT_LAUNCH, ("max_interactions:=500", "stop_at_full_coverage:=false")),
    (AGENT_LAUNCH, ("foxglove:=true",)), (AGENT_LAUNCH, ("role:=learner", "envs:=2")),
    (AGENT_LAUNCH, ("max_interactions:=75000", "stop_at_full_coverage:=false")),
    (SIM_LAUNCH, ()), (SIM_LAUNCH, ("scene:=six_objects", "mode:=non_stationary", "gui:=false")),
    # Refused by both (the shim must refuse exactly what the real launch refuses).
    (AGENT_LAUNCH, ("role:=observer",)), (AGENT_LAUNCH, ("envs:=0",)), (AGENT_LAUNCH, ("record:=yes",)),
    (AGENT_LAUNCH, ("foxglove:=maybe",)),
]

# The queries of a running graph the documentation gives, as the tests below run them (the documentation
# may leave options out, never add one): test_documented_commands.py holds every documented `ros2`
# command other than launch and run to this list.
DOCUMENTED = {
    "node list": ["ros2", "node", "list", "--no-daemon", "--spin-time", "3"],
    "echo status": ["ros2", "topic", "echo", "/agent_status", "--once", "--no-daemon", "--spin-time", "3"],
    "echo scene": ["ros2", "topic", "echo", "/scene_state", "--once", "--no-daemon", "--spin-time", "3",
                   "--field", "scene"],
    "describe": ["ros2", "param", "describe", "/actor", "dqn.lr", "--no-daemon"],
    "get": ["ros2", "param", "get", "/actor", "action_set", "--no-daemon"],
    "set": ["ros2", "param", "set", "/simulator", "max_force", "10", "--no-daemon"],
    "interface show": ["ros2", "interface", "show", "intuphys_msgs/msg/AgentStatus"],
    "interface package": ["ros2", "interface", "package", "intuphys_msgs"],
    "pkg prefix": ["ros2", "pkg", "prefix", "intuphys_agent"],
}


def normalized(argv: list[str], params: list[str]) -> tuple:
    """(node name, command line without the parameter file paths, each parameter file's YAML in order)."""
    name = next(a.split(":=", 1)[1] for a in argv if a.startswith("__node:="))
    ns = next((a.split(":=", 1)[1] for a in argv if a.startswith("__ns:=")), "")
    files = {i + 1 for i, a in enumerate(argv) if a == "--params-file"}
    return (f"{ns}/{name}", tuple(a for i, a in enumerate(argv) if i not in files),
            tuple(yaml.safe_load(p) for p in params))


def shim_processes(path, args):
    try:
        launch = launchshim.evaluate(path, list(args))
    except Exception as err:  # noqa: BLE001 - which error is the real launch's to word
        return None, err
    return sorted(normalized(p.cmd, [pathlib.Path(f).read_text() for f in p.params_files])
                  for p in launch.processes), None


def real_processes(path, args, tmp_path):
    """What the real `ros2 launch` starts, each process replaced by dump_process.py: (sorted normalized
    processes, None) or (None, its output) when it refuses the arguments."""
    dump = tmp_path / "dump"
    dump.mkdir()
    pkg, file = LAUNCH[path]
    launch = Started(["ros2", "launch", "--launch-prefix", f"{sys.executable} {DUMP}", pkg, file, *args],
                     tmp_path / "launch.log", cwd=tmp_path, env_extra={"INTUPHYS_DUMP_DIR": dump})
    # Every process is up once the dumps stop coming (each one waits for SIGINT after its dump).
    t0, count, stable = time.monotonic(), -1, time.monotonic()
    while time.monotonic() - t0 < 60 and launch.popen.poll() is None:
        n = len(list(dump.glob("*.json")))
        if n != count:
            count, stable = n, time.monotonic()
        elif n and time.monotonic() - stable > 3.0:
            break
        time.sleep(0.2)
    failed = launch.popen.poll() not in (None, 0)
    launch.stop()
    if failed:
        return None, launch.output()
    records = [json.loads(f.read_text()) for f in sorted(dump.glob("*.json"))]
    assert records, launch.output()
    return sorted(normalized(r["argv"], [r["params"][f] for f in r["argv"][1:] if f in r["params"]])
                  for r in records), None


@pytest.mark.parametrize("path, args", ARGUMENT_SETS, ids=[f"{p.name} {' '.join(a)}" for p, a in ARGUMENT_SETS])
def test_the_shim_starts_what_the_real_launch_starts_and_refuses_what_it_refuses(tmp_path, monkeypatch, path, args):
    monkeypatch.chdir(tmp_path)  # checkpoint_dir:=ck and the like are relative to where launch runs
    shim, shim_error = shim_processes(path, args)
    real, real_error = real_processes(path, args, tmp_path)
    if real is None or shim is None:
        assert (real is None) == (shim is None), (
            f"the real launch {'refused' if real is None else 'took'} {args} but the shim "
            f"{'refused' if shim is None else 'took'} it:\nreal: {real_error or real}\nshim: {shim_error!r}")
        # The same refusal: the real launch's message is the shim's, up to what each prints after it.
        assert str(shim_error).split(", expanded from")[0] in real_error, (shim_error, real_error[-2000:])
        return
    # The temporary parameter files' paths differ; their contents and every other argument must not.
    # A respawn or checkpoint_dir's id folder is made by each evaluation: compare its name only.
    def masked(procs):
        text = json.dumps(procs)
        import re
        return json.loads(re.sub(r'"[^"]*/(intuphys-ids-)[^"/]*/', r'"\1*/', text))
    assert masked(shim) == masked(real)


# -- the README's ROS entry points, run to their end -------------------------------------------
def launch_to_end(tmp_path, *args, timeout=240):
    out = Started(["ros2", "launch", "intuphys_agent", "intuphys.launch.py", *args], tmp_path / "launch.log",
                  cwd=tmp_path)
    code = out.wait(timeout)
    return code, out.output()


def recordings(tmp_path):
    return sorted((tmp_path / "runs").glob("recording-*"))


@pytest.mark.slow
def test_ros2_launch_with_no_arguments_stops_by_itself_at_full_coverage(tmp_path):
    """The default launch, and `ros2 topic echo /agent_status` on it while it runs."""
    from intuphys_agent.recording import topic_counts

    launch = Started(["ros2", "launch", "intuphys_agent", "intuphys.launch.py"], tmp_path / "launch.log",
                     cwd=tmp_path)
    status = retried(DOCUMENTED["echo status"], lambda r: "action_coverage:" in r.stdout, tries=30)
    code = launch.wait(240)
    out = launch.output()
    assert "action_coverage:" in status.stdout and "interactions:" in status.stdout, status.stdout + status.stderr
    assert code == 0, out[-4000:]
    assert "done: full coverage" in out and "[actor-4]: process has finished cleanly" in out
    (bag,) = recordings(tmp_path)
    counts = topic_counts(bag)
    assert counts["/transition"] == counts["/force_command"] >= 162  # at least K = 3 * 2 * 27


@pytest.mark.slow
def test_ros2_launch_with_two_environments(tmp_path):
    code, out = launch_to_end(tmp_path, "envs:=2")
    assert code == 0 and "done: full coverage" in out, out[-4000:]
    assert "[simulator-1]" in out and "[simulator-2]" in out


@pytest.mark.slow
def test_ros2_launch_with_the_paper_preset_and_a_quoted_value(tmp_path):
    code, out = launch_to_end(tmp_path, "preset:=paper", "actions:='75'", "max_interactions:=40")
    assert code == 0 and "done: the interaction cap (40 interactions" in out, out[-4000:]
    assert "75 actions" in out


@pytest.mark.slow
@pytest.mark.parametrize("first", ["learner", "simulators"])
def test_learner_and_simulators_as_two_launches_either_first(tmp_path, first):
    """role:=learner and role:=simulators envs:=2, one started 8 s before the other: each waits, says
    in its log what for, and the learner's launch ends by itself at full coverage."""
    second = "simulators" if first == "learner" else "learner"
    started = {}
    for role in (first, second):
        started[role] = Started(["ros2", "launch", "intuphys_agent", "intuphys.launch.py", f"role:={role}", "envs:=2"],
                                tmp_path / f"{role}.log", cwd=tmp_path)
        if role == first:
            time.sleep(8)
    try:
        assert started["learner"].wait(240) == 0, started["learner"].output()[-4000:]
    finally:
        sims = started["simulators"].stop()
    learner = started["learner"].output()
    assert "done: full coverage" in learner
    assert sims == 0, started["simulators"].output()[-3000:]
    waiting = learner if first == "learner" else started["simulators"].output()
    assert "waiting for" in waiting


# -- ros2 run, topic, param, interface -----------------------------------------------------------
def retried(cmd, ok, tries=6):
    """A one-shot CLI query from a fresh process may miss a node for a moment (discovery): ask again."""
    for _ in range(tries):
        result = run(cmd, timeout=60)
        if ok(result):
            break
        time.sleep(1)
    return result



@pytest.mark.slow
def test_ros2_run_a_node_and_inspect_it_with_the_cli(tmp_path):
    sim = Started(["ros2", "run", "intuphys_sim", "simulator", "--ros-args", "-p", "scene:=six_objects"],
                  tmp_path / "sim.log", cwd=tmp_path)
    actor = Started(["ros2", "run", "intuphys_agent", "actor", "--ros-args", "-p", "action_set:=75"],
                    tmp_path / "actor.log", cwd=tmp_path)
    try:
        sim.wait_for("waiting for interaction 0", 60)
        echo = retried(DOCUMENTED["echo scene"], lambda r: "six_objects" in r.stdout)
        assert "six_objects" in echo.stdout, echo.stdout + echo.stderr
        nodes = retried(DOCUMENTED["node list"], lambda r: "/simulator" in r.stdout and "/actor" in r.stdout)
        assert "/simulator" in nodes.stdout and "/actor" in nodes.stdout, nodes.stdout + nodes.stderr
        described = retried(DOCUMENTED["describe"], lambda r: r.returncode == 0)
        assert described.returncode == 0 and "Read only: true" in described.stdout, described.stdout + described.stderr
        assert "Additional constraints: a finite number > 0" in described.stdout, described.stdout
        got = retried(DOCUMENTED["get"], lambda r: r.returncode == 0)
        assert "String value is: 75" in got.stdout, got.stdout + got.stderr
        refused = retried(DOCUMENTED["set"], lambda r: "Node not found" not in r.stderr)
        assert "Setting parameter failed" in refused.stdout + refused.stderr
    finally:
        assert actor.stop() == 0 and sim.stop() == 0, actor.output()[-2000:] + sim.output()[-2000:]


def test_ros2_interface_show_documents_every_field_with_units():
    shown = run(DOCUMENTED["interface show"])
    assert shown.returncode == 0 and "float64 action_coverage" in shown.stdout, shown.stdout + shown.stderr
    listed = run(DOCUMENTED["interface package"])
    assert {"intuphys_msgs/msg/SceneState", "intuphys_msgs/msg/Transition"} <= set(listed.stdout.split())
    prefix = run(DOCUMENTED["pkg prefix"])
    assert prefix.returncode == 0 and (pathlib.Path(prefix.stdout.strip()) / "share" / "intuphys_agent" / "config"
                                       / "intuphys.rviz").is_file(), prefix.stdout + prefix.stderr


def node_of(tokens: list[str]) -> str:
    """The full name of the node a `ros2 run` command starts: its executable, in the namespace it remaps to."""
    ns = next((t.split(":=", 1)[1] for t in tokens if t.startswith("__ns:=")), "")
    return f"{ns.rstrip('/')}/{tokens[3]}"


@pytest.mark.slow
@pytest.mark.parametrize("tokens", doccommands.runs(), ids=[" ".join(t[2:]) for t in doccommands.runs()])
def test_every_documented_ros2_run_starts_its_node_and_stops_on_ctrl_c(tmp_path, tokens):
    """Each `ros2 run` the README and the docs give, as written: the node comes up (the CLI's node list shows
    it under its name and namespace) and ends cleanly on Ctrl-C."""
    started = Started(tokens, tmp_path / "run.log", cwd=tmp_path)
    try:
        listed = retried(DOCUMENTED["node list"], lambda r: node_of(tokens) in r.stdout.split(), tries=20)
        assert node_of(tokens) in listed.stdout.split(), listed.stdout + started.output()[-3000:]
    finally:
        code = started.stop()
    assert code == 0, started.output()[-3000:]
