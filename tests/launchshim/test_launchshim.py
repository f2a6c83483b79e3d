"""The launch/launch_ros stand-ins follow the real rules the launch tests rely on."""
import os
import pathlib
import tempfile

import pytest
import yaml

import launchshim  # noqa: F401  (asserts that `launch` below is the shim)
from launch import LaunchContext, LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition, InvalidConditionExpressionError
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution, SubstitutionFailure
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue
from launch_ros.substitutions import FindPackageShare
from launch_ros.utilities import evaluate_parameters, normalize_parameters


@pytest.fixture(autouse=True)
def params_in_tmp(tmp_path, monkeypatch):
    # launch_ros writes its parameter files with NamedTemporaryFile: keep them in tmp_path.
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))


def evaluated(params: dict, **configurations):
    context = LaunchContext()
    context.launch_configurations.update(configurations)
    (out,) = evaluate_parameters(context, normalize_parameters([params]))
    return out


@pytest.mark.parametrize("text, value", [
    ("27", 27), ("1.5", 1.5), ("true", True), ("False", False), ("yes", True),
    ("six_objects", "six_objects"), ("", ""), ("'27'", "27"),
    # PyYAML (YAML 1.1) needs a dot in a float: launch_ros passes 1e-3 on as a string
    # (rcl's own `-p x:=1e-3` makes it a double).
    ("1e-3", "1e-3"),
])
def test_a_substituted_value_is_read_as_yaml(text, value):
    out = evaluated({"x": LaunchConfiguration("a")}, a=text)["x"]
    assert out == value and type(out) is type(value)


def test_python_values_keep_their_type():
    out = evaluated({"s": "27", "i": 27, "b": True, "f": 1.0})
    assert out == {"s": "27", "i": 27, "b": True, "f": 1.0}
    assert type(out["s"]) is str and type(out["i"]) is int and type(out["b"]) is bool


@pytest.mark.parametrize("text", ["27", "true", "", "six_objects", "1.5"])
def test_parameter_value_of_str_stays_the_text(text):
    out = evaluated({"x": ParameterValue(LaunchConfiguration("a"), value_type=str)}, a=text)["x"]
    assert out == text and type(out) is str


def test_parameter_value_of_other_types_coerces_or_fails():
    assert evaluated({"x": ParameterValue(LaunchConfiguration("a"), value_type=int)}, a="27")["x"] == 27
    assert evaluated({"x": ParameterValue(LaunchConfiguration("a"), value_type=bool)}, a="true")["x"] is True
    with pytest.raises(ValueError):
        evaluated({"x": ParameterValue(LaunchConfiguration("a"), value_type=bool)}, a="maybe")
    with pytest.raises(TypeError):
        ParameterValue(27, value_type=str)  # a scalar must already be of the type


def test_nested_dicts_flatten_with_dots():
    assert evaluated({"dqn": {"lr": LaunchConfiguration("a")}}, a="0.5") == {"dqn.lr": 0.5}


def test_a_missing_launch_configuration_fails():
    with pytest.raises(SubstitutionFailure, match="does not exist"):
        evaluated({"x": LaunchConfiguration("nope")})


def run(entities, arguments=()):
    context = LaunchContext()
    context.launch_configurations.update(launchshim.parse_launch_arguments(arguments))
    launchshim.visit(LaunchDescription(entities).entities, context)
    return context


def test_launch_argument_default_and_override():
    decl = [DeclareLaunchArgument("a", default_value="x"), DeclareLaunchArgument("b", default_value="y")]
    assert run(decl, ["b:=z"]).launch_configurations == {"a": "x", "b": "z"}
    with pytest.raises(RuntimeError, match="Required launch argument"):
        run([DeclareLaunchArgument("c")])
    with pytest.raises(RuntimeError, match="not valid"):
        run([DeclareLaunchArgument("c", default_value="1", choices=["2"])])


@pytest.mark.parametrize("argument, parsed", [("a:=b", {"a": "b"}), ("a:=b:=c", {"a": "b:=c"}), ("a:=''", {"a": "''"})])
def test_command_line_arguments_split_at_the_first_marker(argument, parsed):
    assert launchshim.parse_launch_arguments([argument]) == parsed


@pytest.mark.parametrize("argument", ["a", ":=b", "a:="])
def test_malformed_command_line_arguments_are_refused_like_ros2_launch(argument):
    with pytest.raises(RuntimeError, match="malformed launch argument"):
        launchshim.parse_launch_arguments([argument])


@pytest.mark.parametrize("text, holds", [("true", True), ("1", True), (" TRUE ", True), ("False", False), ("0", False)])
def test_if_condition_reads_true_and_false_like_launch(text, holds):
    assert IfCondition(LaunchConfiguration("a")).evaluate(run([], [f"a:={text}"])) is holds


@pytest.mark.parametrize("text", ["yes", "", "2"])
def test_if_condition_refuses_anything_else(text):
    context = LaunchContext()
    context.launch_configurations["a"] = text
    with pytest.raises(InvalidConditionExpressionError):
        IfCondition(LaunchConfiguration("a")).evaluate(context)


def test_find_package_share_uses_the_ament_index():
    from ament_index_python.packages import get_package_share_directory

    share = PathJoinSubstitution([FindPackageShare("intuphys_agent"), "config", "intuphys.yaml"])
    path = share.perform(LaunchContext())
    assert path == os.path.join(get_package_share_directory("intuphys_agent"), "config", "intuphys.yaml")
    assert pathlib.Path(path).is_file()


def test_a_nested_list_is_not_a_path_component_in_jazzy():
    """Jazzy's launch 3.4.3 refuses it when the launch file is loaded (later releases take it)."""
    with pytest.raises(TypeError, match="Failed to normalize given item of type '<class 'list'>'"):
        PathJoinSubstitution(["config", [LaunchConfiguration("preset"), ".yaml"]])


def test_node_command_line_is_what_launch_ros_builds(tmp_path):
    shipped = PathJoinSubstitution([FindPackageShare("intuphys_agent"), "config", "intuphys.yaml"])
    node = Node(package="intuphys_agent", executable="actor", name="actor", output="screen",
                parameters=[shipped, {"action_set": LaunchConfiguration("actions")},
                            {"action_set": ParameterValue(LaunchConfiguration("actions"), value_type=str)}],
                remappings=[("agent_status", "status")])
    (p,) = run([DeclareLaunchArgument("actions", default_value="27"), node]).processes
    from ament_index_python.packages import get_package_prefix

    exe = os.path.join(get_package_prefix("intuphys_agent"), "lib", "intuphys_agent", "actor")
    assert p.cmd[:4] == [exe, "--ros-args", "-r", "__node:=actor"]
    assert p.cmd[4::2][:3] == ["--params-file"] * 3 and p.cmd[10:] == ["-r", "agent_status:=status"]
    assert p.cmd[5] == shipped.perform(LaunchContext())
    first, second = (yaml.safe_load(pathlib.Path(f).read_text()) for f in p.params_files[1:])
    assert first == {"/**": {"ros__parameters": {"action_set": 27}}}
    assert second == {"/**": {"ros__parameters": {"action_set": "27"}}}
    assert pathlib.Path(p.params_files[1]).parent == tmp_path and p.node_name == "/actor"


def test_a_parameter_file_that_is_not_there_is_skipped(tmp_path):
    with pytest.warns(UserWarning, match="not a file"):
        (p,) = run([Node(package="intuphys_agent", executable="actor",
                         parameters=[str(tmp_path / "none.yaml")])]).processes
    assert "--params-file" not in p.cmd


def test_a_node_of_a_namespace_gets_its_parameters_under_its_full_name():
    (p,) = run([Node(package="intuphys_agent", executable="actor", name="actor", namespace="env0",
                     parameters=[{"seed": 1}])]).processes
    assert p.cmd[2:6] == ["-r", "__node:=actor", "-r", "__ns:=/env0"]
    written = yaml.safe_load(pathlib.Path(p.params_files[0]).read_text())
    assert written == {"/env0/actor": {"ros__parameters": {"seed": 1}}}


@pytest.mark.parametrize("text, respawn", [("false", False), ("true", True), ("True", True)])
def test_respawn_from_a_launch_argument(text, respawn):
    node = Node(package="intuphys_agent", executable="actor", respawn=LaunchConfiguration("r"))
    (p,) = run([DeclareLaunchArgument("r", default_value="false"), node], [f"r:={text}"]).processes
    assert p.respawn is respawn


def test_respawn_must_be_a_bool_or_a_substitution():
    with pytest.raises(TypeError):
        Node(package="intuphys_agent", executable="actor", respawn="true")


def test_an_unknown_executable_fails():
    with pytest.raises(SubstitutionFailure, match="not found"):
        run([Node(package="intuphys_agent", executable="no_such_node")])


def test_a_false_condition_starts_nothing():
    node = Node(package="intuphys_agent", executable="recorder", condition=IfCondition("false"))
    assert run([node]).processes == []
