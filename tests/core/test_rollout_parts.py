"""evaluation.rollout_parts: where a non-stationary rollout's error comes from, the push's frame or the frames
after it (benchmarks/bench_hidden_spin.py gives what exact physics without the start spin makes)."""
import numpy as np
import pytest

from intuphys_agent import evaluation as ev
from intuphys_agent.core.physics import rolling_spin


@pytest.fixture(scope="module")
def cases():
    return ev.nonstationary_cases("three_objects", count=4, seed=3, horizon=45)


class Truth:
    """A core-Predictor-like rollout that returns pybullet's frames of the case it starts from (looked up by
    its start state), from the start (push) or from frame 1 (no push, carrying a given spin)."""

    def __init__(self, cases, first_frame_offset=0.0):
        self.cases, self.offset, self.rolls = cases, first_frame_offset, []

    def rollout(self, pos, vel, forces, frames=1, roll=None):
        c = self.cases
        if np.array_equal(pos, c.start_pos):
            p, v = c.true_pos[:, :frames].copy(), c.true_vel[:, :frames].copy()
            p[:, 0, :, 0] += self.offset  # the push's frame off by `offset` m in x
            return p, v
        assert np.array_equal(pos, c.true_pos[:, 0]) and not np.any(forces)
        self.rolls.append(roll)
        return c.true_pos[:, 1:1 + frames].copy(), c.true_vel[:, 1:1 + frames].copy()


def test_pybullet_frames_repeat_the_ground_truth_from_a_case_start(cases):
    p, v, s = ev.pybullet_frames(cases.scene, cases.start_pos, cases.start_vel, cases.start_spin, cases.forces, 45)
    # to rounding: set_state turns each sphere to the identity orientation, which pybullet's sums see
    np.testing.assert_allclose(p, cases.true_pos, rtol=0, atol=1e-12)
    np.testing.assert_allclose(v, cases.true_vel, rtol=0, atol=1e-11)
    assert s.shape == p.shape and np.any(s != 0)


def test_spin_to_roll_inverts_rolling_spin():
    rng = np.random.default_rng(0)
    vel, radii = rng.normal(size=(5, 3, 3)), np.array([0.05, 0.075, 0.05])
    np.testing.assert_allclose(ev.spin_to_roll(rolling_spin(vel, radii), radii), vel[..., :2], atol=1e-12)


def test_exact_parts_score_zero(cases):
    truth = Truth(cases)
    parts = ev.rollout_parts(truth, cases)
    assert parts["horizons"] == list(ev.HORIZONS)
    assert parts["first_frame_only_pos_err_m"][0] == 0.0
    assert max(parts["first_frame_only_pos_err_m"]) < 1e-12  # pybullet continued from the true frame 1
    assert parts["after_first_frame_pos_err_m"] == [0.0] * 7
    _, _, spin = ev.pybullet_frames(cases.scene, cases.start_pos, cases.start_vel, cases.start_spin, cases.forces, 1)
    np.testing.assert_array_equal(truth.rolls[0], ev.spin_to_roll(spin[:, 0], cases.radii))  # pybullet's spin


def test_a_first_frame_error_is_the_first_frame_parts_alone(cases):
    parts = ev.rollout_parts(Truth(cases, first_frame_offset=0.002), cases)
    first = parts["first_frame_only_pos_err_m"]
    assert first[0] == pytest.approx(0.002)  # every sphere 2 mm off at frame 1
    assert all(e > 0 for e in first)  # and pybullet carries it on
    assert parts["after_first_frame_pos_err_m"] == [0.0] * 7  # the later frames are exact
