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
Anything else is refused and counted (intuphys_sim.health), so no message can
crash the node or make it discard what it learned. A transition ahead of the
latest scene_state this node has seen waits for it (a few at most).
"""
from __future__ import annotations

import pathlib

from intuphys_msgs.msg import PredictionLoss, SceneState, Transition
from rclpy.node import Node

from intuphys_sim import validation as v
from intuphys_sim.conversions import arrays, vector_array
from intuphys_sim.health import NodeHealth
from intuphys_sim.params import Spec, declare
from intuphys_sim.qos import INBOX, LATCHED_INBOX, STREAM

from .core.roles import PredictorRole, RoleCache
from .node_common import checkpoint_path, declare_agent_config, declare_common, run

class PredictorNode(Node):
    NODE_NAME = "predictor"

    def __init__(self):
        super().__init__(self.NODE_NAME)
        self.config = declare_agent_config(self, skip_prefixes=("dqn.", "motivator.", "ucb_c", "selector"))
        self.params = declare_common(self)
        self.initial = declare(self, {"initial_checkpoint": Spec("", "start from this predictor checkpoint (e.g. "
                                                                 "from train_offline) if no run checkpoint")})[
            "initial_checkpoint"]
        self.ckpt = checkpoint_path(self.params, self.NODE_NAME)
        self.roles = RoleCache(lambda *scene: PredictorRole(self.config, *scene))
        self.role: PredictorRole | None = None
        for path in ([self.ckpt] if self.ckpt and self.params["resume"] else []) + ([self.initial] if self.initial else []):
            if pathlib.Path(path).is_file():
                self.role = PredictorRole.load(path)
                self.roles.add(self.role)
                self.get_logger().info(f"resumed from {path} ({self.role.interactions} transitions learned)")
                break
        self.gate = v.TransitionGate()
        self.health = NodeHealth(self, self.status)
        # Subscriptions first: once this node's publisher is visible, it already listens.
        self.create_subscription(SceneState, "scene_state", self.on_state, LATCHED_INBOX)
        self.create_subscription(Transition, "transition", self.on_transition, INBOX)
        self.pub = self.create_publisher(PredictionLoss, "prediction_loss", STREAM)

    def status(self):
        if self.gate.scene is None:
            return "OK", "waiting for the simulator's scene_state", {}
        return "OK", f"learning {self.gate.scene.name!r}", {
            "scene": self.gate.scene.name, "transitions learned": self.role.interactions, "last interaction_id": self.gate.last_id,
            "last training loss": self.role.last_train_loss, "transitions held [count]": self.gate.holding}

    def on_state(self, msg: SceneState) -> None:
        problem, scene, objects = v.read_scene_state(msg, arrays)
        if problem:
            return self.health.reject("scene_state", *problem)
        other_scene = not scene.same(self.gate.scene)
        self.gate.on_state(scene, msg.interaction_id, msg.max_force)
        if other_scene:
            self.role, new = self.roles.get(scene.initial_position, scene.radius, scene.mass)
            self.get_logger().info(f"{'predictor' if new else 'back to the predictor'} for scene {msg.scene!r} "
                                   f"({scene.num_objects} spheres, {self.role.interactions} transitions learned)")
        for verdict in self.gate.release(arrays):
            self.learn(*verdict)

    def on_transition(self, msg: Transition) -> None:
        for verdict in self.gate.offer(msg, arrays):
            self.learn(*verdict)

    def learn(self, msg: Transition, problem, b, a) -> None:
        if problem:
            return self.health.reject("transition", *problem)
        c = msg.command
        sample = (b["position"], b["velocity"], a["position"], a["velocity"], c.focus, c.relation,
                  vector_array(c.force))
        info = self.role.evaluate(*sample)
        out = PredictionLoss(header=msg.header, interaction_id=msg.interaction_id, focus=c.focus,
                             relation=c.relation, action=c.action, reset=msg.reset, loss=float(info.loss[0]),
                             position_error=float(info.pos_err[0]), velocity_error=float(info.vel_err[0]))
        # Publish before training: the motivator and actor work while this process trains.
        self.pub.publish(out)
        self.health.rates.add("transitions")
        self.role.store(*sample)
        self.role.train()
        if self.ckpt and self.role.interactions % self.params["checkpoint_every"] == 0:
            self.role.save(self.ckpt)

    def destroy_node(self):
        if self.ckpt and self.role is not None:
            self.role.save(self.ckpt)
        super().destroy_node()


def main(args=None):
    run(PredictorNode, args)


if __name__ == "__main__":
    main()
