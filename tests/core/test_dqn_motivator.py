"""Normalized Q, greedy argmax, targets, a DQN step, and the motivator's range."""
import math

import numpy as np
import pytest
import torch

from intuphys_agent.core import (
    ActorBatch,
    DQNConfig,
    DQNLearner,
    Featurizer,
    Motivator,
    MotivatorConfig,
    logit_spread,
    normalize_q,
    q_loss,
    stationary_target,
    td_target,
)


def test_softmax_normalization_on_hand_made_q():
    q = torch.zeros(3, 2, 4)
    q[1, 0, 2] = math.log(3.0)  # that entry has weight 3, the other 23 weight 1
    nq = normalize_q(q, "all", scale_by_count=False)
    assert torch.isclose(nq.sum(), torch.tensor(1.0))
    assert torch.isclose(nq[1, 0, 2], torch.tensor(3.0 / 26.0)) and torch.isclose(nq[0, 0, 0], torch.tensor(1 / 26))
    scaled = normalize_q(q, "all", scale_by_count=True)
    torch.testing.assert_close(scaled, nq * 24)
    per_action = normalize_q(q, "action", scale_by_count=False)
    torch.testing.assert_close(per_action.sum(-1), torch.ones(3, 2))
    assert torch.isclose(per_action[1, 0, 2], torch.tensor(0.5))
    assert torch.equal(normalize_q(q, "none"), q)


def test_greedy_argmax_gives_focus_relation_action():
    fz = Featurizer(np.zeros((3, 3)), np.full(3, 0.05), np.ones(3))
    learner = DQNLearner(fz, 4)
    m = np.zeros((3, 2, 4))
    m[2, 1, 3] = 1.0  # object 2, slot 1 = object 1, action 3
    assert tuple(learner.greedy(m)) == (2, 1, 3)
    m[0, 1, 0] = 2.0  # object 0, slot 1 = object 2
    assert tuple(learner.greedy(m)) == (0, 2, 0)


def test_targets_stationary_and_non_stationary_with_clip():
    r = np.array([0.2, 0.5, 0.9])
    assert np.array_equal(stationary_target(r), r)
    y = td_target(r, reset=np.array([True, False, False]), next_max=np.array([5.0, 0.2, 0.5]), gamma=0.5)
    np.testing.assert_allclose(y, [0.2, 0.6, 1.0])  # reset -> R; else min(1, R + gamma max Q')


def _batch(n, b, focus, relation, action, reward, reset=None):
    z = np.zeros((b, n, 3))
    return ActorBatch(z, z, np.full(b, focus), np.full(b, relation), np.full(b, action), np.full(b, reward), z, z,
                      np.zeros(b, bool) if reset is None else reset)


def test_train_step_moves_the_trained_entry_toward_r_and_lifts_untried():
    torch.manual_seed(0)
    fz = Featurizer(np.c_[np.eye(3)[:, :2], np.full(3, 0.05)], np.full(3, 0.05), np.ones(3))
    learner = DQNLearner(fz, 5, DQNConfig(hidden=16, relation_dim=8, lr=1e-2))
    z = np.zeros((3, 3))
    start = learner.normalized_q(z, z)
    np.testing.assert_allclose(start, 1.0, atol=1e-6)  # zero-initialised head: every choice equal
    for _ in range(30):
        learner.train_step(_batch(3, 8, 1, 2, 4, 0.1))
    after = learner.normalized_q(z, z)
    assert after[1, 1, 4] < 0.5  # trained toward R = 0.1
    assert after.max() > 1.0 and np.argmax(after) != np.ravel_multi_index((1, 1, 4), after.shape)


def test_logit_spread_on_hand_made_q():
    q = torch.zeros(2, 1, 2)
    q[0, 0, 0] = 4.0  # logits 4, 0, 0, 0: mean 1, squared deviations 9, 1, 1, 1
    assert torch.isclose(logit_spread(q, "all"), torch.tensor(3.0))
    assert torch.isclose(logit_spread(q, "action"), torch.tensor(2.0))  # per (i, r): (4, 0) -> 4, 4; (0, 0) -> 0, 0
    assert logit_spread(q, "none") == 0.0


@pytest.mark.parametrize("penalty", [0.0, 0.01])
def test_a_saturated_entry_gets_a_gradient_only_with_the_logit_penalty(penalty):
    # One logit 120 above the other 23: that entry holds all n = 24 units of mass, and training it
    # toward R = 0.01 gives an exactly zero gradient without the penalty (the 8-object stall).
    q = torch.zeros(1, 3, 2, 4)
    q[0, 1, 0, 2] = 120.0
    q.requires_grad_(True)
    one = np.array([0])
    loss = q_loss(q, one, np.array([1]), one, np.array([2]), torch.tensor([0.01]),
                  DQNConfig(logit_penalty=penalty))
    loss.backward()
    assert float(normalize_q(q.detach(), "all")[0, 1, 0, 2]) == pytest.approx(24.0)
    if penalty:
        assert q.grad[0, 1, 0, 2] > 0  # gradient descent lowers the saturated logit
    else:
        assert torch.count_nonzero(q.grad) == 0


def test_q_loss_is_the_mse_of_the_sampled_normalized_entries():
    torch.manual_seed(0)
    q = torch.randn(2, 3, 2, 4)
    cfg = DQNConfig(logit_penalty=0.0)
    y = torch.tensor([0.2, 0.7])
    got = q_loss(q, np.array([1, 0]), np.array([2, 0]), np.array([1, 0]), np.array([3, 1]), y, cfg)
    nq = normalize_q(q, "all")
    want = ((nq[1, 2, 1, 3] - 0.2) ** 2 + (nq[0, 0, 0, 1] - 0.7) ** 2) / 2
    assert torch.isclose(got, want)
    pen = q_loss(q, np.array([1, 0]), np.array([2, 0]), np.array([1, 0]), np.array([3, 1]), y,
                 DQNConfig(logit_penalty=0.5))
    assert torch.isclose(pen, want + 0.5 * logit_spread(q, "all"))


def _states_batch(pos, next_pos, focus, relation, action, reward, reset):
    """ActorBatch of B experiences: state pos [B, N, 3] -> next_pos [B, N, 3], velocities 0."""
    pos, next_pos = np.asarray(pos, float), np.asarray(next_pos, float)
    return ActorBatch(pos, np.zeros_like(pos), np.asarray(focus), np.asarray(relation), np.asarray(action),
                      np.asarray(reward, float), next_pos, np.zeros_like(next_pos), np.asarray(reset, bool))


def test_non_stationary_target_uses_next_state_q():
    # At init every normalized Q is exactly 1, so a target built from the current state's Q (or the
    # constant 1) would equal one built from the next state's. Train focus 0 of one state ("moved")
    # toward R = 0 first: its Q there falls far below its Q in the start state, and the targets can
    # only match the next state's values.
    torch.manual_seed(0)
    start = np.c_[np.eye(3)[:, :2] * 0.2, np.full(3, 0.05)]
    moved = start.copy()
    moved[0, :2] += [0.15, -0.1]  # object 0 pushed aside
    fz = Featurizer(start, np.full(3, 0.05), np.ones(3))
    gamma = 0.5
    learner = DQNLearner(fz, 4, DQNConfig(hidden=16, relation_dim=8, gamma=gamma, lr=1e-2), stationary=False)
    focus, relation, action = np.zeros(8, int), np.repeat([1, 2], 4), np.tile(np.arange(4), 2)
    for _ in range(20):  # reset after each: the target is R alone
        learner.train_step(_states_batch([moved] * 8, [moved] * 8, focus, relation, action, np.zeros(8),
                                         np.ones(8, bool)))
    z = np.zeros((3, 3))
    max_start, max_moved = (float(learner.normalized_q(s, z)[0].max()) for s in (start, moved))
    assert max_moved < 1.0 and max_start < 1.0 and max_start - max_moved > 0.1, (max_start, max_moved)

    # start -> moved, moved -> start, and a reset; all on focus 0.
    pos, next_pos = [start, moved, start], [moved, start, moved]
    reward, reset = np.array([0.3, 0.3, 0.3]), np.array([False, False, True])
    batch = _states_batch(pos, next_pos, [0, 0, 0], [1, 2, 1], [0, 3, 2], reward, reset)
    y = learner.targets(batch)

    def next_max_of(states):  # max over the focus object's (relation, action) block, per sample
        nq = learner.normalized_q(np.asarray(states), np.zeros((len(states), 3, 3)))
        return nq[np.arange(len(states)), batch.focus].reshape(len(states), -1).max(1)

    want = td_target(reward, reset, next_max_of(next_pos), gamma, learner.config.ns_target)
    np.testing.assert_allclose(y, want, rtol=1e-6, atol=1e-6)
    # The construction can tell the two apart: the current state's Q (or the init value 1) gives
    # other targets for both non-reset experiences.
    for wrong in (td_target(reward, reset, next_max_of(pos), gamma, learner.config.ns_target),
                  td_target(reward, reset, np.ones(3), gamma, learner.config.ns_target)):
        assert np.all(np.abs(y[:2] - wrong[:2]) > 0.05), (y, wrong)


def test_motivator_range_and_upper_bounds():
    rng = np.random.default_rng(0)
    losses = rng.exponential(2.0, 500)
    m = Motivator()
    r = np.array([m.reward(x) for x in losses])
    assert r.min() >= 0 and r.max() <= 1 and r[0] == 1.0  # running max: R in [0, 1]
    assert m.running_max == losses.max()
    fixed = Motivator(MotivatorConfig(upper_bound="fixed", fixed_value=4.0))
    assert fixed.reward(2.0) == 0.5 and fixed.reward(40.0) == 1.0  # clipped
    none = Motivator(MotivatorConfig(upper_bound="none", phi="sqrt"))
    assert none.reward(0.25) == 0.5 and none.reward(9.0) == 1.0  # U = 1: R = phi(loss), clipped
    with pytest.raises(ValueError):
        m.reward(-1.0)


def test_dqn_activation_is_configurable_and_checked():
    fz = Featurizer(np.zeros((3, 3)), np.full(3, 0.05), np.ones(3))
    default = DQNLearner(fz, 4)
    kinds = {type(m) for m in default.net.modules()}
    assert torch.nn.SiLU in kinds and torch.nn.ReLU not in kinds  # no dead units (see DQNConfig.activation)
    relu = DQNLearner(fz, 4, DQNConfig(activation="relu"))
    assert torch.nn.ReLU in {type(m) for m in relu.net.modules()}
    with pytest.raises(ValueError, match="activation must be one of"):
        DQNConfig(activation="tanh").validate()


@pytest.mark.parametrize("optimizer", ["adam", "sgd"])
@pytest.mark.parametrize("clip", [0.0, 1e-3])
def test_dqn_grad_clip_bounds_the_step_gradient(clip, optimizer):
    """The step must use the clipped gradient when grad_clip > 0 and the raw one when it is 0.

    Hooks record each parameter's raw gradient as backward computes it (before any clipping), so
    the test knows both and checks what the step did with them: SGD's update is -lr g exactly,
    and Adam's first-moment state after one step is (1 - beta1) g. Clipping after the step, or
    clipping that is always on, gives another update.
    """
    torch.manual_seed(0)
    fz = Featurizer(np.c_[np.eye(3)[:, :2], np.full(3, 0.05)], np.full(3, 0.05), np.ones(3))
    # autograd, for the hooks; the written gradient is autograd's to the bit, clipped by the same code
    # (tests/core/test_qgrad.py steps both with a clip)
    learner = DQNLearner(fz, 5, DQNConfig(hidden=16, relation_dim=8, init_logit_std=1.0, grad_clip=clip),
                         gradient="autograd")
    params = list(learner.net.parameters())
    if optimizer == "sgd":
        learner.optimizer = torch.optim.SGD(params, lr=0.1)
    raw = [None] * len(params)
    for k, p in enumerate(params):
        p.register_hook(lambda g, k=k: raw.__setitem__(k, g.detach().clone()))
    before = [p.detach().clone() for p in params]
    learner.train_step(_batch(3, 8, 1, 2, 4, 0.1))

    raw = [torch.zeros_like(p) if g is None else g for p, g in zip(params, raw)]
    norm = float(torch.nn.utils.get_total_norm(raw))
    assert norm > 1e-2  # far above the clip: the clipped step differs from the raw one
    coef = min(1.0, clip / (norm + 1e-6)) if clip else 1.0  # torch.nn.utils.clip_grad_norm_
    used = [g * coef for g in raw]
    for p, g in zip(params, used):  # what is left in .grad after the step is what the step used
        torch.testing.assert_close(torch.zeros_like(p) if p.grad is None else p.grad, g)

    if optimizer == "sgd":
        for p, p0, g in zip(params, before, used):
            torch.testing.assert_close(p.detach() - p0, -0.1 * g)
        return
    beta1 = learner.optimizer.param_groups[0]["betas"][0]
    for p, g in zip(params, used):
        torch.testing.assert_close(learner.optimizer.state[p]["exp_avg"], (1 - beta1) * g)
    # The same Adam step on a copy of the old weights with the gradient it should have used.
    copies = [p0.clone().requires_grad_(True) for p0 in before]
    for c, g in zip(copies, used):
        c.grad = g.clone()
    torch.optim.Adam(copies, lr=learner.config.lr).step()
    for p, c in zip(params, copies):
        torch.testing.assert_close(p.detach(), c.detach())


def test_one_outlier_loss_cannot_own_the_upper_bound():
    """A 1e300 loss used to become U for good: every later R ~1e-301, curiosity over."""
    rng = np.random.default_rng(1)
    m, plain = Motivator(), Motivator(MotivatorConfig(outlier_ratio=0.0))
    normal = rng.exponential(2.0, 200)
    for x in normal:
        assert m.reward(x) == plain.reward(x)  # no outlier: exactly the running max
    assert m.reward(1e300) == 1.0 and m.outliers == 1
    assert m.upper_bound == pytest.approx(10.0 * np.sort(normal)[-1])
    later = [m.reward(x) for x in normal[:50]]
    assert np.mean(later) > 0.01 and plain.reward(1e300) == 1.0 and plain.reward(normal[0]) < 1e-290
    state = m.state_dict()
    again = Motivator()
    again.load_state_dict(state)
    assert again.upper_bound == m.upper_bound and again.outliers == 1
    with pytest.raises(ValueError, match="finite and >= 0"):
        m.reward(-0.0)


@pytest.mark.parametrize("clip", [0.0, 1e-3])
def test_the_dqn_step_is_torchs_adam_step_to_the_bit_also_after_a_checkpoint(clip, tmp_path):
    """DQNLearner._adam_step calls Adam's fused kernel itself (the wrapper's Python was a tenth of a
    step): weights and moments must stay those of optimizer.step(), over many steps and across a
    save and load (the loaded state is new tensors)."""
    fz = Featurizer(np.c_[np.eye(3)[:, :2], np.full(3, 0.05)], np.full(3, 0.05), np.ones(3))
    rng = np.random.default_rng(0)
    batches = [_states_batch(rng.normal(size=(16, 3, 3)) * (k % 2), rng.normal(size=(16, 3, 3)), rng.integers(0, 3, 16),
                             np.zeros(16, int), rng.integers(0, 5, 16), rng.random(16), rng.random(16) < 0.5)
               for k in range(12)]
    for b in batches:
        b.relation[:] = (b.focus + 1) % 3

    def learner():
        torch.manual_seed(0)
        return DQNLearner(fz, 5, DQNConfig(hidden=16, relation_dim=8, init_logit_std=1.0, grad_clip=clip),
                          stationary=False)

    fast, ref = learner(), learner()
    ref._adam_step = ref.optimizer.step  # torch's own step
    for b in batches[:6]:
        fast.train_step(b), ref.train_step(b)
    assert fast._adam._lists is not None  # the shortcut was taken
    path = tmp_path / "dqn.pt"
    torch.save(fast.state_dict(), path)
    fast = learner()
    fast.load_state_dict(torch.load(path, weights_only=False))
    for b in batches[6:]:
        assert fast.train_step(b) == ref.train_step(b)
    for (name, a), (_, b) in zip(fast.net.state_dict().items(), ref.net.state_dict().items()):
        assert torch.equal(a, b), name
    for p, q in zip(fast.net.parameters(), ref.net.parameters()):
        sa, sb = fast.optimizer.state[p], ref.optimizer.state[q]
        assert all(torch.equal(sa[k], sb[k]) for k in ("exp_avg", "exp_avg_sq", "step"))
