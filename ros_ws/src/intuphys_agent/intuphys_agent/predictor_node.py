"""ROS 2 node `predictor`: the graph physics network (paper Sec. "Position & Velocity Decoders").

Subscribes `transition`; for each one computes the paper's loss of the focus and
relation objects under the current network (before training on it, so the loss
measures how surprising the push was), publishes `prediction_loss`, stores the
transition in the prediction replay buffer and trains. All maths is in
core.roles.PredictorRole.
"""
from __future__ import annotations

import pathlib

from intuphys_msgs.msg import PredictionLoss, Transition
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node

from intuphys_sim.conversions import arrays, vector_array
from intuphys_sim.qos import STREAM

from .core.roles import PredictorRole
from .node_common import checkpoint_path, declare_agent_config, declare_common, run


class PredictorNode(Node):
    NODE_NAME = "predictor"

    def __init__(self):
        super().__init__(self.NODE_NAME)
        self.config = declare_agent_config(self, skip_prefixes=("dqn.", "motivator.", "ucb_c", "selector"))
        self.params = declare_common(self)
        self.initial = self.declare_parameter("initial_checkpoint", "", ParameterDescriptor(
            description="start from this predictor checkpoint (e.g. from train_offline) if no run checkpoint")).value
        self.ckpt = checkpoint_path(self.params, self.NODE_NAME)
        self.role: PredictorRole | None = None
        for path in ([self.ckpt] if self.ckpt and self.params["resume"] else []) + ([self.initial] if self.initial else []):
            if pathlib.Path(path).is_file():
                self.role = PredictorRole.load(path)
                self.get_logger().info(f"resumed from {path} ({self.role.interactions} transitions learned)")
                break
        # Subscription first: once this node's publisher is visible, it already listens.
        self.create_subscription(Transition, "transition", self.on_transition, STREAM)
        self.pub = self.create_publisher(PredictionLoss, "prediction_loss", STREAM)

    def on_transition(self, msg: Transition) -> None:
        b, a = arrays(msg.before), arrays(msg.after)
        if self.role is None or not self.role.matches(b["initial_position"], b["radius"], b["mass"]):
            if self.role is not None:
                self.get_logger().warning("the scene changed (other spheres): starting a new predictor")
            self.role = PredictorRole(self.config, b["initial_position"], b["radius"], b["mass"])
            self.get_logger().info(f"predictor for {len(b['radius'])} spheres")
        c = msg.command
        sample = (b["position"], b["velocity"], a["position"], a["velocity"], c.focus, c.relation,
                  vector_array(c.force))
        info = self.role.evaluate(*sample)
        out = PredictionLoss(header=msg.header, interaction_id=msg.interaction_id, focus=c.focus,
                             relation=c.relation, action=c.action, reset=msg.reset, loss=float(info.loss[0]),
                             position_error=float(info.pos_err[0]), velocity_error=float(info.vel_err[0]))
        # Publish before training: the motivator and actor work while this process trains.
        self.pub.publish(out)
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
