"""The intuphys graph (paper Fig. 1): simulator, predictor, motivator, actor and recorder.

    ros2 launch intuphys_agent intuphys.launch.py scene:=six_objects actions:=75
    ros2 launch intuphys_agent intuphys.launch.py mode:=non_stationary actions:=9 seed:=3
    ros2 launch intuphys_agent intuphys.launch.py params_file:=/path/to/my_params.yaml
    ros2 launch intuphys_agent intuphys.launch.py respawn:=true
    ros2 launch intuphys_agent intuphys.launch.py foxglove:=true
    ros2 launch intuphys_agent intuphys.launch.py preset:=paper
    ros2 launch intuphys_agent intuphys.launch.py preset:=rollouts
    ros2 launch intuphys_agent intuphys.launch.py preset:=transfer
    ros2 launch intuphys_agent intuphys.launch.py envs:=2
    ros2 launch intuphys_agent intuphys.launch.py max_interactions:=75000 stop_at_full_coverage:=false
    ros2 launch intuphys_agent intuphys.launch.py role:=learner              # host A
    ros2 launch intuphys_agent intuphys.launch.py role:=simulators envs:=2   # host B

Every node reads the same ROS parameter file (sections keyed /**/<node>, so they
apply in any namespace; the default is share/intuphys_agent/config/intuphys.yaml); the launch arguments
override scene, mode, action set and seed on top of it. preset:=paper applies
config/presets/paper.yaml (the paper's method, core/presets.py, with the DQN's own
encoder: the graph cannot share the predictor's) on top of params_file; preset:=rollouts our
opt-in options for long rollouts (predictor.prior_damping and train_objects: all); preset:=transfer
those for other object counts (predictor.reach 0.23 and frame pair; they change what the agent explores,
so they are meant for train_offline --preset transfer on a default run's recording). The launch ends when
the actor is done (full coverage, the default, or max_interactions; stop_at_full_coverage:=false runs
the paper's 75,000-interaction protocol): the actor exits and the whole launch shuts down. An actor
killed by a signal (SIGKILL) does not end it: start it again by hand with `ros2 run`, or Ctrl-C. With
respawn true, launch restarts any other node that dies (1 s later). With foxglove true, the foxglove
node serves every topic live at ws://127.0.0.1:8765 (open it in Foxglove, see the README).

envs:=2 (any E > 1) starts E simulators, each its own process, in namespaces /env0 ..
/env{E-1} (topics /env0/scene_state, ...; frames env0/world, ...); only env0's
publishes /clock. The actor, predictor, motivator and recorder stay in the root
namespace and serve every environment (their `envs` parameter). With one environment
(the default) the graph and its topic names are those of one simulator, no namespace.

role:=learner starts the predictor, motivator, actor, recorder (and the foxglove node) only,
role:=simulators the E simulators only (the default role, all, starts both): one host each, found through a
Fast DDS Discovery Server (README, several hosts). Each side waits for the other as long as it
takes and says in its log what it waits for. Give both hosts the same envs, record and foxglove:
a simulator waits for the readers the learner's side starts.
"""
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, EmitEvent, OpaqueFunction, RegisterEventHandler
from launch.event_handlers import OnProcessExit
from launch.events import Shutdown
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue
from launch_ros.substitutions import FindPackageShare


def text(argument):
    """The launch argument as a string parameter.

    launch_ros reads every substituted parameter value as YAML, so `actions:=27`
    would reach the actor as an integer and its string parameter `action_set`
    would refuse it at start. A new ParameterValue per use: it keeps its evaluated
    value, and each node evaluates its own."""
    return ParameterValue(LaunchConfiguration(argument), value_type=str)


MAX_ENVS = 64  # intuphys_sim.plumbing.envs.MAX_ENVS (not imported: a launch file needs only launch and launch_ros)
ROLES = ("all", "learner", "simulators")


def role(context) -> str:
    """The `role` launch argument (`role:="'learner'"`, quoted as YAML, is learner too); anything else stops
    the launch with what was given and accepted."""
    from intuphys_sim.spec import unquoted  # the nodes' own rule for a quoted string

    value = unquoted(LaunchConfiguration("role").perform(context).strip())
    if value not in ROLES:
        raise RuntimeError(f"launch argument role: {value!r} is not one of {', '.join(ROLES)}")
    return value


def number_of_envs(context) -> int:
    """The `envs` launch argument as an int, read by the YAML rule as launch_ros reads a value
    (`2`, `2.0`); anything else stops the launch with what was given."""
    import yaml

    text = LaunchConfiguration("envs").perform(context)
    try:
        value = yaml.safe_load(text)
    except yaml.YAMLError:
        value = None
    if isinstance(value, float) and value.is_integer():
        value = int(value)
    if isinstance(value, bool) or not isinstance(value, int) or not 1 <= value <= MAX_ENVS:
        raise RuntimeError(f"launch argument envs: {text!r} is not an integer in [1, {MAX_ENVS}]")
    return value


def flag(context, name: str) -> bool:
    """A boolean launch argument as launch's IfCondition reads one: 'true'/'1' or 'false'/'0', any case;
    anything else stops the launch (InvalidConditionExpressionError) with what is accepted."""
    from launch.conditions import evaluate_condition_expression

    return evaluate_condition_expression(context, [LaunchConfiguration(name)])


def every_topic_readers(context) -> int:
    """The readers of every topic that this launch starts: the recorder and the foxglove node, each
    when its argument is true. A publisher's gate opens on a count of readers, whichever they are,
    so a reader the launch starts but the count leaves out could open it before another has matched."""
    return int(flag(context, "record")) + int(flag(context, "foxglove"))


def id_folder(context):
    """Where the simulators keep their next interaction id (the simulator's id_file), so that one
    respawned after a crash continues the ids instead of starting again at 0: checkpoint_dir when
    given (a launch that resumes the learners from it continues the ids too), else, with respawn,
    a new temporary folder of this launch; None (no file) otherwise."""
    import tempfile

    folder = LaunchConfiguration("checkpoint_dir").perform(context)
    if folder:
        return folder
    if flag(context, "respawn"):
        return tempfile.mkdtemp(prefix="intuphys-ids-")
    return None


def simulators(context, params_file, respawn):
    """One simulator Node per environment: with envs 1 today's one (no namespace), else /env0 ..
    /env{E-1}, each its own process; only env0's publishes /clock (one time source)."""
    import os

    envs = number_of_envs(context)
    if role(context) == "learner":
        return []
    ids = id_folder(context)
    # The predictor, the motivator, the recorder and the foxglove node: a (re)started simulator takes
    # commands only once all have matched its transition publisher, so none misses its first transitions.
    everywhere = every_topic_readers(context)
    nodes = []
    for k in range(envs):
        extra = {} if envs == 1 else {"namespace": f"env{k}"}
        own = {"scene": text("scene"), "mode": text("mode"), "transition_readers": 2 + everywhere}
        if envs > 1:
            own["publish_clock"] = k == 0
        if ids:
            own["id_file"] = os.path.join(ids, "simulator.id" if envs == 1 else f"env{k}_simulator.id")
        nodes.append(Node(package="intuphys_sim", executable="simulator", name="simulator", output="screen",
                          parameters=[params_file, own], **extra, **respawn))
    return nodes


def learners(context, params_file, preset, respawn):
    """The predictor, the motivator and the actor. Each holds its first messages until their
    readers have matched it (`loss_readers`, `reward_readers`, `command_readers`, `status_readers`,
    see intuphys_sim.plumbing.readers): the recorder and the foxglove node, when started, read every topic."""
    if role(context) == "simulators":
        return []
    everywhere = every_topic_readers(context)
    seed = LaunchConfiguration("seed")  # an int parameter: YAML is what it wants
    envs = LaunchConfiguration("envs")
    actor = Node(package="intuphys_agent", executable="actor", name="actor", output="screen",
                 parameters=[params_file, preset, {"seed": seed, "checkpoint_dir": text("checkpoint_dir"),
                                                   "action_set": text("actions"), "mode": text("mode"),
                                                   "exit_when_done": True, "envs": envs,
                                                   # YAML as launch_ros reads it: an int, a bool
                                                   "max_interactions": LaunchConfiguration("max_interactions"),
                                                   "stop_at_full_coverage":
                                                       LaunchConfiguration("stop_at_full_coverage"),
                                                   "command_readers": 1 + everywhere, "status_readers": everywhere}])
    return [
        Node(package="intuphys_agent", executable="predictor", name="predictor", output="screen",
             parameters=[params_file, preset, {"seed": seed, "checkpoint_dir": text("checkpoint_dir"),
                                               "envs": envs, "loss_readers": 1 + everywhere}], **respawn),
        # The motivator declares no seed (it draws no random numbers).
        Node(package="intuphys_agent", executable="motivator", name="motivator", output="screen",
             parameters=[params_file, preset, {"checkpoint_dir": text("checkpoint_dir"), "envs": envs,
                                               "reward_readers": 1 + everywhere}], **respawn),
        actor,
        # exit_when_done makes the actor exit (status 0) once it is done; without this the
        # other nodes would keep the launch running for ever.
        RegisterEventHandler(OnProcessExit(target_action=actor, on_exit=actor_exited)),
    ]


def actor_exited(event, context):
    """The actor ended by itself (done, an error, a clean stop on SIGINT/SIGTERM: status >= 0): the run
    is over, shut the launch down. Killed by a signal it could not handle (SIGKILL: status < 0): the
    other nodes keep running, so that an actor started again by hand goes on with them."""
    from launch.actions import LogInfo

    if event.returncode >= 0:
        return [EmitEvent(event=Shutdown(reason=f"actor exited with {event.returncode}"))]
    return [LogInfo(msg=f"the actor was killed (signal {-event.returncode}); the other nodes go on: start it "
                        "again with `ros2 run intuphys_agent actor` (its parameters as this launch gave them), "
                        "or press Ctrl-C to end the launch")]


def observers(context, params_file, respawn):
    """The recorder and the foxglove node, on the learner's side (role all or learner)."""
    if role(context) == "simulators":
        return []
    envs = LaunchConfiguration("envs")  # an int parameter: YAML is what it wants
    nodes = []
    if flag(context, "record"):
        nodes.append(Node(package="intuphys_agent", executable="recorder", name="recorder", output="screen",
                          parameters=[params_file, {"output": text("output"), "envs": envs}], **respawn))
    if flag(context, "foxglove"):
        nodes.append(Node(package="intuphys_agent", executable="foxglove", name="foxglove", output="screen",
                          parameters=[params_file, {"envs": envs}], **respawn))
    return nodes


def generate_launch_description():
    params_file = LaunchConfiguration("params_file")
    # One path as a list of substitutions: in Jazzy's launch each PathJoinSubstitution part is one
    # string or Substitution (a nested list there fails when the file is loaded).
    preset = [PathJoinSubstitution([FindPackageShare("intuphys_agent"), "config", "presets"]), "/",
              LaunchConfiguration("preset"), ".yaml"]
    # The actor has none: once it is done (or dead) the run is over, see the handler in learners().
    respawn = {"respawn": LaunchConfiguration("respawn"), "respawn_delay": 1.0}
    return LaunchDescription([
        DeclareLaunchArgument("scene", default_value="three_objects",
                              description="three_objects | six_objects | eight_objects | a scene .yaml"),
        DeclareLaunchArgument("actions", default_value="27", description="action set: 27 | 75 | 9"),
        DeclareLaunchArgument("mode", default_value="stationary", description="stationary | non_stationary"),
        DeclareLaunchArgument("seed", default_value="0", description="seed of random, numpy and torch"),
        DeclareLaunchArgument("checkpoint_dir", default_value="", description="folder for checkpoints ('' = none)"),
        DeclareLaunchArgument("output", default_value="",
                              description="rosbag2 (MCAP) folder the recorder writes "
                                          "('' = a new runs/recording-<date>-<time>)"),
        DeclareLaunchArgument("record", default_value="true", description="start the recorder"),
        DeclareLaunchArgument("respawn", default_value="false",
                              description="restart a node other than the actor 1 s after it dies"),
        DeclareLaunchArgument("foxglove", default_value="false",
                              description="serve the topics live to Foxglove at ws://127.0.0.1:8765"),
        DeclareLaunchArgument("preset", default_value="none",
                              description="none | paper | rollouts | transfer: a preset of core/presets.py, "
                                          "applied on top of params_file"),
        DeclareLaunchArgument(
            "params_file",
            default_value=PathJoinSubstitution([FindPackageShare("intuphys_agent"), "config", "intuphys.yaml"]),
            description="ROS parameter file for all nodes"),
        DeclareLaunchArgument("envs", default_value="1",
                              description="parallel environments: simulators in namespaces /env0 .. /env{E-1} "
                                          "(1: one simulator, no namespace)"),
        DeclareLaunchArgument("role", default_value="all",
                              description="all | learner (predictor, motivator, actor, recorder, foxglove) | "
                                          "simulators (the E simulators): one host each"),
        DeclareLaunchArgument("max_interactions", default_value="75000",
                              description="the actor stops after this many interactions (the paper's cap)"),
        DeclareLaunchArgument("stop_at_full_coverage", default_value="true",
                              description="the actor stops once action coverage reaches 1 (false: run to "
                                          "max_interactions, the paper's protocol)"),
        OpaqueFunction(function=simulators, args=[params_file, respawn]),
        OpaqueFunction(function=learners, args=[params_file, preset, respawn]),
        OpaqueFunction(function=observers, args=[params_file, respawn]),
    ])
