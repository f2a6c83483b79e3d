"""PredictorConfig.prior_spin 'carried': the free-flight prior keeps a spin state from frame to frame, through a
rollout and through the stored transitions of an episode (core.physics.free_flight's `roll`, Predictor.rollout,
PredictorRole.start_spin / store / with_spins)."""
import numpy as np
import pytest
import torch

from intuphys_agent import evaluation as ev
from intuphys_agent.core import AgentConfig, Featurizer, Predictor, PredictorConfig, as_batch
from intuphys_agent.core.physics import free_flight
from intuphys_agent.core.roles import PredictorRole
from intuphys_sim.scenes import load_scene
from intuphys_sim.world import NON_STATIONARY, WorldConfig


class _Scene:
    """The 3-object scene's arrays, as the World builds them."""

    def __init__(self, name="three_objects"):
        with ev.MultiPushWorld(load_scene(name), WorldConfig(mode=NON_STATIONARY)) as w:
            self.initial_position, self.radii, self.masses = w.initial_position.copy(), w.radii.copy(), w.masses.copy()


def _silent(p: Predictor) -> Predictor:
    for dec in (p.net.pos_decoder, p.net.vel_decoder):  # outputs exactly 0: the prediction is the prior's
        torch.nn.init.zeros_(dec.g.rest[-1].weight)
        torch.nn.init.zeros_(dec.g.rest[-1].bias)
    return p


def _moving(scene, speed=2.0):
    pos = scene.initial_position.copy()
    vel = np.zeros_like(pos)
    away = pos[0, :2] - pos[1:, :2].mean(0)
    vel[0, :2] = speed * away / np.linalg.norm(away)  # sphere 0 away from the other two, sliding (no spin)
    return pos, vel


def test_free_flight_roll_is_the_spin_and_carries_over_frames():
    scene = _Scene()
    r, m = scene.radii, scene.masses
    pos, vel = _moving(scene)
    # roll = v_xy is 'rolling', roll = 0 is 'none'
    for spin, roll in (("rolling", vel[:, :2]), ("none", np.zeros((3, 2)))):
        for a, b in zip(free_flight(pos, vel, 0.0, r, m, 2, spin=spin), free_flight(pos, vel, 0.0, r, m, 2, roll=roll)):
            np.testing.assert_array_equal(a, b)
    # ten frames in one call are ten calls of one frame that pass the spin on, and not ten that start over
    p1, v1 = free_flight(pos, vel, 0.0, r, m, 10, spin="none")
    p, v, roll = pos, vel, np.zeros((3, 2))
    for _ in range(10):
        p, v, roll = free_flight(p, v, 0.0, r, m, 1, roll=roll, return_roll=True)
    np.testing.assert_allclose(p, p1, atol=1e-12)
    np.testing.assert_allclose(v, v1, atol=1e-12)
    restarted = pos, vel
    for _ in range(10):
        restarted = free_flight(*restarted, 0.0, r, m, 1, spin="none")
    assert np.linalg.norm(restarted[0][0] - p1[0]) > 0.01  # slowed as if sliding in every frame
    # a sphere that has come to roll keeps its speed: its spin says so
    p, v, roll = free_flight(pos, vel, 0.0, r, m, 30, roll=np.zeros((3, 2)), return_roll=True)
    np.testing.assert_allclose(roll[0], v[0, :2], atol=1e-9)


def test_the_carried_spin_follows_pybullets():
    """Sphere 0 slides away at 2 m/s without spin, 12 frames in pybullet: it spins up and rolls from about
    the 7th frame. The carried spin (as the velocity it would roll at) follows pybullet's angular velocity
    within 0.15 m/s in every frame (pybullet's rolling drag slows it after it rolls), and it says 'rolling'
    when pybullet's sphere rolls. The positions are the free-flight model's, whose friction is a few percent
    weaker than pybullet's and which leaves out pybullet's rolling drag: the residual the network learns."""
    scene = _Scene()
    pos, vel = _moving(scene)
    true_roll, true_v = [], []
    with ev.MultiPushWorld(load_scene("three_objects"), WorldConfig(mode=NON_STATIONARY)) as w:
        w.set_state(pos, vel, np.zeros_like(vel))
        for _ in range(12):
            true_v.append(w.frame_with_contacts()[1][0, :2])
            om = w.spins()[0]
            true_roll.append(np.array([om[1], -om[0]]) * scene.radii[0])  # v = w x (r z) of a rolling sphere
    fz = Featurizer(scene.initial_position, scene.radii, scene.masses)
    torch.manual_seed(0)
    p = _silent(Predictor(fz, PredictorConfig(prior_spin="carried")))
    traj, traj_v = p.rollout(pos, vel, np.zeros_like(pos), 12)  # [T, N, 3] each
    np.testing.assert_array_equal(traj[-1], p.predict(pos, vel, np.zeros_like(pos), 12)[0])
    q, qv, roll = pos, vel, np.zeros((3, 2))
    for t in range(12):
        q, qv, roll = free_flight(q, qv, 0.0, scene.radii, scene.masses, roll=roll, return_roll=True)
        np.testing.assert_allclose(traj[t], q, atol=1e-9)  # the silent network's rollout is the carried prior
        assert np.linalg.norm(roll[0] - true_roll[t]) < 0.15, (t, roll[0], true_roll[t])
        rolls = (np.linalg.norm(true_v[t] - true_roll[t]) < 1e-3, np.linalg.norm(qv[0, :2] - roll[0]) < 1e-3)
        if t < 5 or t > 6:  # the two start to roll in the 7th frame, pybullet's sphere at its end
            assert rolls == (t > 6, t > 6), (t, rolls)
    assert np.linalg.norm(true_v[0] - true_roll[0]) > 1.0  # it did slide at first
    assert np.linalg.norm(traj[-1, 0] - q[0]) < 1e-9


def test_the_role_carries_the_spin_through_an_episode_and_not_across_a_reset():
    scene = _Scene()
    m = scene.masses
    cfg = AgentConfig.from_dict({"mode": "non_stationary", "action_set": "9", "predictor.prior_spin": "carried",
                                 "buffers.prediction_capacity": 16})
    role = PredictorRole(cfg, scene.initial_position, scene.radii, m)
    assert role.buffer.before_roll is not None
    p0, v0 = scene.initial_position.copy(), np.zeros((3, 3))
    f = np.array([300.0, 0.0, 0.0])
    # an episode: push sphere 0, then sphere 1 from the state it left; then a transition from elsewhere
    p1, v1 = free_flight(p0, v0, np.array([f, [0, 0, 0], [0, 0, 0]]), scene.radii, m)
    p2, v2 = free_flight(p1, v1, 0.0, scene.radii, m)
    steps = [(p0, v0, p1, v1, 0, 1, f), (p1, v1, p2, v2, 1, 0, np.zeros(3)), (p0 + 0.01, v0, p1, v1, 0, 1, f)]
    for s in steps:
        role.store(*s)
    b = role.buffer.get(np.arange(3))
    np.testing.assert_array_equal(b.before_roll[0], 0.0)  # a resting state: no history, no spin
    want = role.predictor.next_roll(as_batch(*steps[0], np.zeros((3, 2))))[0]
    assert abs(want[0, 0]) > 0.1  # the pushed sphere left the frame spinning, not yet rolling (slower than v)
    assert 0 < want[0, 0] < v1[0, 0]
    np.testing.assert_allclose(b.before_roll[1], want, rtol=1e-6)  # float32 in the buffer
    np.testing.assert_array_equal(b.before_roll[2], 0.0)  # a state no stored transition ended in
    assert role.start_spin(p2, v2) is not None and np.abs(role.start_spin(p2, v2)).max() > 0
    # a replay of the same sequence gives the same spins, and leaves the role's memory alone
    seq = as_batch(*(np.stack([s[k] for s in steps]) for k in range(7)))
    again = role.with_spins(seq)
    np.testing.assert_allclose(again.before_roll, b.before_roll, rtol=1e-6)
    # a checkpoint keeps the memory: a resumed episode continues with its spin
    state = role.state_dict()
    other = PredictorRole(cfg, scene.initial_position, scene.radii, m)
    other.load_state_dict(state)
    np.testing.assert_array_equal(other.start_spin(p2, v2), role.start_spin(p2, v2))
    np.testing.assert_array_equal(other.buffer.get(np.arange(3)).before_roll, b.before_roll)


def test_without_carried_nothing_is_kept():
    scene = _Scene()
    cfg = AgentConfig.from_dict({"predictor.prior_spin": "rolling", "buffers.prediction_capacity": 4})
    role = PredictorRole(cfg, scene.initial_position, scene.radii, scene.masses)
    assert role.buffer.before_roll is None and role.start_spin(scene.initial_position, np.zeros((3, 3))) is None
    assert role.buffer.get(np.arange(1)).before_roll is None


def test_carried_training_uses_the_stored_spin():
    """The loss of a transition that continues an episode depends on the spin it starts with: the prior it is
    measured against is the carried one."""
    scene = _Scene()
    m = scene.masses
    fz = Featurizer(scene.initial_position, scene.radii, m)
    torch.manual_seed(0)
    p = _silent(Predictor(fz, PredictorConfig(prior_spin="carried")))
    pos, vel = _moving(scene)
    after = free_flight(pos, vel, 0.0, scene.radii, m, roll=vel[:, :2])  # the truth: sphere 0 rolls
    b = as_batch(pos, vel, *after, 0, 1, np.zeros(3))
    rolling = p.loss(b._replace(before_roll=vel[None, :, :2]))
    sliding = p.loss(b)  # no spin given: none
    assert rolling.pos_err[0] < 1e-6 and sliding.pos_err[0] > 1e-4


@pytest.mark.parametrize("mode", ["stationary", "non_stationary"])
def test_carried_is_rolling_exactly_in_the_stationary_problem_and_not_beyond(mode):
    """Every stationary transition starts at rest, where spheres have no spin whatever the option: the same
    losses to the bit, so Table 1 cannot change. In the non-stationary problem the losses differ."""
    from intuphys_agent.core import Agent, run_loop
    from intuphys_sim.world import World

    losses = {}
    for spin in ("rolling", "carried"):
        cfg = AgentConfig.from_dict({"mode": mode, "action_set": "9", "seed": 3, "predictor.prior_spin": spin,
                                     "predictor.batch_size": 32, "dqn.batch_size": 32,
                                     "buffers.prediction_capacity": 256, "buffers.actor_capacity": 256})
        world = World(load_scene("three_objects"), WorldConfig(mode=cfg.mode, max_force=cfg.max_force))
        agent = Agent(cfg, world.initial_position, world.radii, world.masses)
        got = []
        run_loop(world, agent, 40, False, lambda info: got.append((info.loss, info.choice)))
        world.close()
        losses[spin] = got
    if mode == "stationary":
        assert losses["rolling"] == losses["carried"]
    else:
        assert [c for _, c in losses["rolling"]][:1] == [c for _, c in losses["carried"]][:1]
        assert [x for x, _ in losses["rolling"]] != [x for x, _ in losses["carried"]]


def test_the_default_carries_and_the_paper_preset_does_not():
    from intuphys_agent.core.presets import preset_overrides

    scene = _Scene()
    fz = Featurizer(scene.initial_position, scene.radii, scene.masses)
    assert Predictor(fz, AgentConfig().predictor).carries_spin  # by measurement: the README's carried spin
    paper = AgentConfig.from_dict(preset_overrides("paper")).predictor
    assert paper.prior == "none" and paper.contact == "none" and not Predictor(fz, paper).carries_spin
