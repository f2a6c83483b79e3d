"""The DQN's written-out gradient (core/qgrad.py) is autograd's, to the bit: loss, every weight's
gradient, the weights after many Adam steps, and a whole agent's choices."""
import copy

import numpy as np
import pytest
import torch

from intuphys_agent.core import qgrad
from intuphys_agent.core.config import DQNConfig
from intuphys_agent.core.dqn import ActorBatch, DQNLearner, entry_index, q_loss
from intuphys_agent.core.features import Featurizer, unique_states


def _learners(n, actions, stationary=True, seed=0, **config):
    """Two DQNs with the same weights: one steps by the written gradient, one by autograd."""
    rng = np.random.default_rng(seed)
    start = np.c_[rng.uniform(-0.3, 0.3, (n, 2)), np.full(n, 0.05)]
    fz = Featurizer(start, np.full(n, 0.05), rng.uniform(0.5, 1.5, n))
    torch.manual_seed(seed)
    base = dict(hidden=16, relation_dim=8, init_logit_std=0.5, lr=1e-2)
    written = DQNLearner(fz, actions, DQNConfig(**{**base, **config}), stationary=stationary)
    auto = DQNLearner(fz, actions, DQNConfig(**{**base, **config}), stationary=stationary, gradient="autograd")
    auto.net.load_state_dict(copy.deepcopy(written.net.state_dict()))
    assert written._written and not auto._written
    return written, auto, start


def _batch(rng, start, n, actions, size, distinct):
    """A batch of `size` experiences in the start state (stationary) or in `distinct` nearby states."""
    if distinct:
        states = start + rng.normal(0, 0.02, (distinct, n, 3))
        pick = rng.integers(distinct, size=size)
        pos, vel = states[pick], rng.normal(0, 0.3, (distinct, n, 3))[pick]
    else:
        pos, vel = np.repeat(start[None], size, 0), np.zeros((size, n, 3))
    focus = rng.integers(n, size=size)
    relation = (focus + rng.integers(1, n, size=size)) % n
    return ActorBatch(pos, vel, focus, relation, rng.integers(actions, size=size), rng.uniform(0, 1, size),
                      pos, vel, np.ones(size, bool))


def _autograd(learner, batch):
    y = torch.as_tensor(learner.targets(batch), dtype=torch.float32)
    q, inverse = learner._q(batch.pos, batch.vel)
    slot = learner.pairs.slot(batch.focus, batch.relation)
    loss = q_loss(q, inverse, batch.focus, slot, batch.action, y, learner.config)
    for p in learner._params:
        p.grad = None
    loss.backward()
    return loss.detach(), [p.grad for p in learner._params]


def _written(learner, batch):
    y = torch.as_tensor(learner.targets(batch), dtype=torch.float32)
    first, inverse = unique_states(batch.pos, batch.vel)
    d, p = learner.featurizer(batch.pos[first], batch.vel[first])
    slot = learner.pairs.slot(batch.focus, batch.relation)
    index = entry_index((len(first), *learner.shape), inverse, batch.focus, slot, batch.action)
    loss, grads = qgrad.loss_and_grads(learner.net, d, p, index, y, learner.config)
    return loss, [grads[p] for p in learner._params]


CASES = [
    dict(),  # the default: SiLU, 'all', n-scaled, logit penalty
    dict(activation="relu"),
    dict(normalize="action"),
    dict(normalize="none"),
    dict(scale_by_count=False),
    dict(logit_penalty=0.0),
    dict(normalize="action", logit_penalty=0.0, scale_by_count=False),
    dict(layers=1),
    dict(layers=3, grad_clip=0.5),
]


@pytest.mark.parametrize("config", CASES, ids=lambda c: ",".join(f"{k}={v}" for k, v in c.items()) or "default")
@pytest.mark.parametrize("n, actions, distinct", [(2, 3, 0), (3, 5, 0), (5, 4, 0), (3, 5, 7)])
def test_loss_and_every_gradient_are_autograds_to_the_bit(config, n, actions, distinct):
    written, auto, start = _learners(n, actions, **config)
    rng = np.random.default_rng(1)
    for _ in range(3):
        batch = _batch(rng, start, n, actions, 64, distinct)
        loss_w, grads_w = _written(written, batch)
        loss_a, grads_a = _autograd(auto, batch)
        assert torch.equal(loss_w, loss_a)
        for gw, ga in zip(grads_w, grads_a):
            assert gw.shape == ga.shape and torch.equal(gw, ga)
            assert ga.abs().max() > 0  # a gradient that flows (a zero one would hide a missing term)
        written.train_step(batch)  # move the weights, so the next comparison is somewhere else
        auto.net.load_state_dict(written.net.state_dict())


@pytest.mark.parametrize("stationary", [True, False])
def test_many_adam_steps_land_on_the_same_weights(stationary):
    written, auto, start = _learners(4, 6, stationary=stationary, grad_clip=1.0 if stationary else 0.0)
    rng = np.random.default_rng(2)
    for step in range(40):
        batch = _batch(rng, start, 4, 6, 128, 0 if stationary else 5)
        assert written.train_step(batch) == auto.train_step(batch), step
    for (name, w), a in zip(written.net.state_dict().items(), auto.net.state_dict().values()):
        assert torch.equal(w, a), name
    for s_w, s_a in zip(written.optimizer.state.values(), auto.optimizer.state.values()):
        assert all(torch.equal(s_w[k], s_a[k]) for k in s_a)


@pytest.mark.parametrize("grad_clip", [0.0, 0.05])
def test_a_broadcast_state_keeps_its_input_until_the_state_changes(grad_clip):
    """ActorBuffer.get hands out one stored state broadcast over the batch; the written path keeps
    that state's features and encoder rows (DQNLearner._written_input) and must drop them the moment
    the state is another: autograd, which encodes every batch afresh, lands on the same weights."""
    written, auto, start = _learners(4, 6, grad_clip=grad_clip)
    rng = np.random.default_rng(3)
    states = [start, start + 0.01, start]  # a state, another, the first again
    for k, state in enumerate(states):
        for step in range(6):
            b = _batch(rng, state, 4, 6, 128, 0)
            pos = np.broadcast_to(state.astype(np.float32), b.pos.shape)  # [B, N, 3], strides[0] == 0
            vel = np.broadcast_to(np.zeros_like(state, np.float32), b.vel.shape)
            batch = b._replace(pos=pos, vel=vel)
            assert written.train_step(batch) == auto.train_step(batch), (k, step)
        assert written._one_input is not None and np.array_equal(
            np.frombuffer(written._one_input[0][0], np.float32).reshape(4, 3), state.astype(np.float32))
    for (name, w), a in zip(written.net.state_dict().items(), auto.net.state_dict().values()):
        assert torch.equal(w, a), name


def test_an_agents_run_is_the_same_run():
    from intuphys_agent.core import Agent, AgentConfig, run_loop_many
    from intuphys_sim.scenes import load_scene
    from intuphys_sim.world import World, WorldConfig

    runs = []
    for gradient in ("written", "autograd"):
        cfg = AgentConfig.from_dict({"scene": "three_objects", "action_set": "9", "seed": 3,
                                     "dqn.hidden": 32, "predictor.hidden": 32})
        world = World(load_scene("three_objects"), WorldConfig(mode="stationary", max_force=cfg.max_force))
        agent = Agent(cfg, world.initial_position, world.radii, world.masses)
        assert agent.learner._written
        agent.learner._written = gradient == "written"  # DQNLearner(gradient='autograd'), before any step
        choices = []
        run_loop_many([world], agent, 60, False, lambda info: choices.append(tuple(map(int, info.choice))))
        world.close()
        runs.append((choices, agent.learner.net.state_dict(), agent.learner.updates))
    (c_w, s_w, u_w), (c_a, s_a, u_a) = runs
    assert u_w == u_a > 0 and c_w == c_a
    assert all(torch.equal(s_w[k], s_a[k]) for k in s_a)


def test_the_shared_encoder_trains_through_autograd():
    from intuphys_agent.core.features import PairIndex
    from intuphys_agent.core.networks import ObjectQNetwork, RelationEncoder

    shared = ObjectQNetwork(3, 4, 8, 16, 2, 0.0, "silu", RelationEncoder(PairIndex(3), 8, 16, 2))
    assert not qgrad.supported(shared)
    assert qgrad.supported(ObjectQNetwork(3, 4, 8, 16, 2, 0.0, "silu"))
    fz = Featurizer(np.c_[np.eye(3)[:, :2], np.full(3, 0.05)], np.full(3, 0.05), np.ones(3))
    with pytest.raises(ValueError, match="gradient must be one of"):
        DQNLearner(fz, 4, gradient="manual")


@pytest.mark.slow
def test_bench_dqn_step_tiny_times_both_and_finds_the_same_losses(tmp_path):
    import json

    from rosutil import run_script

    out = tmp_path / "step.json"
    run_script("benchmarks/bench_dqn_step.py", "--tiny", "--json", out)
    (row,) = json.loads(out.read_text())["rows"]
    assert row["same_losses"] and row["steps"] == 20 and row["written_ms"] > 0 and row["autograd_ms"] > 0
