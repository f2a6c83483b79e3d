"""What the runner follows of a run: agent_status, the losses, the transitions' ids, the recorder's own
counts on /diagnostics (waiting for it at the end), TensorBoard scalars and the progress line."""
from __future__ import annotations

import pathlib
import time

from intuphys_sim.plumbing import envs as environments

RECORDER_STATUS = "intuphys: /recorder"  # the recorder's DiagnosticStatus name (intuphys_sim.plumbing.health)


def recorded_counts(values) -> dict | None:
    """{topic: count} from the recorder's diagnostics (key, value) pairs ("recorded /transition [count]":
    "400"); None if a count is not a plain decimal number (str.isdigit would pass '²', which int refuses)."""
    counts = {}
    for key, value in values:
        if key.startswith("recorded ") and key.endswith(" [count]"):
            if not (value.isascii() and value.isdigit()):
                return None
            counts[key[len("recorded "):-len(" [count]")]] = int(value)
    return counts


def unrecorded(received: dict, recorded: dict | None, envs: int = 1) -> dict:
    """{topic: (recorded, at least)} for each topic the recorder has fewer messages of than it must.

    `received`: what this runner's monitor received per topic (prediction_loss, agent_status); the
    recorder must have at least as many. Each loss answers a transition, each transition a command,
    and each loss gets a reward, so transition and force_command have at least the losses' count and
    intrinsic_reward too. A topic the recorder does not report it does not record (its `topics`
    parameter): not waited for. No report yet (None): everything received is missing."""
    want = dict(received)
    for k in range(envs):
        t = lambda name: "/" + environments.topic(envs, k, name)  # noqa: E731
        want[t("transition")] = max(want.get(t("transition"), 0), received.get(t("prediction_loss"), 0))
        want[t("force_command")] = max(want.get(t("force_command"), 0), want[t("transition")])
        want[t("intrinsic_reward")] = max(want.get(t("intrinsic_reward"), 0), received.get(t("prediction_loss"), 0))
    if recorded is None:
        return {t: (0, n) for t, n in want.items() if n}
    return {t: (recorded[t], n) for t, n in want.items() if t in recorded and recorded[t] < n}


def wait_for_recording(monitor, recorder_alive, timeout: float) -> dict:
    """At a run's quiet end (full coverage or the cap: the actor acts no more), spin until the
    recorder's /diagnostics counts reach what the graph published, at most `timeout` seconds.

    The recorder is outside the lockstep: a recorder that lags or stalls (a slow disk, a starved
    process) is behind by what the writers still hold for it (intuphys_sim.plumbing.qos: depth 1000), and
    that is lost once the nodes exit; waiting here costs one diagnostics period (1 s) at most when
    it has kept up. Returns what summary.json's `recording` says."""
    t0 = time.monotonic()
    told = False
    while True:
        missing = unrecorded(monitor.received, monitor.recorder_counts, monitor.envs)
        waited = time.monotonic() - t0
        if not missing or waited >= timeout or not recorder_alive():
            break
        if waited > 2.0 and not told:
            told = True
            print("\nexperiment: waiting for the recorder: it has recorded "
                  + ", ".join(f"{t} {r} of {n}" for t, (r, n) in sorted(missing.items())), flush=True)
        monitor.spin(0.1)
    out = {"confirmed": not missing, "waited_seconds": round(waited, 1)}
    if missing:
        out["missing"] = {t: n - r for t, (r, n) in sorted(missing.items())}
        why = "the recorder exited" if not recorder_alive() else f"it did not catch up within {timeout:g} s"
        out["reason"] = why
        print(f"\nexperiment: {why}; the recording lacks "
              + ", ".join(f"{n} {t}" for t, n in out["missing"].items()), flush=True)
    elif told:
        print(f"experiment: the recorder caught up after {waited:.1f} s", flush=True)
    return out


POLL = 0.1  # [s]


class Monitor:
    """An rclpy node in the runner that follows agent_status and prediction_loss."""

    def __init__(self, envs: int = 1):
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.node import Node

        from intuphys_msgs.msg import AgentStatus, PredictionLoss
        from intuphys_sim.plumbing import validation as v
        from intuphys_sim.plumbing.executor import LeanExecutor
        from intuphys_sim.plumbing.node_utils import quiet_events
        from intuphys_sim.plumbing.qos import STREAM

        self.rclpy = rclpy
        self.v = v
        self.node = Node("experiment_monitor")
        self.status = []  # (wall time, AgentStatus)
        self.losses = []  # (interaction_id, loss, position_error, velocity_error)
        self.rejected = 0  # messages refused (malformed: they must not stop the run)
        self.envs = envs
        # Messages received per topic (before validation: the recorder records rogue ones too), and the
        # recorder's own counts from its /diagnostics: what wait_for_recording compares.
        self.received: dict[str, int] = {}
        self.recorder_counts: dict[str, int] | None = None
        self.node.create_subscription(AgentStatus, "agent_status", self.on_status, 100)
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self.on_diagnostics, STREAM)
        for k in range(envs):
            topic = lambda name, k=k: environments.topic(envs, k, name)  # noqa: E731
            self.node.create_subscription(PredictionLoss, topic("prediction_loss"),
                                          lambda m, k=k: self.on_loss(m, k), 100)
        # Not transition nor scene_state, the largest messages of the graph, one per interaction: each
        # loss answers a transition (unrecorded()), and a restarted simulator's ids come from its id_file.
        quiet_events(self.node)
        self.executor = LeanExecutor()
        self.executor.add_node(self.node)

    def count(self, topic: str) -> None:
        name = self.node.resolve_topic_name(topic)
        self.received[name] = self.received.get(name, 0) + 1

    def on_diagnostics(self, m) -> None:
        # Only the recorder's status: anything else on /diagnostics is some other node's and is not
        # this runner's concern. One with a malformed count is refused whole (a rogue publisher's).
        for st in m.status:
            if st.name != RECORDER_STATUS:
                continue
            counts = recorded_counts((kv.key, kv.value) for kv in st.values)
            if counts is None:
                self.rejected += 1
            else:
                self.recorder_counts = counts

    def on_status(self, m) -> None:
        self.count("agent_status")
        v = self.v
        if (v.check_unit(coverage=m.action_coverage, triples=m.triples_tried, mean_reward=m.mean_reward,
                         last_reward=m.last_reward) or v.check_nonnegative(mean_loss=m.mean_loss)
                or m.full_coverage_at > m.interactions or not 2 <= m.num_objects <= v.MAX_OBJECTS):
            self.rejected += 1
            return
        self.status.append((time.time(), m))

    def on_loss(self, m, k: int = 0) -> None:
        self.count(environments.topic(self.envs, k, "prediction_loss"))
        if self.v.check_nonnegative(loss=m.loss, position_error=m.position_error, velocity_error=m.velocity_error):
            self.rejected += 1
            return
        # With several environments each row also names its environment (ids are per simulator).
        self.losses.append((m.interaction_id, m.loss, m.position_error, m.velocity_error)
                           + ((k,) if self.envs > 1 else ()))

    def spin(self, seconds: float) -> None:
        """Follow the run for `seconds`: what has arrived is taken every POLL seconds, not at each message (a
        process woken for each one costs several times the CPU: node_utils.run_nodes); the readers' depth
        (100) holds far more than arrives in POLL."""
        end = time.monotonic() + seconds
        while True:
            self.executor.drain()
            left = end - time.monotonic()
            if left <= 0:
                return
            time.sleep(min(POLL, left))


class TensorBoardLog:
    """What the Monitor has received, as TensorBoard scalars in <run_dir>/tensorboard (the
    tags of core/tensorboard_log.py; step = interaction count), written as it comes in."""

    def __init__(self, log_dir: pathlib.Path):
        from intuphys_agent.core import tensorboard_log

        self.tb = tensorboard_log
        self.w = tensorboard_log.writer(log_dir)
        self.rate = tensorboard_log.Rate()
        self.seen_status = self.seen_losses = 0

    def update(self, monitor: Monitor) -> None:
        add = self.tb.add_many  # one event per message, not per tag
        for t, s in monitor.status[self.seen_status:]:
            n = s.interactions
            add(self.w, {"coverage/action_coverage": s.action_coverage, "coverage/triples_tried": s.triples_tried,
                         "loss/mean_prediction": s.mean_loss, "reward/mean": s.mean_reward,
                         "reward/intrinsic": s.last_reward}, n)
            self.rate(self.w, n, t)
        self.seen_status = len(monitor.status)
        # Interaction ids count from 0: id + 1 is the interaction count agent_status gives. With
        # several environments (ids per simulator) the step is the loss's place in the run instead.
        for n, (i, loss, pos, vel, *env) in enumerate(monitor.losses[self.seen_losses:], self.seen_losses + 1):
            step = n if env else i + 1
            add(self.w, {"loss/prediction": loss, "error/position": pos, "error/velocity": vel}, step)
        self.seen_losses = len(monitor.losses)

    def close(self) -> None:
        self.w.close()


def progress_line(status, t0: float, n0: int) -> str:
    t, s = status
    rate = (s.interactions - n0) / max(1e-9, t - t0)
    return (f"interactions {s.interactions:6d} | coverage {s.action_coverage:6.1%} | triples {s.triples_tried:6.1%} "
            f"| loss {s.mean_loss:8.4f} | reward {s.mean_reward:5.3f} | {rate:6.1f} it/s")


def rate(status) -> float | None:
    """Interactions per second of this session, first to last status (startup excluded)."""
    if len(status) < 2:
        return None
    top = max(s.interactions for _, s in status)
    (t0, s0), (t1, s1) = status[0], next(x for x in status if x[1].interactions == top)
    return round((s1.interactions - s0.interactions) / max(1e-9, t1 - t0), 2)
