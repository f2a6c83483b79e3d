"""The no-ROS loop's TensorBoard scalars (core.tensorboard_log.RunLoopScalars as run_loop's callback)
read back with TensorBoard's own reader."""
import pytest

from intuphys_agent.core import Agent, AgentConfig, run_loop
from intuphys_agent.core.tensorboard_log import RunLoopScalars
from intuphys_sim.scenes import load_scene
from intuphys_sim.world import World, WorldConfig

pytest.importorskip("tensorboard")

PER_INTERACTION = ["coverage/action_coverage", "coverage/triples_tried", "loss/prediction", "reward/intrinsic",
                   "error/position", "error/velocity"]


def scalars(log_dir):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    acc = EventAccumulator(str(log_dir), size_guidance={"scalars": 0})  # 0: keep every point
    acc.Reload()
    return {tag: acc.Scalars(tag) for tag in acc.Tags()["scalars"]}


def test_run_loop_writes_every_scalar_at_its_interaction_count(tmp_path):
    cfg = AgentConfig.from_dict({"scene": "three_objects", "action_set": "27", "seed": 0,
                                 "buffers.prediction_capacity": 200_000})
    world = World(load_scene("three_objects"), WorldConfig(mode="stationary", max_force=cfg.max_force))
    agent = Agent(cfg, world.initial_position, world.radii, world.masses)
    log = RunLoopScalars(tmp_path / "tb", agent)
    res = run_loop(world, agent, agent.coverage.K, True, log)  # to full coverage or 1 K interactions
    log.close()
    world.close()
    n = agent.interactions
    got = scalars(tmp_path / "tb")
    assert set(got) == {*PER_INTERACTION, "dqn/loss", "speed/interactions_per_s"}
    for tag in PER_INTERACTION:
        assert [e.step for e in got[tag]] == list(range(1, n + 1)), tag
    assert got["coverage/action_coverage"][-1].value == pytest.approx(res.coverage)
    assert got["coverage/triples_tried"][-1].value == pytest.approx(res.triple_fraction)
    dqn = [e.step for e in got["dqn/loss"]]
    assert dqn and dqn == sorted(set(dqn)) and dqn[-1] == n  # from the first DQN step on, every interaction
    rate = got["speed/interactions_per_s"]
    assert rate and all(e.value > 0 for e in rate) and all(1 <= e.step <= n for e in rate)


def test_add_many_is_one_point_of_each_finite_tag(tmp_path):
    from intuphys_agent.core import tensorboard_log

    w = tensorboard_log.writer(tmp_path / "tb")
    tensorboard_log.add_many(w, {"a": 1.5, "b": float("nan"), "c": -2.0}, 7)
    tensorboard_log.add_many(w, {"a": 3.0, "c": float("inf")}, 8)
    tensorboard_log.add_many(w, {"b": float("nan")}, 9)  # nothing finite: no event
    w.close()
    got = scalars(tmp_path / "tb")
    assert set(got) == {"a", "c"}
    assert [(e.step, e.value) for e in got["a"]] == [(7, 1.5), (8, 3.0)]
    assert [(e.step, e.value) for e in got["c"]] == [(7, -2.0)]
