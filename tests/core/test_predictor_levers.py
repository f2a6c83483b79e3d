"""Issue 10, part 2: the predictor options (PredictorConfig.prior, reach, frame, contact, ...) do what their
docstrings say; prior 'none' leaves the predictor as it was before it existed."""
import numpy as np
import pytest
import torch

from intuphys_agent import evaluation as ev
from intuphys_agent.core import AgentConfig, Featurizer, Predictor, PredictorConfig, as_batch
from intuphys_agent.core.physics import free_flight
from intuphys_sim.scenes import load_scene


def _set(scene, kind="box", count=12, seed=0):
    return ev.force_sets(scene, count=count, seed=seed, kinds=(kind,))[kind][0]


def _predictor(s, **cfg):
    torch.manual_seed(0)
    return Predictor(Featurizer(s.initial_position, s.radii, s.masses), PredictorConfig(**cfg))


def _batch(s, relation_offset=1):
    n = len(s.radii)
    return as_batch(s.before_pos, s.before_vel, s.after_pos, s.after_vel, s.focus, (s.focus + relation_offset) % n,
                    s.forces[np.arange(len(s)), s.focus])


def test_defaults():
    c = AgentConfig().predictor
    assert c.prior == "free_flight"  # the prior: chosen by measurement (docs/research/transfer-prior.md)
    # contact, spin: by measurement too
    assert c.contact == "sweep" and c.prior_spin == "carried" and c.frame == "world"
    for bad in ({"prior": "newton"}, {"frame": "flip"}):
        with pytest.raises(ValueError):
            PredictorConfig(**bad).validate()


def test_free_flight_prior_with_a_silent_network_is_the_free_flight_model():
    s = _set("three_objects", "magnitude", 20)
    p = _predictor(s, prior="free_flight", prior_spin="rolling")
    for dec in (p.net.pos_decoder, p.net.vel_decoder):  # outputs exactly 0
        torch.nn.init.zeros_(dec.g.rest[-1].weight)
        torch.nn.init.zeros_(dec.g.rest[-1].bias)
    pos, vel = p.predict(s.before_pos, s.before_vel, s.forces, frames=3)
    fpos, fvel = free_flight(s.before_pos, s.before_vel, s.forces, s.radii, s.masses, frames=1)
    for _ in range(2):  # 'rolling': every frame starts again without slip
        fpos, fvel = free_flight(fpos, fvel, 0.0, s.radii, s.masses, frames=1)
    assert np.allclose(pos, fpos, atol=1e-12) and np.allclose(vel, fvel, atol=1e-12)
    carried = _predictor(s, prior="free_flight")  # the default: the spin goes on, from none at the start
    carried.net.load_state_dict(p.net.state_dict())
    cpos, cvel = carried.predict(s.before_pos, s.before_vel, s.forces, frames=3)
    fpos, fvel = free_flight(s.before_pos, s.before_vel, s.forces, s.radii, s.masses, frames=3, spin="none")
    assert np.allclose(cpos, fpos, atol=1e-12) and np.allclose(cvel, fvel, atol=1e-12)
    # and its loss is the free-flight model's error (the residual it would learn)
    info = p.loss(_batch(s))
    b = _batch(s)
    idx = np.arange(len(s))
    pp, pv = free_flight(s.before_pos, s.before_vel, s.forces, s.radii, s.masses)
    want = (np.linalg.norm(pp[idx, b.focus] - s.after_pos[idx, b.focus], axis=-1)
            + np.linalg.norm(pp[idx, b.relation] - s.after_pos[idx, b.relation], axis=-1)) / 2
    assert np.allclose(info.pos_err, want, atol=1e-6)


@pytest.mark.parametrize("spin", ["rolling", "none"])
def test_free_flight_follows_pybullet_for_a_rolling_and_a_sliding_sphere(spin):
    """A sphere moving away from the others at 2 m/s, started rolling or not spinning, for 5 frames: the
    prior with the same spin is less than half as far from pybullet as the prior with the other (pybullet
    also slows a rolling sphere, by about 0.006 v^2 [m/s] a frame, which the prior leaves to the network:
    11 mm after 5 frames); both are the same for spheres at rest (the stationary problem)."""
    from intuphys_agent.core.physics import rolling_spin
    from intuphys_sim.world import NON_STATIONARY, WorldConfig

    scene = load_scene("three_objects")
    with ev.MultiPushWorld(scene, WorldConfig(mode=NON_STATIONARY)) as w:
        pos, vel = w.state()
        away = pos[0, :2] - pos[1:, :2].mean(0)
        vel[0, :2] = 2.0 * away / np.linalg.norm(away)  # 2 m/s, away from the other two
        spins = rolling_spin(vel, w.radii) if spin == "rolling" else np.zeros_like(vel)
        w.set_state(pos, vel, spins)
        for _ in range(5):
            true_p = w.frame_with_contacts()[0]
    other = {"rolling": "none", "none": "rolling"}[spin]
    same = free_flight(pos, vel, 0.0, w.radii, w.masses, frames=5, spin=spin)[0]
    wrong = free_flight(pos, vel, 0.0, w.radii, w.masses, frames=5, spin=other)[0]
    assert np.linalg.norm(same[0] - true_p[0]) < 0.5 * np.linalg.norm(wrong[0] - true_p[0])
    assert np.linalg.norm(wrong[0] - true_p[0]) > 0.02
    rest = np.zeros_like(vel)
    for a, b in zip(free_flight(pos, rest, 0.0, w.radii, w.masses, spin=spin),
                    free_flight(pos, rest, 0.0, w.radii, w.masses, spin=other)):
        np.testing.assert_array_equal(a, b)


# --------------------------------------------------------------------------- PredictorConfig.reach
def _far_scene(s, extra=1, distance=3.0):
    """Scene s plus `extra` spheres `distance` m away along x (copies of sphere 0's radius and mass)."""
    far = np.array([[distance + 0.6 * k, 0.0, s.initial_position[0, 2]] for k in range(extra)])
    return (np.concatenate([s.initial_position, far]), np.concatenate([s.radii, s.radii[:1].repeat(extra)]),
            np.concatenate([s.masses, s.masses[:1].repeat(extra)]))


@pytest.mark.parametrize("extra", [1, 5])
def test_reach_a_far_sphere_changes_nothing(extra):
    """With reach, a predictor's weights on a scene with far spheres added predict the near ones exactly as
    on the scene alone (the sums over partners do not see them); without reach they do change."""
    s = _set("three_objects", "magnitude", 8)
    pos0, radii, masses = _far_scene(s, extra)
    for reach, same in ((0.23, True), (0.0, False)):
        p = _predictor(s, reach=reach)
        big = ev.predictor_for_scene(p, pos0, radii, masses)
        n = len(s.radii)
        forces = np.concatenate([s.forces, np.zeros((len(s), extra, 3))], axis=1)
        pos = np.concatenate([s.before_pos, np.broadcast_to(pos0[n:], (len(s), extra, 3))], axis=1)
        vel = np.concatenate([s.before_vel, np.zeros((len(s), extra, 3))], axis=1)
        a = p.predict(s.before_pos, s.before_vel, s.forces)
        b = big.predict(pos, vel, forces)
        for x, y in zip(a, b):
            assert np.allclose(x, y[:, :n], atol=1e-6) == same
        if reach:  # a far sphere, at rest and not pushed, is the prior's: it stays where it lies
            np.testing.assert_allclose(b[0][:, n:], pos[:, n:], atol=1e-9)


def test_reach_covering_every_pair_is_bitwise_the_unmasked_network():
    """On the 3-object scene at rest every pair is within 0.23 m: training and losses are those of reach 0,
    to the bit (so the 3-object agent, and its Table 1 counts, are unchanged)."""
    s = _set("three_objects", "magnitude", 16)
    out = []
    for reach in (0.0, 0.23):
        p = _predictor(s, reach=reach)
        b = _batch(s)
        losses = [p.train_step(b) for _ in range(3)]
        out.append((losses, p.loss(b).loss, p.predict(s.before_pos, s.before_vel, s.forces)[1]))
    assert out[0][0] == out[1][0]
    np.testing.assert_array_equal(out[0][1], out[1][1])
    np.testing.assert_array_equal(out[0][2], out[1][2])


def test_reach_mask_counts_speed_and_needs_the_prior():
    from intuphys_agent.core.features import PairIndex, pair_mask

    pairs = PairIndex(2)
    pos = np.array([[[0.0, 0.0, 0.05], [0.5, 0.0, 0.05]]])  # gap 0.4 m between 0.05 m spheres
    still = np.zeros_like(pos)
    assert pair_mask(pos, still, np.array([0.05, 0.05]), pairs, 0.23, 1 / 30).sum() == 0
    fast = still.copy()
    fast[0, 0, 0] = 6.0  # 0.2 m in a frame: the gap left is 0.2 <= 0.23
    assert pair_mask(pos, fast, np.array([0.05, 0.05]), pairs, 0.23, 1 / 30).tolist() == [[[1.0], [1.0]]]
    with pytest.raises(ValueError, match="reach .* needs prior 'free_flight'"):
        PredictorConfig(reach=0.2, prior="none").validate()
    with pytest.raises(ValueError):
        PredictorConfig(reach=-1.0).validate()


# --------------------------------------------------------------------------- PredictorConfig.frame
def _turned(s, angle_deg, centre=(0.3, -0.2), mirror=False):
    """Scene s turned by angle_deg about a vertical axis through `centre` (after mirroring it, y -> -y
    about that centre, if `mirror`), states and forces with it."""
    c, sn = np.cos(np.radians(angle_deg)), np.sin(np.radians(angle_deg))
    rot = np.array([[c, -sn, 0.0], [sn, c, 0.0], [0.0, 0.0, 1.0]])
    if mirror:
        rot = rot @ np.diag([1.0, -1.0, 1.0])
    o = np.array([*centre, 0.0])
    turn_p = lambda x: (np.asarray(x) - o) @ rot.T + o  # noqa: E731
    turn_v = lambda x: np.asarray(x) @ rot.T  # noqa: E731
    return rot, turn_p, turn_v


def _transformed_prediction_matches(frame, angle, mirror, vel_seed, contact="none"):
    """A predictor of `frame` (untrained weights, so the network's own terms are far from zero, then two
    training steps) on a scene and on the scene turned by `angle` (mirrored first if `mirror`), moving
    spheres too: is the prediction of the transformed scene the transformed prediction?"""
    s = _set("three_objects", "magnitude", 10)
    _, turn_p, turn_v = _turned(s, angle, mirror=mirror)
    vel = np.random.default_rng(vel_seed).normal(0, 0.5, s.before_vel.shape)  # velocities turn with the scene
    p = _predictor(s, frame=frame, reach=0.23, contact=contact)
    for _ in range(2):
        p.train_step(_batch(s))
    q = Predictor(Featurizer(turn_p(s.initial_position), s.radii, s.masses), p.config)
    q.net.load_state_dict(p.net.state_dict())
    a_pos, a_vel = p.predict(s.before_pos, vel, s.forces, frames=2)
    b_pos, b_vel = q.predict(turn_p(s.before_pos), turn_v(vel), turn_v(s.forces), frames=2)
    assert not np.allclose(a_pos, s.before_pos, atol=1e-3)  # the spheres do move: not a trivial match
    return np.allclose(turn_p(a_pos), b_pos, atol=2e-5) and np.allclose(turn_v(a_vel), b_vel, atol=2e-4)


@pytest.mark.parametrize("angle", [37.0, 90.0, 215.0])
@pytest.mark.parametrize("frame, equal", [("pair", True), ("pair_mirror", True), ("world", False)])
def test_pair_frame_a_turned_scene_gives_the_turned_prediction(angle, frame, equal):
    assert _transformed_prediction_matches(frame, angle, mirror=False, vel_seed=3) == equal


@pytest.mark.parametrize("angle", [0.0, 37.0, 215.0])
@pytest.mark.parametrize("frame, equal", [("pair_mirror", True), ("pair", False), ("world", False)])
def test_pair_mirror_a_mirrored_scene_gives_the_mirrored_prediction(angle, frame, equal):
    """Mirrored about a vertical plane (and turned): only 'pair_mirror' gives the mirrored prediction."""
    assert _transformed_prediction_matches(frame, angle, mirror=True, vel_seed=4) == equal


@pytest.mark.parametrize("angle, mirror", [(37.0, False), (215.0, False), (0.0, True), (37.0, True)])
def test_contact_features_keep_pair_mirror_exact(angle, mirror):
    """The contact features are distances and dot products: with them 'pair_mirror' still gives the
    turned and mirrored prediction exactly (and 'world' still does not)."""
    assert _transformed_prediction_matches("pair_mirror", angle, mirror, vel_seed=5, contact="sweep")
    assert not _transformed_prediction_matches("world", angle, mirror, vel_seed=5, contact="sweep")


def _contact(pos, motion, radii, objects):
    from intuphys_agent.core.features import PairIndex, contact_features
    return contact_features(np.asarray(pos, float)[None], np.asarray(motion, float)[None], np.asarray(radii, float),
                            PairIndex(len(radii)), np.asarray(objects)[None], 1.0 / 30.0, 0.05, 3.0).numpy()[0]


def test_contact_features_of_a_head_on_hit_and_a_near_miss():
    radii = [0.05, 0.05, 0.05]
    pos = [[0.0, 0.0, 0.05], [0.3, 0.0, 0.05], [0.3, 0.2, 0.05]]
    motion = [[0.25, 0.0, 0.0], [0.0, 0.0, 0.0], [-0.25, 0.0, 0.0]]
    c = _contact(pos, motion, radii, [0, 2])  # [K=2, N-1=2, 4]: rows of sphere 0 and sphere 2
    # 0 -> 1: head on, 0.3 m apart, 0 moves 0.25 m: 5 cm of overlap at the frame's end (its smallest gap),
    # closing at 0.25 m per 1/30 s = 7.5 m/s
    np.testing.assert_allclose(c[0, 0], [-0.05 / 0.05, 1.0, -0.05 / 0.05, 7.5 / 3.0], rtol=1e-6)
    # 0 -> 2: relative sweep (-0.5, 0): closest at s = 0.3 / 0.5 (gap 0.2 - 0.1), end gap 0.183 m
    d_end = np.hypot(0.3 - 0.5, 0.2) - 0.1
    closing = 0.3 * 0.5 / np.hypot(0.3, 0.2) * 30.0
    np.testing.assert_allclose(c[0, 1], [0.1 / 0.05, 0.3 / 0.5, d_end / 0.05, closing / 3.0], rtol=1e-5)
    # 2 -> 0 is 0 -> 2 seen from the other end: the same gaps and timing
    np.testing.assert_allclose(c[1, 0], c[0, 1], rtol=1e-6)
    # a far pair is clipped (CONTACT_GAP_RANGE) and one that moves apart has a negative closing speed
    far = _contact([[0.0, 0.0, 0.05], [2.0, 0.0, 0.05]], [[-0.1, 0.0, 0.0], [0.0, 0.0, 0.0]], radii[:2], [0])
    np.testing.assert_allclose(far[0, 0], [0.2 / 0.05, 0.0, 0.2 / 0.05, -3.0 / 3.0], rtol=1e-6)


def test_contact_features_do_not_change_with_the_frame_or_a_far_sphere():
    rng = np.random.default_rng(7)
    pos = np.c_[rng.uniform(-0.3, 0.3, (4, 2)), np.full(4, 0.05)]
    motion = np.c_[rng.normal(0, 0.1, (4, 2)), np.zeros(4)]
    radii = [0.05, 0.075, 0.05, 0.075]
    ref = _contact(pos, motion, radii, [0, 1, 2, 3])
    rot, turn_p, turn_v = _turned(None, 70.0, mirror=True, centre=(0.4, -0.2))
    np.testing.assert_allclose(_contact(turn_p(pos), turn_v(motion), radii, [0, 1, 2, 3]), ref, atol=1e-5)
    more = np.r_[pos, [[5.0, 5.0, 0.05]]]  # a fifth sphere, far away: the first four's pairs are the same
    got = _contact(more, np.r_[motion, [[0.0, 0.0, 0.0]]], radii + [0.05], [0, 1, 2, 3])
    np.testing.assert_allclose(got[:, :3], ref, atol=1e-6)


def test_contact_training_rows_are_what_predict_computes():
    """_errors computes each row's features from per-state free flight and the pushed sphere alone;
    predict from every sphere's free flight with the forces: the loss equals predict's error."""
    s = _set("three_objects", "magnitude", 16)
    p = _predictor(s, contact="sweep", reach=0.23)
    for _ in range(3):
        p.train_step(_batch(s))
    pos, vel = p.predict(s.before_pos, s.before_vel, s.forces, frames=1)
    b = _batch(s)
    idx = np.arange(len(s))
    want = (np.linalg.norm(pos[idx, b.focus] - s.after_pos[idx, b.focus], axis=-1)
            + np.linalg.norm(pos[idx, b.relation] - s.after_pos[idx, b.relation], axis=-1)) / 2
    np.testing.assert_allclose(p.loss(b).pos_err, want, rtol=1e-4, atol=1e-7)


def test_pair_frame_is_validated():
    with pytest.raises(ValueError, match="frame"):
        PredictorConfig(frame="local").validate()
    with pytest.raises(ValueError, match="contact"):
        PredictorConfig(contact="yes").validate()
    with pytest.raises(ValueError, match="dqn.encoder 'predictor'"):
        AgentConfig.from_dict({"predictor.frame": "pair", "dqn.encoder": "predictor"}).validate()
    with pytest.raises(ValueError, match="dqn.encoder 'predictor'"):
        AgentConfig.from_dict({"predictor.frame": "pair_mirror", "dqn.encoder": "predictor"}).validate()


def test_a_state_loads_only_with_the_frame_reach_and_contact_it_was_trained_with():
    s = _set("three_objects", "magnitude", 4)
    old = _predictor(s, contact="none").state_dict()
    for key in ("frame", "reach", "contact", "prior_spin", "prior_damping"):  # as written before the options
        old.pop(key)
    # world frame, every pair, no contact features, the spin restarted every frame, no damping: loads
    _predictor(s, contact="none", prior_spin="rolling").load_state_dict(old)
    with pytest.raises(ValueError, match="trained with predictor.frame 'world', reach 0.0, contact 'none', "
                                         "prior_spin 'rolling' and prior_damping False"):
        _predictor(s, frame="pair", contact="none", prior_spin="rolling").load_state_dict(old)
    with pytest.raises(ValueError, match="config asks for frame 'world', reach 0.0, contact 'sweep', "
                                         "prior_spin 'carried' and prior_damping False"):
        # today's default (contact sweep, carried spin) refuses a state from before it
        _predictor(s).load_state_dict(old)
    with pytest.raises(ValueError, match="config asks for .* prior_spin 'carried'"):
        _predictor(s, contact="none").load_state_dict(old)
    with pytest.raises(ValueError, match="prior_damping True"):  # the prior's motion differs, so the residual does
        _predictor(s, contact="none", prior_spin="rolling", prior_damping=True).load_state_dict(old)
    damped = _predictor(s, prior_damping=True)
    _predictor(s, prior_damping=True).load_state_dict(damped.state_dict())
    with pytest.raises(ValueError, match="trained with .* prior_damping True"):
        _predictor(s).load_state_dict(damped.state_dict())
    # without the prior and the contact features (the paper preset) the spin means nothing: any loads
    _predictor(s, prior="none", contact="none").load_state_dict(old)
    pair = _predictor(s, frame="pair", reach=0.23)
    q = _predictor(s, frame="pair", reach=0.23)
    q.load_state_dict(pair.state_dict())
    with pytest.raises(ValueError, match="reach 0.23"):
        _predictor(s, frame="pair").load_state_dict(pair.state_dict())
    with pytest.raises(ValueError, match="frame 'pair', reach 0.23"):  # same weights, another function
        _predictor(s, frame="pair_mirror", reach=0.23).load_state_dict(pair.state_dict())


@pytest.mark.parametrize("scene", ["three_objects", "six_objects"])
def test_train_objects_all_adds_every_other_objects_error_and_keeps_the_reward(scene):
    s = _set(scene, "magnitude", 10)
    n = len(s.radii)
    p = _predictor(s)
    b = _batch(s)
    with torch.no_grad():
        two = [e.numpy() for e in p._errors(b)]  # [B, 2] each
        every = [e.numpy() for e in p._errors(b, every_object=True)]  # [B, N] each
    for e2, en in zip(two, every):
        assert en.shape == (len(s), n)
        # focus and relation first, unchanged (to rounding: 6 objects' N rows take forward_one_push's table)
        np.testing.assert_allclose(en[:, :2], e2, rtol=0, atol=1e-6)
    # column 2 + j: the j-th other object in index order, whose row is the relation's of the same push
    for j in range(n - 2):
        other = np.array([[o for o in range(n) if o not in (f, r)][j] for f, r in zip(b.focus, b.relation)])
        with torch.no_grad():
            as_relation = [e.numpy() for e in p._errors(b._replace(relation=other))]
        for en, er in zip(every, as_relation):
            np.testing.assert_allclose(en[:, 2 + j], er[:, 1], rtol=0, atol=1e-6)
    q = _predictor(s, train_objects="all")
    assert np.array_equal(q.loss(b).loss, p.loss(b).loss)  # the reward stays the paper's: focus and relation
    lp, lq = p.train_step(b), q.train_step(b)
    assert lq > lp  # the same weights, N terms per sample instead of 2
    assert not all(torch.equal(a, c) for a, c in zip(p.net.parameters(), q.net.parameters()))
    with pytest.raises(ValueError, match="train_objects"):
        PredictorConfig(train_objects="every").validate()
