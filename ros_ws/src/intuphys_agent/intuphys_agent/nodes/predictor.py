"""ROS 2 node `predictor`: the graph physics network (paper Sec. "Position & Velocity Decoders").

Subscribes `transition`; for each one computes the paper's loss of the focus and
relation objects under the current network (before training on it, so the loss
measures how surprising the push was), publishes `prediction_loss`, stores the
transition in the prediction replay buffer and trains. All maths is in
core.roles.PredictorRole.

The scene it learns is the one the simulator's latched `scene_state` names; a
transition is taken only if it fits that scene (object count, spheres, finite
values in range, force within max_force, focus and relation valid) and is the
interaction the simulator is running (not older than its state, not a repeat).
Anything else is refused and counted (intuphys_sim.plumbing.health), so no message can
crash the node or make it discard what it learned. A transition ahead of the
latest scene_state this node has seen waits for it (a few at most).

`initial_checkpoint` starts it from a trained predictor (train_offline); a missing or foreign file
stops it at start. That predictor serves the scene it was trained on; with
`initial_checkpoint_any_scene` any other scene starts from its weights too (zero-shot,
PredictorRole.carried_to), instead of untrained.

With `envs` E > 1 it learns from every environment (intuphys_sim.plumbing.envs): it follows
`env<k>/scene_state` and `env<k>/transition` for each k, each environment through its
own gate (its own interaction ids), and answers on `env<k>/prediction_loss`; one
network and one replay buffer take them all. With the AgentConfig field
`parallel_updates` = 'per_round' or 'predictor_per_round' it trains once per E
transitions, on a batch that holds those E newest ones (`train(latest=E)`), instead of
once per transition.
"""
from __future__ import annotations

import pathlib

import numpy as np
from rclpy.node import Node

from intuphys_agent.core.roles import PredictorRole, RoleCache
from intuphys_agent.nodes.common import checkpoint_path, declare_agent_config, declare_common, run
from intuphys_msgs.msg import PredictionLoss, SceneState, Transition
from intuphys_sim.plumbing import envs as environments
from intuphys_sim.plumbing import validation as v
from intuphys_sim.plumbing.conversions import arrays, vector_array
from intuphys_sim.plumbing.health import NodeHealth
from intuphys_sim.plumbing.node_utils import subscribe_decoded
from intuphys_sim.plumbing.params import declare
from intuphys_sim.plumbing.qos import INBOX, LATCHED_INBOX, STREAM
from intuphys_sim.plumbing.readers import ReaderGate, readers_spec
from intuphys_sim.spec import Spec

LOSS_READERS = readers_spec("prediction_loss", "motivator, recorder, a runner's monitor, ...")


class Env:
    """What the predictor keeps of one environment: its gate (its interaction ids), its scene's role."""

    def __init__(self, k: int):
        self.k, self.gate, self.role, self.pub = k, v.TransitionGate(), None, None


class PredictorNode(Node):
    NODE_NAME = "predictor"

    def __init__(self):
        super().__init__(self.NODE_NAME)
        self.config = declare_agent_config(self, skip_prefixes=PredictorRole.UNUSED)
        self.params = declare_common(self)
        start = declare(self, {
            "initial_checkpoint": Spec("", "start from this predictor checkpoint (e.g. from train_offline) if no "
                                           "run checkpoint"),
            "initial_checkpoint_any_scene": Spec(False, "a scene the initial_checkpoint was not trained on (another "
                                                        "object count, places, radii or masses) starts from its "
                                                        "weights, zero-shot, instead of untrained")})
        self.initial, self.any_scene = start["initial_checkpoint"], start["initial_checkpoint_any_scene"]
        self.ckpt = checkpoint_path(self.params, self.NODE_NAME)
        self.roles = RoleCache(self.make_role)
        self.role: PredictorRole | None = None
        self.initial_role: PredictorRole | None = None  # the initial_checkpoint's (None: resumed, or none given)
        self.other_scene_said = False  # the warning that it does not fit the scene: once
        resumed = [self.ckpt] if self.ckpt and self.params["resume"] else []
        for path in resumed + ([self.initial] if self.initial else []):
            if path == self.initial and not pathlib.Path(path).is_file():
                # A typo here would otherwise start an untrained predictor without a word.
                raise ValueError(f"initial_checkpoint {path!r}: no such file (a predictor checkpoint: "
                                 "train_offline --out, or a run's checkpoints/predictor.pt)")
            if pathlib.Path(path).is_file():
                try:
                    self.role = PredictorRole.load(path)
                except Exception as err:  # noqa: BLE001 - a foreign or damaged file: one line, not a traceback
                    if path != self.initial:
                        raise
                    raise ValueError(f"initial_checkpoint {path!r}: not a predictor checkpoint ({err})") from None
                self.roles.add(self.role)
                self.initial_role = self.role if path == self.initial else None
                self.get_logger().info(f"resumed from {path} ({self.role.interactions} transitions learned)")
                break
        own = declare(self, {"envs": environments.ENVS, "loss_readers": LOSS_READERS})
        self.num_envs = own["envs"]
        self.untrained = 0  # transitions stored since the last training step (per_round)
        # With E > 1 a round's transitions arrive together: those already waiting are evaluated in one
        # forward pass, as the no-ROS loop's observe_many evaluates a round, instead of one pass each. A
        # guard condition runs the batch in the executor's next wake-up, after every transition that has
        # arrived by then (any executor serves it; E = 1 learns at once, with no extra wake-up).
        self.pending: list = []
        self.flush_guard = self.create_guard_condition(self.flush) if self.num_envs > 1 else None
        self.envs = [Env(k) for k in range(self.num_envs)]
        self.health = NodeHealth(self, self.status)
        for env in self.envs:
            topic = lambda name, k=env.k: environments.topic(self.num_envs, k, name)  # noqa: E731
            # Subscriptions first: once this node's publisher is visible, it already listens.
            subscribe_decoded(self, SceneState, topic("scene_state"), lambda m, e=env: self.on_state(e, m),
                              LATCHED_INBOX)
            subscribe_decoded(self, Transition, topic("transition"), lambda m, e=env: self.on_transition(e, m), INBOX)
            env.pub = ReaderGate(self, self.create_publisher(PredictionLoss, topic("prediction_loss"), STREAM),
                                 own["loss_readers"])

    def make_role(self, initial_position, radii, masses, scene: str | None = None) -> PredictorRole:
        if self.any_scene and self.initial_role is not None:
            return self.initial_role.carried_to(initial_position, radii, masses, scene)
        return PredictorRole(self.config, initial_position, radii, masses)

    def status(self):
        served = [e for e in self.envs if e.gate.scene is not None]
        if not served:
            return "OK", "waiting for the simulator's scene_state", {}
        first = served[0]
        values = {"scene": first.gate.scene.name, "transitions learned": first.role.interactions,
                  "last interaction_id": first.gate.last_id, "last training loss": first.role.last_train_loss,
                  "transitions held [count]": sum(e.gate.holding for e in self.envs)}
        if self.num_envs > 1:
            values["environments served"] = len(served)
            values.update({f"env{e.k} last interaction_id": e.gate.last_id for e in served})
        values.update({environments.state_key(self.num_envs, e.k): e.gate.state_id for e in served})
        return "OK", f"learning {first.gate.scene.name!r}", values

    def on_state(self, env: Env, msg: SceneState) -> None:
        problem, scene, objects = v.read_scene_state(msg, arrays)
        if problem:
            return self.health.reject(environments.topic(self.num_envs, env.k, "scene_state"), *problem)
        other_scene = not scene.same(env.gate.scene)
        if env.gate.on_state(scene, msg.interaction_id, msg.max_force) and not other_scene:
            self.health.publish_now()  # a restarted simulator: the actor waits to hear that this node has its state
        if other_scene:
            env.role, new = self.roles.get(scene.initial_position, scene.radius, scene.mass, scene=msg.scene)
            self.role = env.role
            self.get_logger().info(f"{environments.label(self.num_envs, env.k)}"
                                   f"{'predictor' if new else 'back to the predictor'} for scene {msg.scene!r} "
                                   f"({scene.num_objects} spheres, {env.role.interactions} transitions learned)")
            if new and self.any_scene and self.initial_role is not None:
                self.get_logger().info(f"{msg.scene!r} starts from the weights of initial_checkpoint {self.initial!r} "
                                       f"(trained on {self.initial_role.num_objects} spheres; "
                                       "initial_checkpoint_any_scene)")
            elif new and self.initial_role is not None and not self.other_scene_said:
                self.get_logger().warning(
                    f"initial_checkpoint {self.initial!r} was trained on another scene "
                    f"({self.initial_role.num_objects} spheres, or other places, radii or masses) than "
                    f"{msg.scene!r}: this scene's predictor starts untrained (initial_checkpoint_any_scene:=true "
                    "starts it from those weights)")
                self.other_scene_said = True  # once: a rogue scene_state must not make it a flood
            # Said at once, not at the next second: an actor waiting on this node (one started again by
            # hand) learns that it is up and has the scene (nodes.actor: newcomers).
            self.health.publish_now()
        for verdict in env.gate.release(arrays):
            self.take(env, verdict)

    def on_transition(self, env: Env, msg: Transition) -> None:
        for verdict in env.gate.offer(msg, arrays):
            self.take(env, verdict)

    def take(self, env: Env, verdict) -> None:
        if self.flush_guard is None:
            return self.learn([(env, verdict)])
        if not self.pending:
            self.flush_guard.trigger()
        self.pending.append((env, verdict))

    def flush(self) -> None:
        batch, self.pending = self.pending, []
        self.learn(batch)

    def learn(self, items: list) -> None:
        """Evaluate, publish, store and train on transitions in their order of arrival. Consecutive ones share
        a forward pass while no training step falls between them (so each loss is what it would be one by
        one: before training on any of them), each from another environment, all of one scene."""
        chunk = []
        for env, (msg, problem, b, a) in items:
            if problem:
                self.health.reject(environments.topic(self.num_envs, env.k, "transition"), *problem)
                continue
            room = self.num_envs - self.untrained if self.config.predictor_per_round else 1
            if chunk and (len(chunk) >= room or env.role is not chunk[0][0].role
                          or any(e is env for e, *_ in chunk)):
                self.learn_chunk(chunk)
                chunk = []
            c = msg.command
            chunk.append((env, msg, (b["position"], b["velocity"], a["position"], a["velocity"], c.focus,
                                     c.relation, vector_array(c.force))))
        if chunk:
            self.learn_chunk(chunk)

    def learn_chunk(self, chunk: list) -> None:
        role = chunk[0][0].role
        samples = [sample for _, _, sample in chunk]
        # one pass for the chunk: states [B, N, 3], focus/relation [B], force [B, 3]; info.loss: [B]
        info = role.evaluate(*samples[0]) if len(samples) == 1 else role.evaluate(
            *(np.stack([s[f] for s in samples]) for f in range(7)))
        for k, (env, msg, sample) in enumerate(chunk):
            c = msg.command
            out = PredictionLoss(header=msg.header, interaction_id=msg.interaction_id, focus=c.focus,
                                 relation=c.relation, action=c.action, reset=msg.reset, loss=float(info.loss[k]),
                                 position_error=float(info.pos_err[k]), velocity_error=float(info.vel_err[k]))
            # Publish before training: the motivator and actor work while this process trains.
            env.pub.publish(out)
            self.health.rates.add("transitions")
            role.store(*sample)
            if self.config.predictor_per_round:
                # One training step per round of E transitions (one from each environment, when all are
                # alive), its batch holding the E newest: the same data as E steps, at 1/E the cost.
                self.untrained += 1
                if self.untrained >= self.num_envs:
                    role.train(latest=self.untrained)
                    self.untrained = 0
            else:
                role.train()
            if self.ckpt and role.interactions % self.params["checkpoint_every"] == 0:
                role.save(self.ckpt)

    def destroy_node(self):
        if self.ckpt and self.role is not None:
            self.role.save(self.ckpt)
        super().destroy_node()


def main(args=None):
    run(PredictorNode, args)


if __name__ == "__main__":
    main()
