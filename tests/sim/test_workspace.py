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


FIELD = re.compile(r"^\s*([A-Za-z0-9_/]+(?:\[\])?)\s+([a-z_][a-z0-9_]*)\s*(?:#.*)?$")


@pytest.mark.parametrize("name", MESSAGES)
def test_interfaces_are_documented_like_sensor_msgs_range(name):
    """Meaning on top, header first, a comment above every field."""
    lines = (SRC / "intuphys_msgs" / "msg" / f"{name}.msg").read_text().splitlines()
    assert lines[0].startswith("# "), "a description of the message on top"
    fields = [(k, m.group(1), m.group(2)) for k, l in enumerate(lines) if (m := FIELD.match(l))]
    if name != "ObjectState":
        assert fields[0][1:] == ("std_msgs/Header", "header"), "header first"
    for k, _, field in fields:
        above = lines[k - 1].strip()
        assert above.startswith("#") or FIELD.match(lines[k - 1]), f"{name}.{field} has no comment"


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
