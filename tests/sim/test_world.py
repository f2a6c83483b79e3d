"""Physics of the ROS-free pybullet world (no rclpy)."""
import pathlib
import subprocess
import sys

import numpy as np
import pytest

from intuphys_sim.scenes import load_scene, parse_scene
from intuphys_sim.world import NON_STATIONARY, STATIONARY, CommandError, World, WorldConfig

DT = 1.0 / 240.0
G = 9.81


@pytest.fixture
def world():
    w = World(load_scene("six_objects"))
    yield w
    w.close()


def test_paper_setup_constants(world):
    assert world.config.time_step == pytest.approx(1 / 240)
    assert world.config.steps_per_frame == 8  # 30 fps
    assert world.config.gravity == pytest.approx(-9.81)
    assert world.config.max_force == 400.0


def test_spheres_rest_on_the_floor(world):
    pos, vel = world.state()
    assert np.allclose(pos[:, 2], world.radii, atol=1e-3)
    assert np.all(vel == 0.0)


def isolated_push(world, k, direction):
    """Push sphere k away from every neighbour (direction chosen by the caller)."""
    force = 400.0 * np.asarray(direction, dtype=float)
    return world.push(k, force), force


@pytest.mark.parametrize("k", [0, 3])  # red 1 kg, white 0.25 kg, both on the grid's -x edge
def test_horizontal_push_obeys_impulse_momentum(world, k):
    r, force = isolated_push(world, k, [-1, 0, 0])
    m = world.masses[k]
    dv = r.after_velocity[k] - r.before_velocity[k]
    impulse = force * DT  # force acts for one 1/240 s step
    # Impulse-momentum: m dv = J less what floor friction took, and friction can take
    # at most mu m g T in one frame of length T (Coulomb bound).
    lost = abs(impulse[0]) - abs(m * dv[0])
    assert np.sign(dv[0]) == np.sign(impulse[0])
    assert 0.0 <= lost <= world.scene.lateral_friction * m * G * 8 * DT
    assert abs(dv[1]) < 1e-9 and abs(dv[2]) < 1e-6
    # Nobody else moved: the push went away from the neighbours.
    others = [j for j in range(world.num_objects) if j != k]
    assert np.allclose(r.after_velocity[others], 0.0, atol=1e-9)


def test_lightest_sphere_per_frame_ranges(world):
    """400 N on 0.25 kg: about 6.5 m/s and 0.22 m in one frame (paper: up to 6.87 m/s, 0.185 m)."""
    r, _ = isolated_push(world, 3, [-1, 0, 0])
    speed = np.linalg.norm(r.after_velocity[3])
    moved = np.linalg.norm(r.after_position[3] - r.before_position[3])
    assert 6.2 < speed < 400 * DT / 0.25 + 1e-9
    assert 0.19 < moved < 0.23


def test_vertical_push_and_gravity(world):
    """An upward push lifts the sphere; then it falls with g (free flight, no floor)."""
    w = World(load_scene("six_objects"), WorldConfig(mode=NON_STATIONARY))
    k = 0
    r = w.push(k, [0.0, 0.0, 400.0])
    m = w.masses[k]
    vz = r.after_velocity[k, 2]
    # Impulse of the push, less gravity over the whole frame: the push (400 N) exceeds
    # the weight, so the floor carries nothing even during the push step.
    assert vz == pytest.approx(400 * DT / m - 8 * DT * G, rel=0.01)
    assert r.after_position[k, 2] > w.radii[k] + 0.005
    pos1, vel1 = w.state()
    pos2, vel2 = w.step_free(1)
    # g over one frame; pybullet's default linear damping (0.04) adds about 1%.
    assert vel2[k, 2] - vel1[k, 2] == pytest.approx(-G * 8 * DT, rel=0.02)
    assert pos2[k, 2] - pos1[k, 2] == pytest.approx(vel1[k, 2] * 8 * DT - 0.5 * G * (8 * DT) ** 2, rel=0.02)
    w.close()


def test_collision_moves_the_neighbour(world):
    # white (index 3) at (0, 0.2) pushed +x towards red_small (index 4) at (0.2, 0.2)
    r = world.push(3, [400.0, 0.0, 0.0])
    assert r.after_velocity[4, 0] > 0.1
    assert np.linalg.norm(r.after_velocity[[0, 1, 2, 5]]) < 1e-9


def test_stationary_resets_to_the_identical_initial_state(world):
    p0, v0 = world.state()
    r = world.push(2, [400.0, 400.0, 300.0])
    assert r.reset and r.episode == 0 and world.episode == 1
    assert not np.array_equal(r.after_position, p0)
    p1, v1 = world.state()
    assert np.array_equal(p1, p0) and np.array_equal(v1, v0)
    assert np.array_equal(r.before_position, p0)


def test_non_stationary_resets_only_out_of_bounds():
    w = World(load_scene("three_objects"), WorldConfig(mode=NON_STATIONARY))
    p0, _ = w.state()
    resets = []
    for _ in range(200):
        r = w.push(1, [400.0, 0.0, 0.0])  # away from everyone: rolls off +x
        resets.append(r.reset)
        if r.reset:
            break
    assert resets[-1] and not any(resets[:-1]), "reset exactly when the sphere left the bounds"
    # The frame that triggered the reset has the sphere outside the 3 m square ...
    assert abs(r.after_position[1, 0] - w.centre[0]) > 1.5
    # ... and before it, the sphere was still inside.
    assert abs(r.before_position[1, 0] - w.centre[0]) <= 1.5
    p1, _ = w.state()
    assert np.array_equal(p1, p0) and w.episode == 1
    w.close()


COMMANDS = [(k % 6, [400.0 * ((k % 3) - 1), 400.0 * ((k // 3 % 3) - 1), 300.0 * (k % 2)]) for k in range(40)]


def rollout(mode):
    w = World(load_scene("six_objects"), WorldConfig(mode=mode))
    out = [w.push(f, force) for f, force in COMMANDS]
    w.close()
    return np.concatenate([np.concatenate([r.after_position, r.after_velocity]).ravel() for r in out])


@pytest.mark.parametrize("mode", [STATIONARY, NON_STATIONARY])
def test_determinism_in_process_and_across_processes(mode):
    a = rollout(mode)
    b = rollout(mode)
    assert a.tobytes() == b.tobytes()
    from rosutil import source_env  # here, not at the top: the child imports this module without tests/

    here = pathlib.Path(__file__).resolve().parent
    code = "import sys, test_world as t; sys.stdout.buffer.write(t.rollout(%r).tobytes())" % mode
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, check=True, cwd=here,
                         env=source_env(here)).stdout
    assert out[-a.nbytes:] == a.tobytes()  # pybullet prints its build time first


@pytest.mark.parametrize(
    "focus, force, why",
    [
        (6, [1.0, 0.0, 0.0], "not an object"),
        (-1, [1.0, 0.0, 0.0], "not an object"),
        (0, [float("nan"), 0.0, 0.0], "finite"),
        (0, [0.0, float("inf"), 0.0], "finite"),
        (0, [400.001, 0.0, 0.0], "max_force"),
        (0, [0.0, 0.0, -500.0], "max_force"),
        (0, [1.0, 2.0], "3 components"),
    ],
)
def test_bad_commands_change_nothing(world, focus, force, why):
    p0, v0 = world.state()
    with pytest.raises(CommandError, match=why):
        world.push(focus, force)
    p1, v1 = world.state()
    assert np.array_equal(p0, p1) and np.array_equal(v0, v1)
    assert world.interactions == 0 and world.episode == 0


def test_config_validation():
    with pytest.raises(ValueError, match="mode must be one of"):
        WorldConfig(mode="bandit").validate()
    with pytest.raises(ValueError, match="max_force"):
        WorldConfig(max_force=-1).validate()


def test_reset_jitter_draws_a_layout_per_episode_from_the_seed_alone():
    cfg = dict(reset_jitter=0.03, reset_seed=7)
    w = World(load_scene("three_objects"), WorldConfig(**cfg))
    p0, _ = w.state()
    assert np.array_equal(p0, w.initial_position), "the first episode is the scene file's layout"
    layouts = []
    for k in range(5):
        w.push(k % 3, [400.0, 0.0, 0.0])
        p, v = w.state()
        assert np.array_equal(p, w.reset_layout(k + 1)) and not np.any(v), "episode k+1 rests at its layout"
        off = p - w.initial_position
        assert np.all(np.abs(off[:, :2]) <= 0.03) and np.all(off[:, 2] == 0.0)
        gaps = np.linalg.norm(p[:, None, :2] - p[None, :, :2], axis=-1) - w.radii[:, None] - w.radii[None]
        assert gaps[np.triu_indices(3, 1)].min() >= 0.005
        layouts.append(p)
    assert len({x.tobytes() for x in layouts}) == 5, "each reset a new layout"
    # Episode k's layout depends on (seed, k) only: another world, other pushes, the same layouts ...
    u = World(load_scene("three_objects"), WorldConfig(**cfg))
    u.push(2, [0.0, -400.0, 300.0])
    assert np.array_equal(u.state()[0], layouts[0])
    # ... and another seed other ones; jitter 0 is the paper's fixed layout.
    assert not np.array_equal(World(load_scene("three_objects"), WorldConfig(reset_jitter=0.03, reset_seed=8))
                              .reset_layout(1), layouts[0])
    for x in (w, u):
        x.close()


def test_reset_jitter_pushes_move_the_spheres_from_their_new_places():
    """A push after a jittered reset acts on the sphere where it now rests: a lone push gives the
    same displacement as on the scene file's layout, from the new place."""
    w = World(load_scene("three_objects"), WorldConfig(reset_jitter=0.05, reset_seed=1))
    ref = World(load_scene("three_objects"))
    w.push(0, [0.0, 0.0, 0.0])  # to episode 1
    r = w.push(1, [0.0, 0.0, 400.0])  # straight up: no contact with anyone
    q = ref.push(1, [0.0, 0.0, 400.0])
    assert not np.array_equal(r.before_position, q.before_position)
    np.testing.assert_allclose(r.after_position[1] - r.before_position[1],
                               q.after_position[1] - q.before_position[1], atol=1e-4)
    w.close()
    ref.close()


def test_a_world_begun_at_episode_k_counts_on_from_it_with_that_layout():
    """What a restarted simulator does (begin_episode): it rests where an uninterrupted world rests in
    episode k, counts on from k, and its pushes are those of the uninterrupted world."""
    cfg = WorldConfig(reset_jitter=0.03, reset_seed=7)
    a, b = World(load_scene("three_objects"), cfg), World(load_scene("three_objects"), cfg)
    for _ in range(4):
        a.push(0, [400.0, 0.0, 0.0])  # a: episode 4
    b.begin_episode(4)
    assert b.episode == 4 and np.array_equal(b.state()[0], a.state()[0])
    for k in range(3):
        ra, rb = a.push(k, [0.0, 300.0, 100.0]), b.push(k, [0.0, 300.0, 100.0])
        assert ra.episode == rb.episode == 4 + k
        assert np.array_equal(ra.after_position, rb.after_position)
        assert np.array_equal(ra.after_velocity, rb.after_velocity)
    b.begin_episode(0)  # episode 0 is the scene's layout, with or without the jitter
    assert b.episode == 0 and np.array_equal(b.state()[0], b.initial_position)
    plain = World(load_scene("three_objects"))  # no jitter: every episode is the scene's layout
    plain.begin_episode(9)
    assert plain.episode == 9 and np.array_equal(plain.state()[0], plain.initial_position)
    for bad in (-1, 2.0, True, "3"):
        with pytest.raises(ValueError, match="episode must be an integer >= 0"):
            plain.begin_episode(bad)
    for w in (a, b, plain):
        w.close()


def test_a_world_continued_at_frame_f_keeps_its_time_going_and_its_physics_unchanged():
    """What a restarted simulator does with its predecessor's frame (continue_time): sim_time goes on from
    it; the pushes are the same physics (time is a count, not a state of the simulation)."""
    a, b = World(load_scene("three_objects")), World(load_scene("three_objects"))
    for _ in range(5):
        a.push(1, [0.0, 200.0, 0.0])
    b.continue_time(a.frame)
    assert b.frame == a.frame == 5 and b.sim_time == a.sim_time > 0
    ra, rb = a.push(0, [300.0, 0.0, 0.0]), b.push(0, [300.0, 0.0, 0.0])
    assert ra.sim_time == rb.sim_time == 6 * a.config.steps_per_frame * a.config.time_step
    assert np.array_equal(ra.after_position, rb.after_position)
    for bad in (-1, 2.0, True, "3"):
        with pytest.raises(ValueError, match="frame must be an integer >= 0"):
            b.continue_time(bad)
    a.close()
    b.close()


def test_reset_jitter_validation():
    for bad in (-0.01, 0.6, float("nan"), "0.03"):
        with pytest.raises(ValueError, match="reset_jitter must be a number in"):
            WorldConfig(reset_jitter=bad).validate()
    for bad in (-1, 1.5, True):
        with pytest.raises(ValueError, match="reset_seed"):
            WorldConfig(reset_seed=bad).validate()
    # Too few layouts keep the gaps (two spheres that touch, jittered by 1 mm: none does): refused when
    # the world is built, with what to do, not at some reset of a long run.
    touching = parse_scene("touching", {"objects": [
        {"position": [0.0, 0.0], "radius": 0.05, "mass": 0.3},
        {"position": [0.1, 0.0], "radius": 0.05, "mass": 0.3}]})
    with pytest.raises(ValueError, match="of the layouts of scene 'touching' keep every gap.*smaller jitter"):
        World(touching, WorldConfig(reset_jitter=0.001))
    World(touching, WorldConfig(reset_jitter=0.05)).close()  # room enough
