"""Batched selection for parallel environments (issue 14): one pass, distinct choices, and for one
environment exactly the single select (same choices, same random stream)."""
import numpy as np
import pytest

from intuphys_agent.core import AgentConfig
from intuphys_agent.core.actions import distinct_argmax
from intuphys_agent.core.roles import ActorRole

POS = np.array([[0.0, 0.0, 0.1], [0.3, 0.0, 0.1], [0.0, 0.3, 0.1]])
RADII, MASSES = np.array([0.1, 0.1, 0.1]), np.array([1.0, 2.0, 3.0])


def role(selector, seed=1):
    return ActorRole(AgentConfig.from_dict({"selector": selector, "seed": seed}), POS, RADII, MASSES)


def test_distinct_argmax_exact():
    s = np.array([[1.0, 3.0, 3.0, 0.0]] * 3)
    assert distinct_argmax(s) == [1, 2, 0]  # first index on ties, then the next best not taken
    assert distinct_argmax(s[:1]) == [int(np.argmax(s[0]))]
    assert distinct_argmax(np.array([[0.0, 5.0], [9.0, 1.0]])) == [1, 0]  # each row its own ranking


@pytest.mark.parametrize("selector", ["agent", "epsilon_greedy", "random", "sweep", "ucb1"])
def test_one_environment_is_select(selector):
    a, b = role(selector), role(selector)
    vel = np.zeros_like(POS)
    for _ in range(4):
        assert a.act(POS, vel) == b.act_many(POS[None], vel[None])[0]
    assert a.rng.random() == b.rng.random()  # the same random stream consumed


@pytest.mark.parametrize("selector", ["agent", "sweep", "ucb1"])
def test_same_state_gives_distinct_choices(selector):
    r = role(selector)
    e = 8
    choices = r.act_many(np.stack([POS] * e), np.zeros((e, 3, 3)))
    assert len(set(choices)) == e
    greedy = r.act(POS, np.zeros_like(POS))
    assert choices[0] == greedy  # the first environment gets the single greedy choice


def test_dqn_many_ranks_by_normalized_q():
    r = role("agent")
    e = 5
    choices = r.act_many(np.stack([POS] * e), np.zeros((e, 3, 3)))
    nq = r.learner.normalized_q(POS, np.zeros_like(POS))
    values = [nq[c.focus, r.learner.pairs.slot(c.focus, c.relation), c.action] for c in choices]
    assert values == sorted(nq.ravel(), reverse=True)[:e]  # the top E entries, best first
