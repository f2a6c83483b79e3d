"""The no-ROS loop's TensorBoard scalars read back with TensorBoard's own reader."""
import pathlib
import sys

import pytest

pytest.importorskip("tensorboard")
ROOT = pathlib.Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "benchmarks"))

PER_INTERACTION = ["coverage/action_coverage", "coverage/triples_tried", "loss/prediction", "reward/intrinsic",
                   "error/position", "error/velocity"]


def scalars(log_dir):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    acc = EventAccumulator(str(log_dir), size_guidance={"scalars": 0})  # 0: keep every point
    acc.Reload()
    return {tag: acc.Scalars(tag) for tag in acc.Tags()["scalars"]}


def test_core_loop_writes_every_scalar_at_its_interaction_count(tmp_path):
    import core_loop

    out = core_loop.main(["--cap", "1", "--eval", "5", "--quiet", "--tensorboard", str(tmp_path / "tb")])
    n = out["interactions"]
    got = scalars(tmp_path / "tb")
    assert set(got) == {*PER_INTERACTION, "dqn/loss", "speed/interactions_per_s"}
    for tag in PER_INTERACTION:
        assert [e.step for e in got[tag]] == list(range(1, n + 1)), tag
    assert got["coverage/action_coverage"][-1].value == pytest.approx(out["coverage"])
    assert got["coverage/triples_tried"][-1].value == pytest.approx(out["triples_tried"])
    dqn = [e.step for e in got["dqn/loss"]]
    assert dqn and dqn == sorted(set(dqn)) and dqn[-1] == n  # from the first DQN step on, every interaction
    rate = got["speed/interactions_per_s"]
    assert rate and all(e.value > 0 for e in rate) and all(1 <= e.step <= n for e in rate)
