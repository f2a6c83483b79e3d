"""ROS 2 node `actor`: the object-oriented DQN that picks focus, relation and action (paper Sec. 4.1).

Lockstep, as in the paper: it acts on the `scene_state` the simulator waits on
only once the `intrinsic_reward` of its previous interaction has arrived and
been learned from. A watchdog keeps the graph from deadlocking: if the
simulator still waits on a command after `reward_timeout` seconds the command
was lost and is sent again; if the simulator moved on but no reward came (a
restarted predictor or motivator), the actor says so and goes on without it. A
restarted actor resumes from its checkpoint and acts on the latched state.
All maths is core.roles.ActorRole.
"""
from __future__ import annotations

import collections
import time

import numpy as np
from intuphys_msgs.msg import AgentStatus, ForceCommand, IntrinsicReward, SceneState
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node

from intuphys_sim.conversions import arrays, vector3
from intuphys_sim.qos import COMMANDS, LATCHED, STREAM

from .core.roles import ActorRole
from .node_common import checkpoint_path, declare_agent_config, declare_common, run

PARAMETERS = {
    "max_interactions": (75000, "stop acting after this many interactions (paper's cap: 75000)"),
    "stop_at_full_coverage": (False, "stop acting once action coverage reaches 1"),
    "reward_timeout": (10.0, "seconds to wait for a reward before the watchdog acts [s]"),
    "status_window": (100, "interactions averaged in agent_status mean_loss / mean_reward"),
}


class Pending:
    """The interaction the actor sent and waits to learn from."""

    def __init__(self, interaction_id, choice, pos, vel, command):
        self.id, self.choice, self.pos, self.vel, self.command = interaction_id, choice, pos, vel, command
        self.sent = time.monotonic()
        self.reward: IntrinsicReward | None = None


class ActorNode(Node):
    NODE_NAME = "actor"

    def __init__(self):
        super().__init__(self.NODE_NAME)
        self.config = declare_agent_config(self, skip_prefixes=("predictor.", "motivator."))
        self.params = declare_common(self)
        self.params.update({n: self.declare_parameter(n, d, ParameterDescriptor(description=t)).value
                            for n, (d, t) in PARAMETERS.items()})
        self.ckpt = checkpoint_path(self.params, self.NODE_NAME)
        self.role: ActorRole | None = None
        if self.ckpt and self.params["resume"] and self.ckpt.is_file():
            self.role = ActorRole.load(self.ckpt)
            cov = self.role.coverage
            self.get_logger().info(f"resumed from {self.ckpt}: {self.role.interactions} interactions, "
                                   f"coverage {cov.action_coverage():.1%}")
        self.state: SceneState | None = None  # the latest state the simulator waits on
        self.next_states: dict[int, dict] = {}  # interaction id -> arrays of that state
        self.pending: Pending | None = None
        self.last_sent = -1  # interaction id of the last command sent: act once per state
        self.window = collections.deque(maxlen=self.params["status_window"])
        self.done = False
        self.cmd_pub = self.create_publisher(ForceCommand, "force_command", COMMANDS)
        self.status_pub = self.create_publisher(AgentStatus, "agent_status", STREAM)
        self.create_subscription(SceneState, "scene_state", self.on_state, LATCHED)
        self.create_subscription(IntrinsicReward, "intrinsic_reward", self.on_reward, STREAM)
        self.create_timer(0.5, self.watchdog)
        self.waiting_logged = False
        self.peers_seen: float | None = None  # when all peers were first seen

    # -- callbacks ------------------------------------------------------------------------
    def on_state(self, msg: SceneState) -> None:
        if self.state is not None and msg.interaction_id < self.state.interaction_id:
            self.get_logger().warning(f"the simulator restarted (expects interaction {msg.interaction_id}); following it")
            self.pending, self.next_states, self.last_sent = None, {}, -1
        if self.state is None and msg.mode != self.config.mode:
            self.get_logger().warning(f"the simulator runs mode {msg.mode!r} but this actor's targets are for "
                                      f"{self.config.mode!r}; set the actor's `mode` parameter to match")
        self.state = msg
        self.next_states[msg.interaction_id] = arrays(msg.objects)
        self.step()

    def on_reward(self, msg: IntrinsicReward) -> None:
        if self.pending is None or msg.interaction_id != self.pending.id:
            self.get_logger().warning(f"reward for interaction {msg.interaction_id} arrived late or unasked "
                                      f"(waiting for {self.pending.id if self.pending else 'none'}); ignored")
            return
        self.pending.reward = msg
        self.step()

    def watchdog(self) -> None:
        p = self.pending
        if p is None or p.reward is not None or time.monotonic() - p.sent < self.params["reward_timeout"]:
            if p is None and not self.done:
                self.step()  # e.g. waiting for peers to appear
            return
        if self.state is not None and self.state.interaction_id == p.id:
            self.get_logger().warning(f"no transition for interaction {p.id} after {self.params['reward_timeout']} s:"
                                      " command lost? sending it again")
            self.cmd_pub.publish(p.command)
            p.sent = time.monotonic()
        else:
            self.get_logger().warning(f"no reward for interaction {p.id} after {self.params['reward_timeout']} s "
                                      "(predictor or motivator restarted?); going on without it")
            self.pending = None
            self.step()

    # -- the loop -------------------------------------------------------------------------
    def step(self) -> None:
        """Learn from the pending interaction if its reward (and next state) are in, then act."""
        p = self.pending
        if p is not None:
            nxt = self.next_states.get(p.id + 1)
            if p.reward is None or (nxt is None and not p.reward.reset):
                return
            nxt = nxt or {"position": p.pos, "velocity": p.vel}
            self.learn(p, nxt)
            self.pending = None
        self.act()

    def learn(self, p: Pending, nxt: dict) -> None:
        r = p.reward
        self.role.observe(p.choice, p.pos, p.vel, r.reward, nxt["position"], nxt["velocity"], r.reset)
        self.window.append((r.loss, r.reward))
        cov = self.role.coverage
        if cov.full_at == self.role.interactions:
            self.get_logger().info(f"full action coverage after {cov.full_at} interactions "
                                   f"({cov.full_at / cov.K:.2f} x K, K = {cov.K})")
        self.publish_status(r.reward)
        if self.ckpt and self.role.interactions % self.params["checkpoint_every"] == 0:
            self.role.save(self.ckpt)
        for k in [k for k in self.next_states if k <= p.id]:
            del self.next_states[k]

    def ready(self) -> bool:
        """True once the simulator, predictor and motivator are all up (graph queries only until then:
        they are not needed on the per-interaction path; a peer that goes away later is the watchdog's)."""
        if self.peers_seen is None:
            # The predictor's and the motivator's subscriptions too, not only their publishers:
            # the first transition must not be sent before anyone listens for it.
            up = (self.cmd_pub.get_subscription_count() > 0
                  and self.count_subscribers("transition") > 0 and self.count_publishers("prediction_loss") > 0
                  and self.count_subscribers("prediction_loss") > 0 and self.count_publishers("intrinsic_reward") > 0)
            if up:
                self.peers_seen = time.monotonic()
            elif not self.waiting_logged:
                self.get_logger().info("waiting for the simulator, predictor and motivator to appear")
                self.waiting_logged = True
            return False
        # Seen in this node's graph view; give the peers' own matching (simulator -> predictor)
        # a moment before the first command, so the first transition is not lost to the race.
        return time.monotonic() - self.peers_seen > 0.5

    def act(self) -> None:
        s = self.state
        if s is None or self.done or s.interaction_id <= self.last_sent or not self.ready():
            return
        objects = self.next_states[s.interaction_id]
        if self.role is None or not self.role.matches(objects["initial_position"], objects["radius"], objects["mass"]):
            self.role = ActorRole(self.config, objects["initial_position"], objects["radius"], objects["mass"])
            self.get_logger().info(f"actor for {self.role.num_objects} spheres, {self.role.num_actions} actions "
                                   f"({self.config.selector}), K = {self.role.coverage.K}")
        if self.finished():
            return
        choice = self.role.act(objects["position"], objects["velocity"])
        force = self.role.force(choice)
        if np.any(np.abs(force) > s.max_force):
            self.get_logger().error(f"action {choice.action} needs {force.tolist()} N, beyond the simulator's "
                                    f"max_force {s.max_force} N; set max_force of both to the same value")
            self.done = True
            return
        cmd = ForceCommand(interaction_id=s.interaction_id, focus=int(choice.focus), relation=int(choice.relation),
                           action=int(choice.action), force=vector3(force))
        cmd.header.stamp = s.header.stamp
        cmd.header.frame_id = s.header.frame_id
        self.pending = Pending(s.interaction_id, choice, objects["position"], objects["velocity"], cmd)
        self.last_sent = s.interaction_id
        self.cmd_pub.publish(cmd)

    def finished(self) -> bool:
        n, cov = self.role.interactions, self.role.coverage
        why = ("the interaction cap" if n >= self.params["max_interactions"] else
               "full coverage" if self.params["stop_at_full_coverage"] and cov.full else None)
        if why:
            self.done = True
            self.get_logger().info(f"done: {why} ({n} interactions, coverage {cov.action_coverage():.1%})")
            self.publish_status(float("nan"))
        return self.done

    def publish_status(self, last_reward: float) -> None:
        cov = self.role.coverage
        losses, rewards = zip(*self.window) if self.window else ((0.0,), (0.0,))
        msg = AgentStatus(interactions=self.role.interactions, action_coverage=cov.action_coverage(),
                          triples_tried=cov.triple_fraction(), full_coverage_at=int(cov.full_at or 0),
                          mean_loss=float(np.mean(losses)), mean_reward=float(np.mean(rewards)),
                          last_reward=float(last_reward), num_objects=self.role.num_objects,
                          num_actions=self.role.num_actions)
        msg.header.stamp = self.get_clock().now().to_msg()
        self.status_pub.publish(msg)

    def destroy_node(self):
        if self.ckpt and self.role is not None:
            self.role.save(self.ckpt)
        super().destroy_node()


def main(args=None):
    run(ActorNode, args)


if __name__ == "__main__":
    main()
