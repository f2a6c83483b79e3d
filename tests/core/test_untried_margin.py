"""DQNConfig.untried_margin (issue 42): among near-equal normalized Q, an untried triple before a tried one."""
import numpy as np

from intuphys_agent.core import AgentConfig, DQNConfig, DQNLearner, Featurizer
from intuphys_agent.core.roles import ActorRole


def _learner(margin):
    fz = Featurizer(np.zeros((3, 3)), np.full(3, 0.05), np.ones(3))
    return DQNLearner(fz, 4, DQNConfig(untried_margin=margin))


def test_an_untried_triple_wins_within_the_margin_and_keeps_the_normalized_q_order():
    nq = np.ones((3, 2, 4))
    tried = np.ones((3, 2, 4), bool)
    nq[0, 0, 0] = 1.10  # tried: the plain argmax
    nq[1, 0, 2], tried[1, 0, 2] = 1.05, False  # untried, 0.05 below it
    nq[2, 1, 3], tried[2, 1, 3] = 0.90, False  # untried, lower
    assert tuple(_learner(0.0).greedy(nq, tried)) == (0, 1, 0)  # the paper's argmax: the repeat
    assert tuple(_learner(0.1).greedy(nq, tried)) == (1, 0, 2)  # object 1, slot 0 = object 0, action 2
    assert tuple(_learner(0.1).greedy(nq)) == (0, 1, 0)  # no mask given: the plain argmax
    nq[0, 0, 0] = 1.30  # a tried triple that leads by more than the margin still wins
    assert tuple(_learner(0.1).greedy(nq, tried)) == (0, 1, 0)
    # a batch of E states takes the same mask: the two untried ones first, then the tried leader
    many = _learner(0.3).scores(np.stack([nq, nq]), tried)
    assert many.shape == (2, 3, 2, 4) and np.argmax(many[1]) == np.ravel_multi_index((1, 0, 2), nq.shape)


def _role(margin, selector="agent"):
    cfg = AgentConfig.from_dict({"dqn.untried_margin": margin, "selector": selector, "seed": 0})
    pos = np.c_[np.eye(3)[:, :2] * 0.2, np.full(3, 0.05)]
    return ActorRole(cfg, pos, np.full(3, 0.05), np.ones(3)), pos


def test_the_actor_reads_its_coverage_matrix():
    # Untrained, zero-initialised Q head: every normalized Q is 1, so the plain argmax repeats the first
    # triple; with a margin the actor's own coverage matrix sends it to an untried one each time.
    for margin, expect_new in ((0.0, False), (0.05, True)):
        role, pos = _role(margin)
        vel = np.zeros_like(pos)
        seen = set()
        for k in range(5):
            c = role.act(pos, vel)
            assert role.store(c, pos, vel, 0.5, pos, vel, True) == (expect_new or k == 0)
            seen.add(tuple(c))
        assert len(seen) == (5 if expect_new else 1), margin
        # E waiting states: distinct, and all untried with the margin
        many = role.act_many(np.stack([pos, pos]), np.stack([vel, vel]))
        assert all(role.coverage.counts[c.focus, role.coverage.pairs.slot(c.focus, c.relation), c.action] == 0
                   for c in many) == expect_new


def test_the_epsilon_greedy_baseline_has_no_margin():
    role, _ = _role(0.3, "epsilon_greedy")
    assert role.learner.config.untried_margin == 0.0
