"""The colcon workspace: built, installed in the ament layout, interfaces documented."""
import configparser
import pathlib
import re

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
SRC = ROOT / "ros_ws" / "src"
INSTALL = ROOT / "ros_ws" / "install"
PACKAGES = ["intuphys_msgs", "intuphys_sim", "intuphys_agent"]
MESSAGES = sorted(p.stem for p in (SRC / "intuphys_msgs" / "msg").glob("*.msg"))


@pytest.mark.parametrize("pkg", PACKAGES)
def test_package_xml_is_valid_and_installed(pkg):
    from catkin_pkg.package import parse_package

    package = parse_package(str(SRC / pkg / "package.xml"))  # raises on an invalid manifest
    assert package.name == pkg and package.licenses and package.maintainers
    assert (INSTALL / pkg / "share" / pkg / "package.xml").is_file()
    assert (INSTALL / pkg / "share" / "ament_index" / "resource_index" / "packages" / pkg).is_file()


@pytest.mark.parametrize("pkg", ["intuphys_sim", "intuphys_agent"])
def test_ament_python_layout(pkg):
    assert (SRC / pkg / "resource" / pkg).is_file()
    cfg = configparser.ConfigParser()
    cfg.read(SRC / pkg / "setup.cfg")
    assert cfg["develop"]["script_dir"] == f"$base/lib/{pkg}"
    assert cfg["install"]["install_scripts"] == f"$base/lib/{pkg}"


def test_simulator_executable_and_share_files_installed():
    assert (INSTALL / "intuphys_sim" / "lib" / "intuphys_sim" / "simulator").is_file()
    share = INSTALL / "intuphys_sim" / "share" / "intuphys_sim"
    assert {p.name for p in (share / "scenes").glob("*.yaml")} >= {
        "three_objects.yaml", "six_objects.yaml", "eight_objects.yaml"}
    assert (share / "launch" / "simulator.launch.py").is_file()
    assert (share / "config" / "simulator.yaml").is_file()


@pytest.mark.parametrize("name", MESSAGES)
def test_interfaces_import_and_round_trip(name):
    import importlib

    from rclpy.serialization import deserialize_message, serialize_message

    cls = getattr(importlib.import_module("intuphys_msgs.msg"), name)
    msg = cls()
    assert deserialize_message(serialize_message(msg), cls) == msg


FIELD = re.compile(r"^\s*([A-Za-z0-9_/]+(?:\[\d*\]|\[<=\d+\])?)\s+([a-z_][a-z0-9_]*)\s*(?:#(.*))?$")
CONSTANT = re.compile(r"^\s*([A-Za-z0-9_/]+)\s+([A-Z][A-Z0-9_]*)\s*=\s*[^#]*(?:#(.*))?$")
# Fields that carry a physical quantity or a fraction: their comment names the unit in brackets.
WITH_UNITS = re.compile(r"^(?:float32|float64|geometry_msgs/[A-Za-z0-9]+)(?:\[.*\])?$")


def field_comments(text):
    """[(line number, type, name, comment)] of a .msg text. A field's comment is the run of '#'
    lines right above it (no blank line between) plus a trailing '# ...' on its own line (both
    styles of sensor_msgs/Range.msg); '' if it has neither. A line that is neither a comment nor a
    field nor a constant raises ValueError, so no field escapes the check."""
    lines = text.splitlines()
    out = []
    for k, line in enumerate(lines):
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        m = FIELD.match(line) or CONSTANT.match(line)
        if not m:
            raise ValueError(f"line {k + 1} is neither a comment nor a field: {line!r}")
        above, j = [], k - 1
        while j >= 0 and lines[j].lstrip().startswith("#"):
            above.insert(0, lines[j].strip().lstrip("#").strip())
            j -= 1
        comment = " ".join(c for c in above + [(m.group(3) or "").strip()] if c)
        out.append((k + 1, m.group(1), m.group(2), comment))
    return out


def test_field_comment_check_on_hand_made_messages():
    text = """# A message.

# Meaning of a [m].
float64 a
float64 b
float64 c  # meaning of c, no unit

# Meaning of d.
uint32 d
geometry_msgs/Vector3 e  # meaning of e [N]
"""
    got = {name: (typ, comment) for _, typ, name, comment in field_comments(text)}
    assert got == {"a": ("float64", "Meaning of a [m]."), "b": ("float64", ""),
                   "c": ("float64", "meaning of c, no unit"), "d": ("uint32", "Meaning of d."),
                   "e": ("geometry_msgs/Vector3", "meaning of e [N]")}
    assert not WITH_UNITS.match("uint32") and WITH_UNITS.match("float64[]") and WITH_UNITS.match("geometry_msgs/Point")
    with pytest.raises(ValueError, match="neither a comment nor a field"):
        field_comments("# A message.\nfloat64 a b c\n")


@pytest.mark.parametrize("name", MESSAGES)
def test_interfaces_are_documented_like_sensor_msgs_range(name):
    """Meaning on top, header first, a comment of its own for every field (above it or after it
    on its line), and the unit in brackets for every quantity (floats, geometry_msgs types)."""
    text = (SRC / "intuphys_msgs" / "msg" / f"{name}.msg").read_text()
    assert text.startswith("# "), "a description of the message on top"
    fields = field_comments(text)
    if name != "ObjectState":
        assert fields[0][1:3] == ("std_msgs/Header", "header"), "header first"
    for line, typ, field, comment in fields:
        assert comment, f"{name}.{field} (line {line}) has no comment of its own"
        if WITH_UNITS.match(typ):
            assert re.search(r"\[[^\]]+\]", comment), f"{name}.{field} ({typ}, line {line}): no [unit] in its comment"


def test_the_contract_field_names():
    from intuphys_msgs.msg import ForceCommand, IntrinsicReward, ObjectState, PredictionLoss, SceneState, Transition

    def fields(cls):
        return set(cls.get_fields_and_field_types())

    assert fields(ObjectState) >= {"id", "position", "velocity", "initial_position", "radius", "mass"}
    assert fields(SceneState) >= {"header", "interaction_id", "episode", "scene", "objects"}
    assert fields(ForceCommand) >= {"header", "interaction_id", "focus", "relation", "action", "force"}
    assert fields(Transition) >= {"header", "interaction_id", "command", "before", "after", "reset"}
    assert fields(PredictionLoss) >= {"interaction_id", "focus", "relation", "action", "loss",
                                      "position_error", "velocity_error"}
    assert fields(IntrinsicReward) >= {"reward", "loss", "reset"}


# ROS packages the code may import that have no wheel on this machine (so they are in no
# ament index here), but are ROS packages on a real Jazzy install.
ROS_ELSEWHERE = {"launch", "launch_ros", "launch_testing", "launch_testing_ros", "ros2cli", "ros2launch",
                 "rosbag2_py", "rosidl_runtime_py", "sros2", "diagnostic_msgs"}
# Other imports and the rosdep key that provides each; None: a pip dependency without a
# reliable key (the package.xml says so, docker/Dockerfile and requirements.txt install it).
ROSDEP_KEYS = {"numpy": "python3-numpy", "yaml": "python3-yaml", "pybullet": "python3-pybullet-pip",
               "matplotlib": "python3-matplotlib", "tqdm": "python3-tqdm", "setuptools": None,
               "torch": None, "mcap": None, "mcap_ros2": None, "rosbags": None, "foxglove": None, "ray": None}
TYPE_NAME = re.compile(r"([a-z][a-z0-9_]*)/(?:msg|srv|action)/[A-Z][A-Za-z0-9]*")


def ros_packages() -> set:
    names = set(ROS_ELSEWHERE) | set(PACKAGES)
    for index in [ROOT / ".venv" / "share" / "ament_index" / "resource_index" / "packages",
                  *INSTALL.glob("*/share/ament_index/resource_index/packages")]:
        names |= {p.name for p in index.iterdir()}
    return names


def imports(pkg) -> dict:
    """{top-level module: first file using it} over the package's Python files (launch files
    too), with message types named as strings ('visualization_msgs/msg/MarkerArray', imported
    by name at run time) counted as imports of their package."""
    import ast

    found = {}
    for path in sorted((SRC / pkg).rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                modules = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0:
                modules = [node.module]
            elif isinstance(node, ast.Constant) and isinstance(node.value, str) and TYPE_NAME.fullmatch(node.value):
                modules = [TYPE_NAME.fullmatch(node.value).group(1)]
            else:
                continue
            for m in modules:
                found.setdefault(m.split(".")[0], str(path.relative_to(SRC)))
    found.pop(pkg, None)
    return found


def exec_depends(pkg) -> set:
    from catkin_pkg.package import parse_package

    return {d.name for d in parse_package(str(SRC / pkg / "package.xml")).exec_depends}


@pytest.mark.parametrize("pkg", ["intuphys_sim", "intuphys_agent"])
def test_every_imported_ros_package_is_an_exec_depend(pkg):
    found, ros = imports(pkg), ros_packages()
    assert {"rclpy", "launch", "launch_ros"} <= set(found), "the scan sees the nodes and the launch file"
    missing = {m: where for m, where in found.items() if m in ros and m not in exec_depends(pkg)}
    assert missing == {}, f"{pkg}/package.xml lacks <exec_depend> for these ROS packages"


@pytest.mark.parametrize("pkg", ["intuphys_sim", "intuphys_agent"])
def test_every_other_import_is_the_standard_library_or_a_known_dependency(pkg):
    import sys

    found, ros = imports(pkg), ros_packages()
    unknown = {m: where for m, where in found.items()
               if m not in ros and m not in sys.stdlib_module_names and m not in ROSDEP_KEYS}
    assert unknown == {}, "a new dependency: give it its rosdep key (ROSDEP_KEYS) and an exec_depend"
    keys = {ROSDEP_KEYS[m] for m in found if ROSDEP_KEYS.get(m)}
    assert keys - exec_depends(pkg) == set(), f"{pkg}/package.xml lacks these rosdep keys"


@pytest.mark.parametrize("pkg", ["intuphys_sim", "intuphys_agent"])
def test_a_package_with_launch_files_depends_on_ros2launch(pkg):
    assert list((SRC / pkg / "launch").glob("*.launch.py"))
    assert {"launch", "launch_ros", "ros2launch"} <= exec_depends(pkg)


@pytest.mark.parametrize("pkg", PACKAGES)
def test_each_package_ships_the_apache_license(pkg):
    from catkin_pkg.package import parse_package

    text = (ROOT / "LICENSE").read_text()
    assert text.split()[:4] == ["Apache", "License", "Version", "2.0,"] and "END OF TERMS AND CONDITIONS" in text
    assert len(text.splitlines()) >= 200, "the full license text, as ros2 pkg create writes it"
    assert (SRC / pkg / "LICENSE").read_text() == text
    assert [str(x) for x in parse_package(str(SRC / pkg / "package.xml")).licenses] == ["Apache-2.0"]
