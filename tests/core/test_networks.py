"""Shapes, permutation equivariance, and the fast path against the dense reference."""
import numpy as np
import pytest
import torch

from intuphys_agent.core import (
    DQNConfig,
    DQNLearner,
    Featurizer,
    GraphPhysicsNetwork,
    PairIndex,
    Predictor,
    PredictorConfig,
    unique_states,
)
from intuphys_agent.core.features import CONTACT_DIM


def scene(n, rng):
    init = np.c_[rng.uniform(-0.5, 0.5, (n, 2)), rng.choice([0.05, 0.075], n)]
    return init, init[:, 2].copy(), rng.choice([0.25, 0.5, 0.75, 1.0], n)


def random_states(init, b, rng):
    pos = init[None] + rng.normal(0, 0.05, (b,) + init.shape)
    vel = rng.normal(0, 1.0, (b,) + init.shape)
    return pos, vel


SMALL_P = PredictorConfig(relation_dim=8, hidden=16, layers=2)
SMALL_Q = DQNConfig(relation_dim=8, hidden=16, layers=2, init_logit_std=1.0)


@pytest.mark.parametrize("n", [3, 6, 8])
@pytest.mark.parametrize("a", [27, 75])
def test_shapes(n, a):
    rng = np.random.default_rng(n)
    torch.manual_seed(0)
    fz = Featurizer(*scene(n, rng))
    learner = DQNLearner(fz, a, SMALL_Q)
    pos, vel = random_states(fz.initial_position, 4, rng)
    assert learner.q_values(pos[0], vel[0]).shape == (n, n - 1, a)
    assert learner.normalized_q(pos, vel).shape == (4, n, n - 1, a)
    pred = Predictor(fz, SMALL_P)
    p2, v2 = pred.predict(pos, vel, np.zeros((4, n, 3)), frames=2)
    assert p2.shape == (4, n, 3) and v2.shape == (4, n, 3)
    d, p = fz(pos, vel)
    assert d.shape == (4, n, 8) and p.shape == (4, n, 3)
    c = learner.select(pos[0], vel[0])
    assert 0 <= c.focus < n and 0 <= c.relation < n and c.relation != c.focus and 0 <= c.action < a


def test_permutation_equivariance():
    n, a = 5, 9
    rng = np.random.default_rng(1)
    init, radii, masses = scene(n, rng)
    pos, vel = random_states(init, 3, rng)
    forces = rng.normal(0, 200, (3, n, 3))
    perm = rng.permutation(n)
    torch.manual_seed(0)
    pred = Predictor(Featurizer(init, radii, masses), SMALL_P)
    learner = DQNLearner(Featurizer(init, radii, masses), a, SMALL_Q)
    pred_p = Predictor(Featurizer(init[perm], radii[perm], masses[perm]), SMALL_P)
    pred_p.net.load_state_dict(pred.net.state_dict())
    learner_p = DQNLearner(Featurizer(init[perm], radii[perm], masses[perm]), a, SMALL_Q)
    learner_p.net.load_state_dict(learner.net.state_dict())
    out = pred.predict(pos, vel, forces)
    out_p = pred_p.predict(pos[:, perm], vel[:, perm], forces[:, perm])
    for x, y in zip(out, out_p):
        np.testing.assert_allclose(x[:, perm], y, atol=1e-5)
    # Q as a function of the ordered pair (i, j) must be permuted the same way.
    pairs = PairIndex(n)

    def pair_q(q):
        m = np.full((n, n, a), np.nan)
        m[pairs.recv, pairs.send] = q.reshape(n * (n - 1), a)
        return m
    q = pair_q(learner.q_values(pos[0], vel[0]))
    q_p = pair_q(learner_p.q_values(pos[0][perm], vel[0][perm]))
    np.testing.assert_allclose(q[np.ix_(perm, perm)], q_p, atol=1e-5)
    assert not np.allclose(q[0, 1], q[1, 0])  # directional relations: r_ij != r_ji


@pytest.mark.parametrize("contact_dim", [0, CONTACT_DIM])
@pytest.mark.parametrize("frame", ["world", "pair", "pair_mirror"])
def test_fast_path_equals_dense_reference_and_dedup(frame, contact_dim):
    n = 4
    rng = np.random.default_rng(2)
    fz = Featurizer(*scene(n, rng))
    torch.manual_seed(0)
    net = GraphPhysicsNetwork(n, 8, 16, 2, frame, contact_dim)
    # per-row contact features (PredictorConfig.contact): [B, N, N-1, C] for the dense reference
    contact = torch.randn(6, n, n - 1, contact_dim) if contact_dim else None
    pick = (lambda c, objects: None if c is None else c[torch.arange(6)[:, None], objects])  # noqa: E731
    pos, vel = random_states(fz.initial_position, 6, rng)
    pos[3:] = pos[0]  # half the batch shares one state, as in the stationary problem
    vel[3:] = vel[0]
    first, inv = unique_states(pos, vel)
    assert len(first) == 3 and np.array_equal(pos[first][inv], pos)
    forces = torch.as_tensor(rng.normal(0, 1, (6, n, 3)), dtype=torch.float32)
    objects = torch.as_tensor(rng.integers(0, n, (6, 2)))
    d, p = fz(pos, vel)
    ref = net.forward_dense(d, p, forces, contact=contact)
    du, pu = fz(pos[first], vel[first])
    for dd, pp, ii in ((du, pu, inv), (d, p, np.arange(6))):  # deduplicated and per-sample branches
        fast = net.forward_objects(dd, pp, torch.as_tensor(ii), objects, forces, contact=pick(contact, objects))
        for f, r in zip(fast, ref):
            torch.testing.assert_close(f, r[torch.arange(6)[:, None], objects], atol=1e-5, rtol=1e-5)
    # with a pair mask (PredictorConfig.reach) the two paths still agree, and the mask matters
    mask = torch.as_tensor(rng.integers(0, 2, (6, n, n - 1)), dtype=torch.float32)  # [B, N, N-1]
    mask[3:] = mask[0]
    ref_m = net.forward_dense(d, p, forces, mask, contact)
    for dd, pp, ii, mm in ((du, pu, inv, mask[first]), (d, p, np.arange(6), mask)):
        fast = net.forward_objects(dd, pp, torch.as_tensor(ii), objects, forces, mm, pick(contact, objects))
        for f, r in zip(fast, ref_m):
            torch.testing.assert_close(f, r[torch.arange(6)[:, None], objects], atol=1e-5, rtol=1e-5)
    assert not torch.allclose(ref_m[0], ref[0])
    if contact_dim:  # and the contact features reach the decoders
        assert not torch.allclose(net.forward_dense(d, p, forces, contact=contact + 1.0)[0], ref[0])
    with pytest.raises(ValueError, match=f"takes {contact_dim} contact features"):
        net.forward_dense(d, p, forces, contact=None if contact_dim else torch.zeros(6, n, n - 1, 4))


@pytest.mark.parametrize("masked", [False, True])
@pytest.mark.parametrize("contact_dim", [0, CONTACT_DIM])
@pytest.mark.parametrize("frame", ["world", "pair", "pair_mirror"])
@pytest.mark.parametrize("n", [3, 8])
def test_one_push_path_equals_forward_objects_values_and_gradients(n, frame, contact_dim, masked):
    """forward_one_push (each row's pairs without the pushed sphere read from a per-state table) gives
    forward_objects' changes and the same gradient on every weight."""
    rng = np.random.default_rng(5)
    fz = Featurizer(*scene(n, rng))
    torch.manual_seed(1)
    net = GraphPhysicsNetwork(n, 8, 16, 2, frame, contact_dim)
    pos, vel = random_states(fz.initial_position, 2, rng)  # U = 2 distinct states
    d, p = fz(pos, vel)
    rows = 40
    inverse = torch.as_tensor(rng.integers(0, 2, rows))  # [R]
    pushed = torch.as_tensor(rng.integers(0, n, rows))  # [R]
    objects = torch.as_tensor(rng.integers(0, n, (rows, 3)))  # [R, K]: the pushed one among them often
    objects[:, 0] = pushed
    force = torch.as_tensor(rng.normal(0, 1, (rows, 3)), dtype=torch.float32)  # [R, 3]
    forces = torch.zeros(rows, n, 3)
    forces[torch.arange(rows), pushed] = force  # [R, N, 3]
    mask = torch.as_tensor(rng.integers(0, 2, (2, n, n - 1)), dtype=torch.float32) if masked else None
    rest = full = None
    pairs = PairIndex(n)
    if contact_dim:  # the rows' features differ from the state's only on the pairs with the pushed sphere
        rest = torch.randn(2, n, n - 1, contact_dim)  # [U, N, N-1, C]
        full = rest[inverse].clone()  # [R, N, N-1, C]
        touched = (np.arange(n)[None, :, None] == pushed.numpy()[:, None, None]) | (
            pairs.partner[None] == pushed.numpy()[:, None, None])  # [R, N, N-1]
        full[torch.as_tensor(touched)] = torch.randn(int(touched.sum()), contact_dim)
    row_contact = None if full is None else full[torch.arange(rows)[:, None], objects]  # [R, K, N-1, C]
    weights = torch.randn(2, rows, 3, 3)
    grads, outs = [], []
    for fast in (False, True):
        net.zero_grad()
        if fast:
            out = net.forward_one_push(d, p, inverse, pushed, objects, force, mask, row_contact, rest)
        else:
            out = net.forward_objects(d, p, inverse, objects, forces, mask, row_contact)
        ((out[0] * weights[0]).sum() + (out[1] * weights[1]).sum()).backward()
        outs.append(out)
        grads.append({k: v.grad.clone() for k, v in net.named_parameters() if v.grad is not None})
    for f, r in zip(outs[1], outs[0]):
        torch.testing.assert_close(f, r, atol=1e-5, rtol=1e-5)
    assert grads[0].keys() == grads[1].keys() and len(grads[0]) > 0
    for k in grads[0]:
        torch.testing.assert_close(grads[1][k], grads[0][k], atol=1e-4, rtol=1e-4, msg=k)
