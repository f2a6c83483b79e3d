"""Replay buffers, coverage and the baselines."""
import numpy as np
import pytest

from intuphys_agent.core import ActorBuffer, Coverage, PredictionBuffer, RandomSelector, SweepSelector, UCB1Selector
from intuphys_agent.core.coverage import coverage_of


def test_prediction_buffer_wraps_around():
    buf = PredictionBuffer(5, 2)
    for t in range(7):
        x = np.full((2, 3), t)
        buf.add(x, x, x + 1, x + 1, t % 2, 1 - t % 2, [t, 0, 0])
    assert len(buf) == 5 and buf.total == 7 and buf.latest == 1
    assert sorted(buf.force[:, 0].tolist()) == [2, 3, 4, 5, 6]  # 0 and 1 overwritten
    s = buf.sample(64, np.random.default_rng(0), include_latest=True)
    assert s.force[0, 0] == 6 and set(s.force[:, 0]) <= {2, 3, 4, 5, 6}
    assert np.array_equal(s.after_pos[:, 0, 0], s.before_pos[:, 0, 0] + 1)
    assert PredictionBuffer.bytes_per_transition(8) == 400 and PredictionBuffer.bytes_per_transition(3) == 160
    with pytest.raises(ValueError):
        PredictionBuffer(3, 2).sample(1, np.random.default_rng(0))


def test_actor_buffer_stratified_frequencies_and_wrap():
    n = 3
    buf = ActorBuffer(30, n)  # 10 per object
    z = np.zeros((n, 3))
    for t in range(40):  # object 0 gets 34 experiences (wraps), objects 1 and 2 three each
        o = 0 if t < 34 else 1 + t % 2
        buf.add(z, z, o, (o + 1) % n, t % 5, t / 40, z, z, False, t)
    assert buf.sizes.tolist() == [10, 3, 3] and len(buf) == 16
    assert set(buf.transition[0].tolist()) == set(range(24, 34))  # the newest 10 of object 0
    b = buf.sample(3000, np.random.default_rng(1))
    np.testing.assert_array_equal(np.bincount(b.focus, minlength=n), [1000, 1000, 1000])  # stratified: even
    flat = ActorBuffer(30, n, stratified=False)
    for t in range(40):
        o = 0 if t < 34 else 1 + t % 2
        flat.add(z, z, o, (o + 1) % n, 0, 0.0, z, z, False)
    freq = np.bincount(flat.sample(16000, np.random.default_rng(2)).focus, minlength=n) / 16000
    np.testing.assert_allclose(freq, [10 / 16, 3 / 16, 3 / 16], atol=0.015)  # uniform over experiences


def test_coverage_on_hand_made_m_needs_all_pairs():
    m = np.zeros((3, 2, 4), bool)
    m[:, :, 1] = True  # action 1 on every (focus, relation) pair
    m[:, 0, 2] = True  # action 2 misses slot 1 of every object
    m[0, :, 3] = True
    assert coverage_of(m) == 0.25
    cov = Coverage(3, 2)
    order = [(i, j, a) for a in range(2) for i in range(3) for j in range(3) if j != i]
    for t, c in enumerate(order):
        assert cov.record(*c)
        assert cov.action_coverage() == (0.5 if t >= 5 else 0.0) or t == 11
    assert cov.full_at == 12 and cov.action_coverage() == 1.0 and cov.triple_fraction() == 1.0
    assert not cov.record(0, 1, 0) and cov.full_at == 12


@pytest.mark.parametrize("n, a", [(3, 27), (4, 9)])
def test_sweep_reaches_full_coverage_in_exactly_k(n, a):
    for sel in (SweepSelector(n, a), UCB1Selector(n, a)):
        cov = Coverage(n, a)
        while not cov.full:
            c = sel.select()
            cov.record(*c)
            sel.update(c, 0.5)
        assert cov.full_at == n * (n - 1) * a


def test_uniform_random_matches_coupon_collector():
    n, a = 3, 9
    k = n * (n - 1) * a
    h = sum(1 / i for i in range(1, k + 1))
    var = k * k * sum(1 / i**2 for i in range(1, k + 1)) - k * h  # exact variance of the coupon collector
    sel = RandomSelector(n, a, np.random.default_rng(0))
    trials = 150
    counts = []
    for _ in range(trials):
        cov = Coverage(n, a)
        while not cov.full:
            cov.record(*sel.select())
        counts.append(cov.full_at)
    assert abs(np.mean(counts) - k * h) < 4 * np.sqrt(var / trials), (np.mean(counts), k * h)
    assert 0.6 < np.std(counts) / np.sqrt(var) < 1.4


def test_buffer_checkpoints_hold_only_the_filled_slots():
    from intuphys_agent.core.buffers import ActorBuffer, PredictionBuffer

    pb = PredictionBuffer(2_500_000, 3)
    ab = ActorBuffer(100_000, 3)
    z = np.zeros((3, 3))
    for k in range(10):
        pb.add(z + k, z, z, z, k % 3, (k + 1) % 3, [1.0, 2.0, 3.0])
        ab.add(z + k, z, k % 3, (k + 1) % 3, k, 0.5, z, z, False)
    ps, as_ = pb.state_dict(), ab.state_dict()
    assert ps["before_pos"].shape[0] == 10 and as_["pos_"].shape[1] == 4  # not 2.5e6 / 33333
    pb2, ab2 = PredictionBuffer(2_500_000, 3), ActorBuffer(100_000, 3)
    pb2.load_state_dict(ps)
    ab2.load_state_dict(as_)
    idx = np.arange(10)
    assert all(np.array_equal(x, y) for x, y in zip(pb.get(idx), pb2.get(idx)))
    assert len(ab2) == 10 and np.array_equal(ab2.pos_[:, :4], ab.pos_[:, :4])
    rng1, rng2 = np.random.default_rng(0), np.random.default_rng(0)
    assert all(np.array_equal(x, y) for x, y in zip(ab.sample(16, rng1), ab2.sample(16, rng2)))


def test_actor_buffer_hands_out_one_stored_state_as_a_view_with_the_same_values():
    from intuphys_agent.core.features import unique_states

    n, rng = 3, np.random.default_rng(4)
    start, vel0 = rng.normal(size=(n, 3)), rng.normal(size=(n, 3))  # float64: stored as float32
    buf = ActorBuffer(30, n)
    for t in range(12):  # object 0's ring wraps
        buf.add(start, vel0, t % 2, 2, t % 4, t / 12, start + 1, vel0, False, t)
    obj, slot = buf.sample_slots(64, np.random.default_rng(1), include_latest=True)
    view = buf.get(obj, slot)
    assert view.pos.strides[0] == 0 and not view.pos.flags.writeable  # not B copies of the state
    np.testing.assert_array_equal(view.pos, buf.pos_[obj, slot])  # the values a copy would have
    np.testing.assert_array_equal(view.vel, buf.vel_[obj, slot])
    assert view.pos.dtype == buf.pos_.dtype == np.float32
    first, inverse = unique_states(view.pos, view.vel)
    assert first.tolist() == [0] and not inverse.any()
    again = ActorBuffer(30, n)  # a checkpoint knows it too
    again.load_state_dict(buf.state_dict())
    assert again.one_state is not None and again.get(obj, slot).pos.strides[0] == 0

    # One other state (a velocity that differs in its last bit) and the buffer copies from then on.
    other = vel0.astype(np.float32).copy()
    other[2, 2] = np.nextafter(other[2, 2], np.float32(np.inf))
    buf.add(start, other, 1, 0, 0, 0.0, start, vel0, False)
    obj, slot = buf.sample_slots(200, np.random.default_rng(2), include_latest=True)
    mixed = buf.get(obj, slot)
    assert buf.one_state is None and mixed.pos.strides[0] != 0
    np.testing.assert_array_equal(mixed.vel, buf.vel_[obj, slot])
    assert len(unique_states(mixed.pos, mixed.vel)[0]) == 2
    again.load_state_dict(buf.state_dict())
    assert again.one_state is None and again.mixed


@pytest.mark.parametrize("n, stratified", [(3, True), (8, True), (4, False)])
def test_actor_buffer_get_returns_exactly_the_sampled_entries(n, stratified):
    """get() gathers from the raveled rings (one flat index for every field): each field must be the
    [obj, slot] entry itself, after the rings have wrapped and after a checkpoint round trip."""
    rng = np.random.default_rng(5)
    buf = ActorBuffer(40, n, stratified)
    for t in range(97):  # every ring (40 // n slots) wraps at least once
        pos, vel = rng.normal(size=(n, 3)), rng.normal(size=(n, 3))
        focus = int(rng.integers(n))
        buf.add(pos, vel, focus, (focus + 1) % n, t % 7, rng.uniform(), pos + 1, vel - 1, bool(t % 3), t)
    again = ActorBuffer(40, n, stratified)
    again.load_state_dict(buf.state_dict())
    for b in (buf, again):
        obj, slot = b.sample_slots(256, np.random.default_rng(6), include_latest=True, latest=5)
        got = b.get(obj, slot)
        for field, stored in (("relation", b.relation), ("action", b.action), ("reward", b.reward),
                              ("reset", b.reset), ("pos", b.pos_), ("vel", b.vel_), ("next_pos", b.next_pos),
                              ("next_vel", b.next_vel)):
            np.testing.assert_array_equal(getattr(got, field), stored[obj, slot], err_msg=field)
        np.testing.assert_array_equal(got.focus, obj)
        assert got.relation.dtype == got.action.dtype == got.focus.dtype == np.int64
        assert got.reward.dtype == np.float64 and got.reset.dtype == bool
        got.reset[:] = ~got.reset  # a copy: the caller may change it
        assert not np.array_equal(got.reset, b.reset[obj, slot])
