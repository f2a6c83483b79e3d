"""Scene files: the paper's three scenes, validation, lookup errors."""
import math

import pytest

from intuphys_sim.scenes import COLORS, SceneError, available_scenes, load_scene, parse_scene

PAPER_MASS_COLOR = {1.0: "red", 0.75: "green", 0.5: "blue", 0.25: "white"}


@pytest.mark.parametrize("name, n", [("three_objects", 3), ("six_objects", 6), ("eight_objects", 8)])
def test_paper_scenes(name, n):
    scene = load_scene(name)
    assert scene.num_objects == n
    for o in scene.objects:
        assert o.mass in PAPER_MASS_COLOR, "paper masses only"
        assert o.color == COLORS[PAPER_MASS_COLOR[o.mass]], "paper colour code"
        assert o.radius in (0.05, 0.075), "paper radii only"
    # Pushes lead to collisions: every sphere has a neighbour within 0.11 m of its surface.
    for a in scene.objects:
        gaps = [math.dist(a.position, b.position) - a.radius - b.radius for b in scene.objects if b is not a]
        assert 0.0 < min(gaps) < 0.11


def test_unknown_scene_lists_known_ones():
    with pytest.raises(SceneError) as err:
        load_scene("seven_objects")
    msg = str(err.value)
    assert "seven_objects" in msg and "three_objects" in msg and "six_objects" in msg


def test_a_user_adds_a_scene_by_adding_a_file(tmp_path, monkeypatch):
    (tmp_path / "pair.yaml").write_text(
        "objects:\n"
        "  - {mass: 1.0, radius: 0.05, color: red, position: [0, 0]}\n"
        "  - {mass: 0.25, radius: 0.05, color: white, position: [0.15, 0]}\n"
    )
    monkeypatch.setenv("INTUPHYS_SCENE_PATH", str(tmp_path))
    assert "pair" in available_scenes()
    assert load_scene("pair").num_objects == 2
    assert load_scene(str(tmp_path / "pair.yaml")).name == "pair"


@pytest.mark.parametrize(
    "data, why",
    [
        ({}, "non-empty list 'objects'"),
        ({"objects": [{"mass": 0, "radius": 0.05, "position": [0, 0]}]}, "mass"),
        ({"objects": [{"mass": 1, "radius": -1, "position": [0, 0]}]}, "radius"),
        ({"objects": [{"mass": 1, "radius": 0.05, "position": [0]}]}, "position"),
        ({"objects": [{"mass": 1, "radius": 0.05, "position": [0, 0], "color": "pink"}]}, "color"),
        ({"objects": [{"mass": 1, "radius": 0.05, "position": [0, 0]},
                      {"mass": 1, "radius": 0.05, "position": [0.05, 0]}]}, "overlap"),
    ],
)
def test_bad_scene_files_are_refused_with_the_reason(data, why):
    with pytest.raises(SceneError, match=why):
        parse_scene("bad", data, source="bad.yaml")
