"""The closed loop with the pybullet world: determinism, checkpoint round trip, no ROS import."""
import subprocess
import sys

import numpy as np
import pytest
import torch

from intuphys_agent.core import Agent, AgentConfig, checkpoint, run_loop
from intuphys_agent.core.roles import ActorRole, PredictorRole

TINY = {"predictor.hidden": 16, "predictor.relation_dim": 8, "predictor.batch_size": 32,
        "dqn.hidden": 16, "dqn.relation_dim": 8, "dqn.batch_size": 32,
        "buffers.prediction_capacity": 1000, "buffers.actor_capacity": 300, "action_set": "9"}


@pytest.fixture(scope="module")
def world():
    from intuphys_sim.scenes import load_scene
    from intuphys_sim.world import World, WorldConfig
    w = World(load_scene("three_objects"), WorldConfig(mode="stationary"))
    yield w
    w.close()


def make(world, **kw):
    return Agent(AgentConfig.from_dict({**TINY, **kw}), world.initial_position, world.radii, world.masses)


def choices(world, agent, steps):
    out = []
    run_loop(world, agent, agent.interactions + steps, False, lambda info: out.append(tuple(info.choice)))
    return out


def test_same_seed_same_run(world):
    a = choices(world, make(world, seed=5), 12)
    b = choices(world, make(world, seed=5), 12)
    c = choices(world, make(world, seed=6, selector="random"), 12)
    assert a == b and len(set(a)) > 1 and a != c


@pytest.mark.parametrize("selector", ["agent", "epsilon_greedy", "ucb1"])
def test_checkpoint_round_trip_gives_identical_next_actions(world, tmp_path, selector):
    agent = make(world, seed=1, selector=selector, **{"dqn.refresh_reward": True})
    choices(world, agent, 10)
    path = checkpoint.save(agent, tmp_path / "ckpt.pt", extra={"note": "x"})
    expected = choices(world, agent, 10)
    resumed, extra = checkpoint.load(path)
    assert extra == {"note": "x"} and resumed.interactions == 10
    assert choices(world, resumed, 10) == expected
    assert resumed.coverage.interactions == agent.coverage.interactions
    np.testing.assert_array_equal(resumed.coverage.counts, agent.coverage.counts)


def assert_same(a, b, where="state"):
    """Two state dicts hold the same keys and exactly the same tensors, arrays and values."""
    if isinstance(a, dict):
        assert isinstance(b, dict) and set(a) == set(b), f"{where}: keys {sorted(map(str, a))} != {sorted(map(str, b))}"
        for k in a:
            assert_same(a[k], b[k], f"{where}.{k}")
    elif isinstance(a, (list, tuple)):
        assert isinstance(b, (list, tuple)) and len(a) == len(b), where
        for k, (x, y) in enumerate(zip(a, b)):
            assert_same(x, y, f"{where}[{k}]")
    elif isinstance(a, torch.Tensor):
        assert isinstance(b, torch.Tensor) and a.dtype == b.dtype and a.shape == b.shape, where
        if not torch.equal(a, b):
            pytest.fail(f"{where}: tensors differ (max |a - b| {float((a.double() - b.double()).abs().max()):.3g})")
    elif isinstance(a, np.ndarray):
        assert isinstance(b, np.ndarray) and a.dtype == b.dtype, where
        np.testing.assert_array_equal(a, b, err_msg=where)
    elif isinstance(a, float) and a != a:
        assert isinstance(b, float) and b != b, where  # NaN
    else:
        assert a == b, f"{where}: {str(a)[:80]} != {str(b)[:80]}"


def assert_same_learner(a, b):
    """The live networks and Adam states of two DQN learners (or predictors) are equal."""
    pa, pb = list(a.net.parameters()), list(b.net.parameters())
    assert len(pa) == len(pb)
    for n, (x, y) in enumerate(zip(pa, pb)):
        assert torch.equal(x, y), f"parameter {n} differs"
        sa, sb = a.optimizer.state[x], b.optimizer.state[y]
        assert set(sa) == set(sb) and {"step", "exp_avg", "exp_avg_sq"} <= set(sa), f"Adam state of parameter {n}"
        for k in sa:
            assert torch.equal(sa[k], sb[k]), f"Adam {k} of parameter {n} differs"
    assert a.updates == b.updates > 0


def assert_same_buffers(a, b):
    """The live arrays and counters of two actor (or prediction) buffers are equal."""
    for k in type(a)._ARRAYS:
        np.testing.assert_array_equal(getattr(a, k), getattr(b, k), err_msg=k)
    assert a.total == b.total > 0 and len(a) == len(b)


@pytest.mark.parametrize("mode", ["stationary", "non_stationary"])
def test_checkpoint_restores_networks_optimizers_and_buffers(world, tmp_path, mode):
    """Every tensor and array of a checkpoint is back in the loaded agent: the Q network, Adam's
    moments, both replay buffers, the predictor, the coverage and the generators."""
    agent = make(world, seed=2, mode=mode)
    choices(world, agent, 12)
    checkpoint.save(agent, tmp_path / "ckpt.pt")
    saved = torch.load(tmp_path / "ckpt.pt", weights_only=False)
    fresh = make(world, seed=2, mode=mode)  # what a load that restored nothing would give
    assert not all(torch.equal(x, y) for x, y in zip(fresh.learner.net.parameters(), agent.learner.net.parameters()))
    assert len(fresh.actor_buffer) == len(fresh.prediction_buffer) == 0 < len(agent.actor_buffer)

    resumed, _ = checkpoint.load(tmp_path / "ckpt.pt")
    state = resumed.state_dict()
    assert_same({k: state[k] for k in saved if k not in ("scene", "extra")},
                {k: v for k, v in saved.items() if k not in ("scene", "extra")})
    assert_same(state, agent.state_dict())
    assert_same_learner(resumed.learner, agent.learner)
    assert_same_learner(resumed.predictor, agent.predictor)
    assert_same_buffers(resumed.actor_buffer, agent.actor_buffer)
    assert_same_buffers(resumed.prediction_buffer, agent.prediction_buffer)
    assert choices(world, resumed, 8) == choices(world, agent, 8)


def test_role_checkpoints_of_the_nodes_restore_the_dqn_and_buffers(world, tmp_path):
    """ActorRole / PredictorRole.save and .load, what the actor and predictor nodes resume with."""
    agent = make(world, seed=3)
    choices(world, agent, 12)
    agent.actor_role.save(tmp_path / "actor.pt")
    agent.predictor_role.save(tmp_path / "predictor.pt")
    actor, predictor = ActorRole.load(tmp_path / "actor.pt"), PredictorRole.load(tmp_path / "predictor.pt")
    assert actor.interactions == predictor.interactions == 12
    assert_same(actor.state_dict(), agent.actor_role.state_dict())
    assert_same(predictor.state_dict(), agent.predictor_role.state_dict())
    assert_same_learner(actor.learner, agent.learner)
    assert_same_learner(predictor.predictor, agent.predictor)
    assert_same_buffers(actor.buffer, agent.actor_buffer)
    assert_same_buffers(predictor.buffer, agent.prediction_buffer)
    pos, vel = world.state()
    assert actor.act(pos, vel) == agent.actor_role.act(pos, vel)


def _dotted(d: dict, prefix: str = "") -> dict:
    out = {}
    for k, v in d.items():
        out.update(_dotted(v, f"{prefix}{k}.") if isinstance(v, dict) else {prefix + k: v})
    return out


def test_a_role_checkpoint_records_only_the_fields_its_node_declares(world, tmp_path):
    """The actor node does not declare predictor.* (the predictor node does): its role holds their
    defaults, and actor.pt must not present them as the run's predictor settings."""
    from intuphys_agent.nodes.parameters import flatten

    agent = make(world, seed=5, **{"predictor.train_objects": "all", "dqn.lr": 5e-4})
    for role, cls, name in ((agent.actor_role, ActorRole, "actor"), (agent.predictor_role, PredictorRole, "predictor")):
        path = role.save(tmp_path / f"{name}.pt")
        saved = _dotted(torch.load(path, weights_only=False)["config"])
        declared = {k for k in flatten(AgentConfig()) if not k.startswith(cls.UNUSED)}
        assert set(saved) == declared, name
        full = _dotted(agent.config.to_dict())
        assert saved == {k: full[k] for k in declared}, name
        assert ("predictor.train_objects" in saved) == (name == "predictor")
        assert ("dqn.lr" in saved) == (name == "actor")
        cls.load(path)  # the fields left out load as defaults


@pytest.mark.parametrize("selector", ["agent", "ucb1"])
def test_a_checkpoint_written_before_the_first_interaction_loads(world, tmp_path, selector):
    """The actor node saves its role on shutdown once it has the scene, maybe before any reward came:
    an empty actor buffer used to be saved as None (an empty buffer is falsy), and loading it failed."""
    agent = make(world, seed=4, selector=selector)
    agent.actor_role.save(tmp_path / "actor.pt")
    actor = ActorRole.load(tmp_path / "actor.pt")
    assert actor.interactions == 0 and (actor.buffer is None) == (selector != "agent")
    assert_same(actor.state_dict(), agent.actor_role.state_dict())
    resumed, _ = checkpoint.load(checkpoint.save(agent, tmp_path / "agent.pt"))
    assert choices(world, resumed, 5) == choices(world, agent, 5)


def test_loop_reports_loss_reward_and_coverage(world):
    agent = make(world, seed=0)
    infos = []
    run_loop(world, agent, 20, False, infos.append)
    assert all(0.0 <= i.reward <= 1.0 for i in infos) and infos[0].reward == 1.0
    assert all(i.loss >= 0 and np.isfinite(i.predictor_loss) and np.isfinite(i.dqn_loss) for i in infos)
    assert agent.coverage.interactions == 20 and len(agent.prediction_buffer) == 20 and len(agent.actor_buffer) == 20


def test_core_never_imports_ros():
    from rosutil import source_env

    code = ("import sys; import intuphys_agent.core, intuphys_agent.core.checkpoint, intuphys_agent.core.lockstep;"
            "bad = [m for m in sys.modules if m.split('.')[0] in ('rclpy', 'rosidl_runtime_py', 'intuphys_msgs')];"
            "assert not bad, bad")
    subprocess.run([sys.executable, "-c", code], check=True, env=source_env())
