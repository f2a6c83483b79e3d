"""core.physics.free_flight's `damping`: pybullet's velocity damping (btMultiBody's -m v (k1 + k2 |v|) and the
like torque, k1 = k2 = 0.04), checked against the simulator itself on spheres that meet nothing."""
import numpy as np
import pytest

from intuphys_agent import evaluation as ev
from intuphys_agent.core.physics import DAMPING, free_flight, rolling_spin
from intuphys_sim.scenes import load_scene

FRAMES = 45


@pytest.fixture(scope="module")
def lone_spheres():
    """Three spheres a metre apart across y, each on its own line along x (they never meet in 45 frames):
    one rolling, one sliding without spin, one at rest and pushed; and pybullet's 45 frames of them."""
    scene = load_scene("three_objects")
    r = np.array([o.radius for o in scene.objects])
    m = np.array([o.mass for o in scene.objects])
    pos = np.array([[0.0, -1.0, r[0]], [0.0, 0.0, r[1]], [0.0, 1.0, r[2]]])[None]  # [1, 3, 3] m
    vel = np.array([[1.5, 0.3, 0.0], [-2.0, 0.0, 0.0], [0.0, 0.0, 0.0]])[None]  # [1, 3, 3] m/s
    spin = np.zeros_like(vel)
    spin[0, 0] = rolling_spin(vel[0, :1], r[:1])[0]  # sphere 0 rolls without slip, sphere 1 slides
    forces = np.zeros_like(vel)
    forces[0, 2] = [300.0, -120.0, 0.0]  # N, in the first step: sphere 2 slides, then rolls
    true_p, true_v, _ = ev.pybullet_frames("three_objects", pos, vel, spin, forces, FRAMES)  # [1, T, 3, 3]
    return pos[0], vel[0], spin[0], forces[0], r, m, true_p[0], true_v[0]


def _rollout(pos, vel, spin, forces, r, m, damping):
    roll = ev.spin_to_roll(spin, r)  # [3, 2] m/s
    ps, vs = [], []
    for t in range(FRAMES):
        pos, vel, roll = free_flight(pos, vel, forces if t == 0 else 0.0, r, m, roll=roll, return_roll=True,
                                     damping=damping)
        ps.append(pos)
        vs.append(vel)
    return np.array(ps), np.array(vs)  # [T, 3, 3] each


def test_damping_repeats_pybullet_on_lone_spheres(lone_spheres):
    pos, vel, spin, forces, r, m, true_p, true_v = lone_spheres
    p, v = _rollout(pos, vel, spin, forces, r, m, DAMPING)
    # horizontal motion to a few micrometres (started at z = r, pybullet's contact settles into the plane in
    # the first steps, which shifts a sliding sphere's normal impulse, and so its friction, a little;
    # from pybullet's own resting height it is 1e-8 m); z only to that sink. Without damping: 0.1 m and more.
    np.testing.assert_allclose(p[..., :2], true_p[..., :2], rtol=0, atol=1e-5)
    np.testing.assert_allclose(v[..., :2], true_v[..., :2], rtol=0, atol=1e-5)
    assert np.abs(p[..., 2] - true_p[..., 2]).max() < 1e-3
    assert np.abs(true_p[-1, :, 0] - pos[:, 0]).min() > 0.5  # every sphere travelled: the check has teeth


def test_without_damping_the_free_flight_outruns_pybullet(lone_spheres):
    pos, vel, spin, forces, r, m, true_p, true_v = lone_spheres
    p, _ = _rollout(pos, vel, spin, forces, r, m, 0.0)
    ahead = np.abs(p[-1, :, 0] - pos[:, 0]) - np.abs(true_p[-1, :, 0] - pos[:, 0])  # [3] m
    assert np.all(ahead > 0.05), ahead  # each sphere goes farther than pybullet lets it


def test_no_damping_is_the_old_model_to_the_bit_and_resting_spheres_stay():
    rng = np.random.default_rng(0)
    pos = np.c_[rng.uniform(-1, 1, (5, 2)), np.full(5, 0.05)]
    vel = np.c_[rng.uniform(-2, 2, (5, 2)), np.zeros(5)]
    r, m = np.full(5, 0.05), np.full(5, 0.5)
    for spin in ("rolling", "none"):
        a = free_flight(pos, vel, 0.0, r, m, 3, spin=spin)
        b = free_flight(pos, vel, 0.0, r, m, 3, spin=spin, damping=0.0)
        for x, y in zip(a, b):
            assert np.array_equal(x, y)
    rest = np.zeros_like(vel)
    p, v = free_flight(pos, rest, 0.0, r, m, 3, damping=DAMPING)
    np.testing.assert_array_equal(p[:, :2], pos[:, :2])
    np.testing.assert_array_equal(v[:, :2], 0.0)


@pytest.mark.parametrize("prior_spin", ["carried", "rolling"])
def test_prior_damping_gives_the_predictor_the_damped_prior(lone_spheres, prior_spin):
    from intuphys_agent.core.config import PredictorConfig
    from intuphys_agent.core.features import Featurizer
    from intuphys_agent.core.predictor import Predictor

    pos, vel, spin, forces, r, m, true_p, true_v = lone_spheres
    fz = Featurizer(pos, r, m)
    damped = Predictor(fz, PredictorConfig(prior_damping=True, prior_spin=prior_spin))
    plain = Predictor(fz, PredictorConfig(prior_spin=prior_spin))
    roll = ev.spin_to_roll(spin, r) if prior_spin == "carried" else None
    dp, dv = damped._prior(pos, vel, forces, roll=roll)
    kw = {"roll": roll} if roll is not None else {"spin": prior_spin}
    want_p, want_v = free_flight(pos, vel, forces, r, m, damping=DAMPING, **kw)
    np.testing.assert_array_equal(dp, want_p - pos)
    np.testing.assert_array_equal(dv, want_v - vel)
    pp, _ = plain._prior(pos, vel, forces, roll=roll)
    assert np.abs(pp - dp)[:, :2].max() > 1e-4  # the default prior is the undamped one
    if prior_spin == "carried":  # and with the spin it carries, the damped prior is pybullet's frame 1
        np.testing.assert_allclose((pos + dp)[:, :2], true_p[0, :, :2], rtol=0, atol=1e-5)  # as above
