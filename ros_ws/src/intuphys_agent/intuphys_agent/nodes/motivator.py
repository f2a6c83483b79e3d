"""ROS 2 node `motivator`: the internal motivator (paper Eq. phi and normR).

Subscribes `prediction_loss`, publishes `intrinsic_reward` with R = phi(loss) / U
in [0, 1]; the maths (phi, the upper bound U, robust to one outlier) is
core.motivator.Motivator.

A loss is taken only for an interaction the graph is running: the motivator also
follows `scene_state` and `transition` (published by the simulator, which checked
the command; a transition must pass the same gate as in the predictor,
intuphys_sim.plumbing.validation.TransitionGate), and a loss must name an interaction id
it has seen there, not yet rewarded, with the same focus, relation and action,
and be finite and >= 0 (-0.0 included: no loss is negative zero). A loss that
comes before its transition waits for it (a few at most). Everything else is refused and counted
(intuphys_sim.plumbing.health): one bad message can neither crash the node nor set U for good.

With `envs` E > 1 one motivator (one upper bound U) serves every environment
(intuphys_sim.plumbing.envs): it follows `env<k>/scene_state`, `env<k>/transition` and
`env<k>/prediction_loss` for each k, each environment with its own gate, ids and held
losses, and answers on `env<k>/intrinsic_reward`.

With `reward_readers` N > 0 its rewards are held until intrinsic_reward has matched N
readers (intuphys_sim.plumbing.readers): a (re)started motivator's first rewards reach them all.

Its checkpoint is `motivator.json` in checkpoint_dir: four numbers, so the node never imports
torch (2.5 s of CPU at every start on the test machines). A `motivator.pt` written by an
earlier version (torch.save) is still resumed from when there is no JSON file.
"""
from __future__ import annotations

import collections
import json

from rclpy.node import Node

from intuphys_agent.core.config import MotivatorConfig
from intuphys_agent.core.motivator import Motivator
from intuphys_agent.nodes.common import checkpoint_path, declare_common, run
from intuphys_agent.nodes.parameters import declare_config
from intuphys_msgs.msg import IntrinsicReward, PredictionLoss, SceneState, Transition
from intuphys_sim.plumbing import envs as environments
from intuphys_sim.plumbing import validation as v
from intuphys_sim.plumbing.conversions import arrays
from intuphys_sim.plumbing.health import NodeHealth
from intuphys_sim.plumbing.node_utils import subscribe_decoded
from intuphys_sim.plumbing.params import declare
from intuphys_sim.plumbing.qos import INBOX, LATCHED_INBOX, STREAM
from intuphys_sim.plumbing.readers import ReaderGate, readers_spec

REWARD_READERS = readers_spec("intrinsic_reward", "actor, recorder, ...")
RECENT = 16  # transitions remembered (and losses held) for matching; the loop runs one at a time


class Env:
    """What the motivator keeps of one environment: its gate, commands seen, losses held, ids answered."""

    def __init__(self, k: int):
        self.k = k
        # id -> (focus, relation, action)
        self.commands: collections.OrderedDict[int, tuple] = collections.OrderedDict()
        self.held: collections.OrderedDict[int, list[PredictionLoss]] = collections.OrderedDict()
        self.answered: collections.deque = collections.deque(maxlen=RECENT)
        self.gate = v.TransitionGate()
        self.pub = None


class MotivatorNode(Node):
    NODE_NAME = "motivator"

    def __init__(self):
        super().__init__(self.NODE_NAME)
        # Named motivator.* as in AgentConfig, so one params file reads the same for every node.
        self.motivator = Motivator(declare_config(self, MotivatorConfig(), prefix="motivator."))
        self.params = declare_common(self)
        legacy = checkpoint_path(self.params, self.NODE_NAME)  # motivator.pt, from torch.save
        self.ckpt = legacy.with_suffix(".json") if legacy else None
        found = next((f for f in (self.ckpt, legacy) if f and f.is_file()), None) if self.params["resume"] else None
        if found:
            state = self.read(found)
            self.motivator.load_state_dict(state["motivator"])
            self.count = int(state["count"])
            self.get_logger().info(f"resumed from {found} (U = {self.motivator.upper_bound:.4g})")
        else:
            self.count = 0
        self.outliers_logged = self.motivator.outliers
        own = declare(self, {"envs": environments.ENVS, "reward_readers": REWARD_READERS})
        self.num_envs = own["envs"]
        self.envs = [Env(k) for k in range(self.num_envs)]
        self.health = NodeHealth(self, self.status)
        for env in self.envs:
            topic = lambda name, k=env.k: environments.topic(self.num_envs, k, name)  # noqa: E731
            # Subscriptions first: once this node's publisher is visible, it already listens.
            subscribe_decoded(self, SceneState, topic("scene_state"), lambda m, e=env: self.on_state(e, m),
                              LATCHED_INBOX)
            subscribe_decoded(self, Transition, topic("transition"), lambda m, e=env: self.on_transition(e, m), INBOX)
            self.create_subscription(PredictionLoss, topic("prediction_loss"), lambda m, e=env: self.on_loss(e, m),
                                     INBOX)
            env.pub = ReaderGate(self, self.create_publisher(IntrinsicReward, topic("intrinsic_reward"), STREAM),
                                 own["reward_readers"])

    def topic(self, env: Env, name: str) -> str:
        return environments.topic(self.num_envs, env.k, name)

    def status(self):
        m = self.motivator
        scene = next((e.gate.scene.name for e in self.envs if e.gate.scene), None)
        values = {**({"scene": scene} if scene else {}), "upper bound U": m.upper_bound,
                  "running max of phi(loss)": m.running_max, "outliers capped [count]": m.outliers,
                  "losses held [count]": sum(len(x) for e in self.envs for x in e.held.values()),
                  "transitions held [count]": sum(e.gate.holding for e in self.envs)}
        if self.num_envs > 1:
            values["environments served"] = sum(e.gate.scene is not None for e in self.envs)
        values.update({environments.state_key(self.num_envs, e.k): e.gate.state_id for e in self.envs
                       if e.gate.scene is not None})
        if scene is None:
            return "OK", "waiting for the simulator's scene_state", values
        return "OK", f"{self.count} rewards published", values

    def on_state(self, env: Env, msg: SceneState) -> None:
        problem, scene, objects = v.read_scene_state(msg, arrays)
        if problem:
            return self.health.reject(self.topic(env, "scene_state"), *problem)
        first = env.gate.scene is None
        restarted = env.gate.on_state(scene, msg.interaction_id, msg.max_force)
        if restarted:
            # Another scene or a restarted simulator: its ids start again, the old ones mean nothing.
            for old_id, losses in env.held.items():
                for _ in losses:
                    self.health.reject(self.topic(env, "prediction_loss"), "no such interaction",
                                       f"interaction {old_id} is of the scene or run before")
            env.commands.clear()
            env.answered.clear()
            env.held.clear()
        if first or restarted:
            # Said at once: an actor waiting on a motivator started again by hand, or on the learners to
            # have the state of a simulator started again, goes on (nodes.actor).
            self.health.publish_now()
        for verdict in env.gate.release(arrays):
            self.take(env, *verdict)

    def on_transition(self, env: Env, msg: Transition) -> None:
        for verdict in env.gate.offer(msg, arrays):
            self.take(env, *verdict)

    def take(self, env: Env, msg: Transition, problem, _before, _after) -> None:
        if problem:
            return self.health.reject(self.topic(env, "transition"), *problem)
        c = msg.command
        env.commands[msg.interaction_id] = (c.focus, c.relation, c.action)
        while len(env.commands) > RECENT:
            env.commands.popitem(last=False)
        for loss in env.held.pop(msg.interaction_id, []):
            self.on_loss(env, loss)

    def check(self, env: Env, msg: PredictionLoss) -> v.Problem:
        problem = v.check_nonnegative(loss=msg.loss, position_error=msg.position_error,
                                      velocity_error=msg.velocity_error)
        if problem:
            return problem
        if msg.interaction_id in env.answered:
            return "repeated interaction_id", f"interaction {msg.interaction_id} was rewarded already"
        if env.commands[msg.interaction_id] != (msg.focus, msg.relation, msg.action):
            return "other command", (f"(focus, relation, action) ({msg.focus}, {msg.relation}, {msg.action}) is not "
                                     f"interaction {msg.interaction_id}'s {env.commands[msg.interaction_id]}")
        return None

    def on_loss(self, env: Env, msg: PredictionLoss) -> None:
        if msg.interaction_id not in env.commands and msg.interaction_id not in env.answered:
            # Its transition may still be on its way (another topic): hold it, a few ids at most;
            # every loss held for an id is checked when the transition comes (the first good one wins).
            env.held.setdefault(msg.interaction_id, []).append(msg)
            if len(env.held) > RECENT:
                old_id, old = env.held.popitem(last=False)
                for _ in old:
                    self.health.reject(self.topic(env, "prediction_loss"), "no such interaction",
                                       f"no transition {old_id} came; the graph is not running it")
            return
        problem = self.check(env, msg)
        if problem:
            return self.health.reject(self.topic(env, "prediction_loss"), *problem)
        del env.commands[msg.interaction_id]
        env.answered.append(msg.interaction_id)
        reward = float(self.motivator.reward(msg.loss))
        if self.motivator.outliers > self.outliers_logged:
            self.outliers_logged = self.motivator.outliers
            self.get_logger().warning(
                f"interaction {msg.interaction_id}: loss {msg.loss:.4g} is over {self.motivator.config.outlier_ratio:g}"
                f" x the largest before; U is capped at {self.motivator.upper_bound:.4g} "
                f"({self.motivator.outliers} such losses so far)", throttle_duration_sec=1.0)
        env.pub.publish(IntrinsicReward(header=msg.header, interaction_id=msg.interaction_id, focus=msg.focus,
                                         relation=msg.relation, action=msg.action, reward=reward, loss=msg.loss,
                                         upper_bound=float(self.motivator.upper_bound), reset=msg.reset))
        self.health.rates.add("rewards")
        self.count += 1
        if self.ckpt and self.count % self.params["checkpoint_every"] == 0:
            self.save()

    @staticmethod
    def read(path):
        if path.suffix == ".pt":
            import torch  # only for a checkpoint of an earlier version

            return torch.load(path, weights_only=False)
        try:
            return json.loads(path.read_text())
        except (OSError, ValueError) as err:
            raise ValueError(f"{path}: not a motivator checkpoint ({err}); move it away to start afresh") from err

    def save(self) -> None:
        self.ckpt.parent.mkdir(parents=True, exist_ok=True)
        tmp = self.ckpt.with_suffix(".json.tmp")
        state = {"motivator": self.motivator.state_dict(), "count": self.count}
        tmp.write_text(json.dumps(state, indent=1, default=lambda x: x.item()))  # numpy scalars as numbers
        tmp.replace(self.ckpt)  # atomic: a kill leaves the last complete checkpoint

    def destroy_node(self):
        if self.ckpt:
            self.save()
        super().destroy_node()


def main(args=None):
    run(MotivatorNode, args)


if __name__ == "__main__":
    main()
