"""Parameters of every node: the shipped params file and the experiment's are all declared;
bad values fail at start; the launch file names real executables and arguments."""
import ast
import pathlib
import sys

import pytest
import yaml

rclpy = pytest.importorskip("rclpy")

ROOT = pathlib.Path(__file__).resolve().parents[2]
SHARE_CONFIG = ROOT / "ros_ws" / "src" / "intuphys_agent" / "config" / "intuphys.yaml"
LAUNCH = ROOT / "ros_ws" / "src" / "intuphys_agent" / "launch" / "intuphys.launch.py"
SIM_CONFIG = ROOT / "ros_ws" / "src" / "intuphys_sim" / "config" / "simulator.yaml"
SIM_LAUNCH = ROOT / "ros_ws" / "src" / "intuphys_sim" / "launch" / "simulator.launch.py"


def node_classes():
    from intuphys_agent.nodes.actor import ActorNode
    from intuphys_agent.nodes.motivator import MotivatorNode
    from intuphys_agent.nodes.predictor import PredictorNode
    from intuphys_agent.nodes.recorder import RecorderNode
    from intuphys_sim.nodes.simulator import SimulatorNode

    return {"simulator": SimulatorNode, "predictor": PredictorNode, "motivator": MotivatorNode,
            "actor": ActorNode, "recorder": RecorderNode}


def start(cls, params_file=None, overrides=()):
    args = ["--ros-args"] + (["--params-file", str(params_file)] if params_file else [])
    for o in overrides:
        args += ["-p", o]
    rclpy.init(args=args)
    return cls()


def stop(node):
    node.destroy_node()
    rclpy.shutdown()


def every_key_declared(params_file, tmp_path):
    from intuphys_agent.nodes.parameters import read_sections
    from intuphys_sim.plumbing.node_utils import warn_unknown_parameters

    data = yaml.safe_load(pathlib.Path(params_file).read_text())
    # Every section is keyed /**/<node> (any namespace); a bare key would miss /env0/simulator.
    assert all(str(k).startswith("/") for k in data), f"{params_file}: a bare node key {list(data)}"
    data = read_sections(data)
    for name, cls in node_classes().items():
        if name not in data:
            continue
        section = data[name]
        if name == "recorder":
            section = {**section, "output": str(tmp_path / f"bag-{len(list(tmp_path.iterdir()))}")}
        f = tmp_path / f"{name}.yaml"
        f.write_text(yaml.safe_dump({f"/**/{name}": {"ros__parameters": section}}))
        node = start(cls, f)
        try:
            assert warn_unknown_parameters(node) == [], f"{params_file}: {name} does not declare them"
            for key, value in section.items():
                assert node.get_parameter(key).value == value, (name, key)
        finally:
            stop(node)


def test_the_shipped_params_file_holds_only_declared_parameters(tmp_path):
    every_key_declared(SHARE_CONFIG, tmp_path)


def test_the_simulators_params_file_holds_only_declared_parameters(tmp_path):
    every_key_declared(SIM_CONFIG, tmp_path)


@pytest.mark.parametrize("params_file", [SHARE_CONFIG, SIM_CONFIG], ids=["intuphys.yaml", "simulator.yaml"])
def test_the_shipped_params_files_show_the_declared_defaults(params_file, tmp_path):
    """The shipped files are the defaults written out for a user to copy and change: each value is the one the
    node declares, so a default is changed in the code alone (simulator.yaml's frame_id 'world' was not the
    default '', and under -r __ns:=/env0 it put every environment's markers in one frame)."""
    from intuphys_agent.nodes.parameters import read_sections

    for name, section in read_sections(yaml.safe_load(params_file.read_text())).items():
        node = start(node_classes()[name], overrides=[f"output:={tmp_path / 'bag'}"] if name == "recorder" else ())
        try:
            for key, value in section.items():
                assert node.get_parameter(key).value == value, (params_file.name, name, key)
        finally:
            stop(node)


def launch_defaults(path) -> dict:
    """{argument: default text} of a launch file's DeclareLaunchArgument calls with a literal default."""
    out = {}
    for call in ast.walk(ast.parse(path.read_text())):
        if isinstance(call, ast.Call) and getattr(call.func, "id", None) == "DeclareLaunchArgument":
            default = {k.arg: k.value for k in call.keywords}.get("default_value")
            if isinstance(default, ast.Constant):
                out[call.args[0].value] = default.value
    return out


def test_each_setting_has_one_default():
    """A setting met in several places (a node parameter, an experiment option, a launch argument, the core
    config) has one default: AgentConfig's, WorldConfig's, intuphys_sim.scenes.DEFAULT_SCENE. The simulator
    node and experiment read them; the launch files (plain launch, no package imports) are compared here."""
    from intuphys_agent.core.config import MODES, AgentConfig
    from intuphys_agent.experiment import parse_args
    from intuphys_sim.nodes.simulator import PARAMETERS as SIM
    from intuphys_sim.scenes import DEFAULT_SCENE
    from intuphys_sim.world import MODES as WORLD_MODES
    from intuphys_sim.world import WorldConfig

    agent, world = AgentConfig(), WorldConfig()
    # The actor's forces are the simulator's accepted ones: one max force, one set of modes, one scene.
    assert (agent.scene, agent.mode, agent.max_force, MODES) == (DEFAULT_SCENE, world.mode, world.max_force,
                                                                  WORLD_MODES)
    for name in ("mode", "max_force", "bounds", "gui", "reset_jitter", "reset_seed"):
        assert SIM[name].default == getattr(world, name), name
    assert SIM["scene"].default == DEFAULT_SCENE
    args = parse_args([])
    assert (args.scene, args.actions, args.mode, args.seed, args.reset_jitter) == (
        agent.scene, agent.action_set, agent.mode, agent.seed, world.reset_jitter)
    launch = launch_defaults(LAUNCH)
    assert {k: launch[k] for k in ("scene", "actions", "mode", "seed")} == {
        "scene": agent.scene, "actions": agent.action_set, "mode": agent.mode, "seed": str(agent.seed)}
    sim_launch = launch_defaults(SIM_LAUNCH)
    assert {k: sim_launch[k] for k in ("scene", "mode", "gui")} == {
        "scene": DEFAULT_SCENE, "mode": world.mode, "gui": str(world.gui).lower()}


def test_the_launch_files_copies_of_package_constants_are_the_packages():
    """The agent's launch file keeps its own MAX_ENVS and ROLES (it imports nothing of the packages at load):
    the same as intuphys_sim.plumbing.envs.MAX_ENVS and experiment's roles."""
    from intuphys_agent.experiment.supervisor import ROLES
    from intuphys_sim.plumbing.envs import MAX_ENVS

    consts = {t.id: ast.literal_eval(a.value) for a in ast.parse(LAUNCH.read_text()).body if isinstance(a, ast.Assign)
              for t in a.targets if isinstance(t, ast.Name) and t.id in ("MAX_ENVS", "ROLES")}
    assert consts["MAX_ENVS"] == MAX_ENVS and set(consts["ROLES"]) == set(ROLES)


def test_the_experiments_params_file_holds_only_declared_parameters(tmp_path):
    from intuphys_agent.experiment import node_params, parse_args

    params = node_params(parse_args(["--seed", "4", "--actions", "75"]), tmp_path, tmp_path / "rec")
    f = tmp_path / "params.yaml"
    f.write_text(yaml.safe_dump(params))
    every_key_declared(f, tmp_path)


def test_a_typo_in_a_params_file_is_reported(tmp_path):
    from intuphys_agent.nodes.motivator import MotivatorNode
    from intuphys_sim.plumbing.node_utils import warn_unknown_parameters

    node = start(MotivatorNode, overrides=["motivator.uper_bound:=fixed"])
    try:
        assert warn_unknown_parameters(node) == ["motivator.uper_bound"]
    finally:
        stop(node)


@pytest.mark.parametrize("override, why", [
    ("dqn.lr:=-1.0", "dqn.lr must be a finite number > 0"),
    ("dqn.lr:=fast", "dqn.lr: 'fast' \\(str\\) is not a number"),
    ("dqn.gamma:=1.5", "dqn.gamma must be a finite number in \\[0, 1\\]"),
    ("action_set:='12'", "action_set must be one of"),
    ("motivator.phi:=cube", "phi must be one of"),
])
def test_bad_values_fail_at_start_with_the_field_and_what_is_accepted(override, why):
    from intuphys_agent.nodes.actor import ActorNode
    from intuphys_agent.nodes.motivator import MotivatorNode

    cls = MotivatorNode if override.startswith("motivator") else ActorNode
    rclpy.init(args=["--ros-args", "-p", override])
    try:
        with pytest.raises(ValueError, match=why):
            cls()
    finally:
        rclpy.shutdown()


def test_parameters_have_descriptions():
    from intuphys_agent.nodes.actor import ActorNode

    node = start(ActorNode)
    try:
        for name in ("dqn.lr", "dqn.batch_size", "seed", "action_set", "checkpoint_dir", "reward_timeout"):
            desc = node.describe_parameter(name)
            assert len(desc.description) > 10, name
    finally:
        stop(node)


def test_launch_file_is_in_launch_ros_form_and_names_installed_executables():
    tree = ast.parse(LAUNCH.read_text())
    funcs = [n.name for n in tree.body if isinstance(n, ast.FunctionDef)]
    assert "generate_launch_description" in funcs
    nodes = [n for n in ast.walk(tree) if isinstance(n, ast.Call) and getattr(n.func, "id", "") == "Node"]
    execs = {(kw.value.value if isinstance(kw.value, ast.Constant) else None)
             for n in nodes for kw in n.keywords if kw.arg == "executable"}
    assert execs == {"simulator", "predictor", "motivator", "actor", "recorder", "foxglove"}
    for n in nodes:
        kws = {kw.arg: kw.value for kw in n.keywords}
        pkg, exe, name = kws["package"].value, kws["executable"].value, kws["name"].value
        assert name == exe, "node name equals the executable name"
        assert (ROOT / "ros_ws" / "install" / pkg / "lib" / pkg / exe).is_file()
    args = {n.args[0].value for n in ast.walk(tree) if isinstance(n, ast.Call)
            and getattr(n.func, "id", "") == "DeclareLaunchArgument"}
    assert {"scene", "actions", "mode", "seed", "params_file"} <= args


def test_parameters_that_cannot_change_at_run_time_are_read_only_and_others_are_checked():
    """`ros2 param set /simulator max_force 10` used to report success and change nothing."""
    from rclpy.parameter import Parameter

    from intuphys_agent.nodes.actor import ActorNode

    node = start(ActorNode)
    try:
        refused = node.set_parameters([Parameter("dqn.lr", value=0.5)])[0]
        assert not refused.successful and "read-only" in refused.reason
        assert node.config.dqn.lr == 1e-3
        live = node.set_parameters([Parameter("reward_timeout", value=3)])[0]  # an int, as YAML reads `3`
        assert live.successful and node.params["reward_timeout"] == 3.0
        bad = node.set_parameters([Parameter("reward_timeout", value=-1.0)])[0]
        assert not bad.successful and "reward_timeout out of range" in bad.reason  # rclpy checks the range
        assert node.params["reward_timeout"] == 3.0
    finally:
        stop(node)


def test_every_parameter_has_its_range_or_choices_in_its_descriptor():
    node = start(node_classes()["actor"])
    try:
        gamma = node.describe_parameter("dqn.gamma")
        assert gamma.read_only and gamma.floating_point_range[0].from_value == 0.0
        assert gamma.floating_point_range[0].to_value == 1.0
        assert node.describe_parameter("dqn.batch_size").integer_range[0].from_value == 1
        assert "'silu'" in node.describe_parameter("dqn.activation").additional_constraints
        assert "'75'" in node.describe_parameter("action_set").additional_constraints
        # Numbers and names: every one has a range or choices, or is free text on purpose.
        free = {"scene", "checkpoint_dir", "tensorboard_dir"}
        for name in node._parameters:
            d = node.describe_parameter(name)
            if name == "use_sim_time" or isinstance(node.get_parameter(name).value, bool) or name in free:
                continue
            assert d.integer_range or d.floating_point_range or d.additional_constraints, name
    finally:
        stop(node)


@pytest.mark.parametrize("override, name, value", [
    ("action_set:=75", "action_set", "75"),  # the README's example: YAML makes it an int
    ("max_force:=400", "max_force", 400.0),
    ("dqn.lr:=1", "dqn.lr", 1.0),
    ("seed:=3.0", "seed", 3),
])
def test_values_typed_as_yaml_reads_them_are_taken_as_meant(override, name, value):
    from intuphys_agent.nodes.actor import ActorNode

    node = start(ActorNode, overrides=[override])
    try:
        got = node.get_parameter(name).value
        assert got == value and type(got) is type(value)
    finally:
        stop(node)


def test_the_motivator_node_imports_no_torch():
    """Its checkpoint is JSON, and intuphys_agent.core imports its torch parts on first use: no
    2.5 s torch import at every motivator start. Broken by hand (core/__init__ eager again), this fails."""
    import subprocess

    from rosutil import source_env

    code = "import sys, intuphys_agent.nodes.motivator; assert 'torch' not in sys.modules, 'torch imported'"
    subprocess.run([sys.executable, "-c", code], check=True, env=source_env())


def test_the_motivator_resumes_from_json_and_from_an_earlier_torch_checkpoint(tmp_path):
    import json

    import torch

    from intuphys_agent.nodes.motivator import MotivatorNode

    ckpt = tmp_path / "ckpt"
    ckpt.mkdir()
    # what the node wrote before its checkpoint became JSON (torch.save of the same dict)
    torch.save({"motivator": {"running_max": 2.5, "second_max": 1.5, "outliers": 1}, "count": 40},
               ckpt / "motivator.pt")
    node = start(MotivatorNode, overrides=[f"checkpoint_dir:={ckpt}"])
    try:
        assert (node.motivator.running_max, node.motivator.second_max, node.motivator.outliers, node.count) == (
            2.5, 1.5, 1, 40)
        node.motivator.reward(3.25)  # a new running max: phi(loss) = loss by default
        node.count += 1
    finally:
        stop(node)  # destroy_node writes the last checkpoint
    state = json.loads((ckpt / "motivator.json").read_text())
    assert state["count"] == 41 and state["motivator"]["running_max"] == node.motivator.running_max
    node = start(MotivatorNode, overrides=[f"checkpoint_dir:={ckpt}"])  # the JSON file wins over the .pt
    try:
        assert node.count == 41 and node.motivator.running_max == state["motivator"]["running_max"] > 2.5
    finally:
        stop(node)
    (ckpt / "motivator.json").write_text("{not json")
    with pytest.raises(ValueError, match="motivator.json: not a motivator checkpoint"):
        start(MotivatorNode, overrides=[f"checkpoint_dir:={ckpt}"])
    rclpy.shutdown()


def test_a_bad_initial_checkpoint_fails_at_start_and_one_of_another_scene_is_said(tmp_path, capfd):
    """initial_checkpoint: a missing file (a typo) or one that is no predictor checkpoint stops the node
    at start with one line, instead of an untrained predictor without a word; a checkpoint of another
    scene is loaded, and the first scene_state of a scene it does not fit says so, once."""
    import numpy as np

    from intuphys_agent.core import AgentConfig
    from intuphys_agent.core.roles import ActorRole, PredictorRole
    from intuphys_agent.nodes.predictor import PredictorNode
    from intuphys_msgs.msg import SceneState
    from intuphys_sim.plumbing.conversions import object_states
    from intuphys_sim.scenes import load_scene
    from intuphys_sim.world import World, WorldConfig

    scene = load_scene("three_objects")
    world = World(scene, WorldConfig())  # the places, radii and masses the simulator publishes
    pos, radii, masses = world.initial_position, world.radii, world.masses
    world.close()
    garbage = tmp_path / "garbage.pt"
    garbage.write_bytes(b"not a checkpoint")
    actor = ActorRole(AgentConfig(), pos, radii, masses).save(tmp_path / "actor.pt")
    for path, why in [(tmp_path / "missing.pt", "initial_checkpoint '.*missing.pt': no such file"),
                      (garbage, "initial_checkpoint '.*garbage.pt': not a predictor checkpoint"),
                      (actor, "not a predictor checkpoint .*ActorRole")]:
        rclpy.init(args=["--ros-args", "-p", f"initial_checkpoint:={path}"])
        try:
            with pytest.raises(ValueError, match=why):
                PredictorNode()
        finally:
            rclpy.shutdown()
    other = PredictorRole(AgentConfig(), pos[:2], radii[:2], masses[:2]).save(tmp_path / "two.pt")
    node = start(PredictorNode, overrides=[f"initial_checkpoint:={other}"])
    try:
        msg = SceneState(interaction_id=1, scene="three_objects", mode="stationary", max_force=400.0,
                         objects=object_states(pos, np.zeros_like(pos), pos, radii, masses))
        capfd.readouterr()
        node.on_state(node.envs[0], msg)
        assert node.envs[0].role is not node.roles.roles[0] and node.envs[0].role.interactions == 0
        six = World(load_scene("six_objects"), WorldConfig())  # a second scene it does not fit: no second warning
        node.on_state(node.envs[0], SceneState(interaction_id=1, scene="six_objects", mode="stationary",
                                               max_force=400.0, objects=object_states(
                                                   six.initial_position, np.zeros_like(six.initial_position),
                                                   six.initial_position, six.radii, six.masses)))
        six.close()
        assert node.envs[0].role.num_objects == 6 and len(node.roles.roles) == 3
        err = capfd.readouterr().err
        assert err.count("was trained on another scene") == 1, err
        assert "(2 spheres" in err and "'three_objects': this scene's predictor starts untrained" in err
    finally:
        stop(node)


def test_initial_checkpoint_any_scene_starts_another_scene_from_its_weights(tmp_path):
    """initial_checkpoint_any_scene: a scene the checkpoint was not trained on (here 2 spheres -> the
    3-sphere scene) gets a predictor with the checkpoint's options and trained weights (zero-shot:
    the same predictions as evaluation.predictor_for_scene) and an empty buffer; without it, untrained."""
    import numpy as np
    import torch

    from intuphys_agent.core import AgentConfig
    from intuphys_agent.core.roles import PredictorRole
    from intuphys_agent.evaluation import predictor_for_scene
    from intuphys_agent.nodes.predictor import PredictorNode
    from intuphys_msgs.msg import SceneState
    from intuphys_sim.plumbing.conversions import object_states
    from intuphys_sim.scenes import load_scene
    from intuphys_sim.world import World, WorldConfig

    world = World(load_scene("three_objects"), WorldConfig())
    pos, radii, masses = world.initial_position, world.radii, world.masses
    world.close()
    cfg = AgentConfig.from_dict({"predictor.frame": "pair", "predictor.reach": 0.23, "seed": 3})
    two = PredictorRole(cfg, pos[:2], radii[:2], masses[:2])
    rng = np.random.default_rng(0)
    for _ in range(8):  # a few steps, so its weights are not the initialisation's
        f = np.r_[rng.uniform(-400, 400, 2), 0.0]
        two.store(pos[:2], np.zeros((2, 3)), pos[:2] + [[0.01, 0, 0], [0, 0, 0]], np.zeros((2, 3)), 0, 1, f)
        two.train()
    ckpt = two.save(tmp_path / "two.pt")
    msg = SceneState(interaction_id=1, scene="three_objects", mode="stationary", max_force=400.0,
                     objects=object_states(pos, np.zeros_like(pos), pos, radii, masses))
    forces = np.zeros((4, 3, 3))
    forces[:, 0, :2] = rng.uniform(-400, 400, (4, 2))
    before = np.repeat(pos[None], 4, 0)
    for any_scene in (True, False):
        node = start(PredictorNode, overrides=[f"initial_checkpoint:={ckpt}",
                                               f"initial_checkpoint_any_scene:={str(any_scene).lower()}"])
        try:
            node.on_state(node.envs[0], msg)
            role = node.envs[0].role
            assert role.num_objects == 3 and len(role.buffer) == 0 and role.interactions == 0
            same = all(torch.equal(a, b) for a, b in zip(role.predictor.net.state_dict().values(),
                                                         two.predictor.net.state_dict().values()))
            assert same is any_scene
            if any_scene:
                assert (role.config.predictor.frame, role.config.predictor.reach) == ("pair", 0.23)
                assert role.config.scene == "three_objects"
                want = predictor_for_scene(two.predictor, pos, radii, masses).predict(before, 0 * before, forces)
                got = role.predictor.predict(before, 0 * before, forces)
                np.testing.assert_allclose(got[0], want[0], atol=1e-12)
                np.testing.assert_allclose(got[1], want[1], atol=1e-12)
        finally:
            stop(node)


def test_the_experiments_reset_jitter_reaches_every_simulator_with_its_own_seed(tmp_path):
    from intuphys_agent.experiment import node_params, parse_args

    one = node_params(parse_args(["--seed", "4", "--reset-jitter", "0.03"]), tmp_path, tmp_path / "rec")
    assert {k: one["/**/simulator"]["ros__parameters"][k] for k in ("reset_jitter", "reset_seed")} == {
        "reset_jitter": 0.03, "reset_seed": 4}
    two = node_params(parse_args(["--seed", "4", "--reset-jitter", "0.03", "--envs", "2"]), tmp_path, tmp_path / "r")
    assert [two[f"/env{k}/simulator"]["ros__parameters"]["reset_seed"] for k in (0, 1)] == [4, 1004]
    f = tmp_path / "params.yaml"
    f.write_text(yaml.safe_dump(two))
    every_key_declared(f, tmp_path)
    off = node_params(parse_args(["--seed", "4"]), tmp_path, tmp_path / "rec")
    assert "reset_jitter" not in off["/**/simulator"]["ros__parameters"], "off: the simulator's own default"


@pytest.mark.parametrize("value, says", [("0.9", "reset_jitter must be a number in [0, 0.5] m"),
                                         ("-0.01", "reset_jitter must be a number in [0, 0.5] m")])
def test_a_bad_reset_jitter_stops_the_experiment_in_one_line_before_any_run_folder(value, says, tmp_path):
    from intuphys_agent.experiment import main

    with pytest.raises(SystemExit) as e:
        main(["--reset-jitter", value, "--runs-dir", str(tmp_path / "runs")])
    assert str(e.value).startswith("experiment: --reset-jitter:") and says in str(e.value)
    assert not (tmp_path / "runs").exists()
