"""TensorBoard scalars of a run (`tensorboard --logdir runs`), step = interaction count.

The same tags for the graph (experiment runner, from agent_status and prediction_loss;
the actor adds dqn/loss) and for the no-ROS loop (`RunLoopScalars` as run_loop's
callback), so the two kinds of run plot on the same axes:

    coverage/action_coverage   coverage/triples_tried
    loss/prediction            the paper's loss of each transition before training on it [m + m/s]
    loss/mean_prediction       its mean over the actor's status window (graph only)
    reward/intrinsic           R of each interaction      reward/mean (graph only)
    error/position [m]         error/velocity [m/s]       1-frame errors of each transition
    dqn/loss                   last DQN step's loss (no value before the first step)
    speed/interactions_per_s   over the last RATE_PERIOD of wall time

torch.utils.tensorboard is imported when a writer is made, not with this module.
"""
from __future__ import annotations

import math
import pathlib
import time

RATE_PERIOD = 1.0  # [s] of wall time per interactions/s point: one per interaction would be all noise
FLUSH_SECS = 5  # a live `tensorboard` sees a run this far behind at most


def writer(log_dir):
    from torch.utils.tensorboard import SummaryWriter

    pathlib.Path(log_dir).mkdir(parents=True, exist_ok=True)
    return SummaryWriter(log_dir=str(log_dir), flush_secs=FLUSH_SECS)


def add(w, tag: str, value, step: int) -> None:
    """One scalar; NaN (no DQN step yet, an empty window) is left out rather than plotted as a gap."""
    value = float(value)
    if math.isfinite(value):
        w.add_scalar(tag, value, int(step))


def add_many(w, values: dict, step: int) -> None:
    """Several scalars of one step in one event (NaN left out, as in add): the runner writes 8 tags per
    interaction, and each add_scalar is an event of its own (about 30 us of CPU each here, and a hand-off
    to the writer's thread); TensorBoard reads an event with several values as one point of each tag."""
    from torch.utils.tensorboard.summary import Summary  # tensorboard's protobuf, as torch's writer takes it

    kept = [Summary.Value(tag=tag, simple_value=float(v)) for tag, v in values.items() if math.isfinite(float(v))]
    if kept:
        # torch's SummaryWriter has no public call for a summary of several values; add_scalar makes one
        # Summary and hands it to this same file writer (torch.utils.tensorboard.writer, torch 2.13).
        w._get_file_writer().add_summary(Summary(value=kept), int(step))


class Rate:
    """Interactions per second, one point per RATE_PERIOD of wall time."""

    def __init__(self):
        self.t0 = self.n0 = None

    def __call__(self, w, interactions: int, now: float | None = None) -> None:
        now = time.monotonic() if now is None else now
        if self.t0 is None:
            self.t0, self.n0 = now, interactions
        elif now - self.t0 >= RATE_PERIOD:
            add(w, "speed/interactions_per_s", (interactions - self.n0) / (now - self.t0), interactions)
            self.t0, self.n0 = now, interactions


class RunLoopScalars:
    """core.agent.run_loop's callback: the scalars of each StepInfo into `log_dir`."""

    def __init__(self, log_dir, agent):
        self.agent = agent
        self.w = writer(log_dir)
        self.rate = Rate()

    def __call__(self, info) -> None:
        n = self.agent.interactions
        add_many(self.w, {"coverage/action_coverage": info.coverage,
                          "coverage/triples_tried": self.agent.coverage.triple_fraction(),
                          "loss/prediction": info.loss, "reward/intrinsic": info.reward,
                          "error/position": info.pos_err, "error/velocity": info.vel_err,
                          "dqn/loss": info.dqn_loss}, n)
        self.rate(self.w, n)

    def close(self) -> None:
        self.w.close()
