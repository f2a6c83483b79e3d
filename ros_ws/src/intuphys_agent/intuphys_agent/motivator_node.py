"""ROS 2 node `motivator`: the internal motivator (paper Eq. phi and normR).

Subscribes `prediction_loss`, publishes `intrinsic_reward` with R = phi(loss) / U
in [0, 1]; the maths (phi, the upper bound U) is core.motivator.Motivator.
"""
from __future__ import annotations

import pathlib

import torch
from intuphys_msgs.msg import IntrinsicReward, PredictionLoss
from rclpy.node import Node

from intuphys_sim.qos import STREAM

from .core.config import MotivatorConfig
from .core.motivator import Motivator
from .node_common import checkpoint_path, declare_common, run
from .ros_params import declare_config


class MotivatorNode(Node):
    NODE_NAME = "motivator"

    def __init__(self):
        super().__init__(self.NODE_NAME)
        # Named motivator.* as in AgentConfig, so one params file reads the same for every node.
        self.motivator = Motivator(declare_config(self, MotivatorConfig(), prefix="motivator."))
        self.params = declare_common(self)
        self.ckpt = checkpoint_path(self.params, self.NODE_NAME)
        if self.ckpt and self.params["resume"] and self.ckpt.is_file():
            state = torch.load(self.ckpt, weights_only=False)
            self.motivator.load_state_dict(state["motivator"])
            self.count = state["count"]
            self.get_logger().info(f"resumed from {self.ckpt} (U = {self.motivator.upper_bound:.4g})")
        else:
            self.count = 0
        # Subscription first: once this node's publisher is visible, it already listens.
        self.create_subscription(PredictionLoss, "prediction_loss", self.on_loss, STREAM)
        self.pub = self.create_publisher(IntrinsicReward, "intrinsic_reward", STREAM)

    def on_loss(self, msg: PredictionLoss) -> None:
        try:
            reward = float(self.motivator.reward(msg.loss))
        except ValueError as err:  # a non-finite or negative loss: say so, keep U as it was
            self.get_logger().error(f"interaction {msg.interaction_id}: {err}; no reward published")
            return
        self.pub.publish(IntrinsicReward(header=msg.header, interaction_id=msg.interaction_id, focus=msg.focus,
                                         relation=msg.relation, action=msg.action, reward=reward, loss=msg.loss,
                                         upper_bound=float(self.motivator.upper_bound), reset=msg.reset))
        self.count += 1
        if self.ckpt and self.count % self.params["checkpoint_every"] == 0:
            self.save()

    def save(self) -> None:
        self.ckpt.parent.mkdir(parents=True, exist_ok=True)
        tmp = self.ckpt.with_suffix(".pt.tmp")
        torch.save({"motivator": self.motivator.state_dict(), "count": self.count}, tmp)
        tmp.replace(self.ckpt)

    def destroy_node(self):
        if self.ckpt:
            self.save()
        super().destroy_node()


def main(args=None):
    run(MotivatorNode, args)


if __name__ == "__main__":
    main()
