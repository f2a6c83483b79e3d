"""The closed loop with the pybullet world: determinism, checkpoint round trip, no ROS import."""
import subprocess
import sys

import numpy as np
import pytest

from intuphys_agent.core import Agent, AgentConfig, checkpoint, run_loop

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


def test_loop_reports_loss_reward_and_coverage(world):
    agent = make(world, seed=0)
    infos = []
    run_loop(world, agent, 20, False, infos.append)
    assert all(0.0 <= i.reward <= 1.0 for i in infos) and infos[0].reward == 1.0
    assert all(i.loss >= 0 and np.isfinite(i.predictor_loss) and np.isfinite(i.dqn_loss) for i in infos)
    assert agent.coverage.interactions == 20 and len(agent.prediction_buffer) == 20 and len(agent.actor_buffer) == 20


def test_core_never_imports_ros():
    code = ("import sys; sys.path.insert(0, sys.argv[1]); import intuphys_agent.core, intuphys_agent.core.checkpoint;"
            "bad = [m for m in sys.modules if m.split('.')[0] in ('rclpy', 'rosidl_runtime_py', 'intuphys_msgs')];"
            "assert not bad, bad")
    import pathlib
    src = pathlib.Path(__file__).resolve().parents[2] / "ros_ws" / "src" / "intuphys_agent"
    subprocess.run([sys.executable, "-c", code, str(src)], check=True)
