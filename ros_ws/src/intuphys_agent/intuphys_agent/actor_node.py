"""ROS 2 node `actor`: the object-oriented DQN that picks focus, relation and action (paper Sec. 4.1).

Lockstep, as in the paper: it acts on the `scene_state` the simulator waits on
only once the `intrinsic_reward` of its previous interaction has arrived and
been learned from. A watchdog on a steady clock (it runs with use_sim_time too,
where /clock stands still while the actor waits) covers every wait: if the
simulator still waits on the command after `command_timeout` seconds the command
was lost and is sent again; if the simulator moved on but no reward (or no next
state) came within `reward_timeout` (a restarted predictor or motivator), the
actor says so and goes on without it. A restarted actor resumes from its
checkpoint and acts on the latched state. All maths is core.roles.ActorRole.

Every message is checked first (intuphys_sim.validation): a scene_state must be a
well-formed scene; a reward is taken only for the command this actor sent (same
interaction id, focus, relation and action), finite and in [0, 1]. A refused one
is counted and reported on /diagnostics. The scene it acts in changes only when
the simulator's scene_state names another scene; the role of the scene it left is
kept (core.roles.RoleCache).
"""
from __future__ import annotations

import collections
import math
import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from intuphys_msgs.msg import AgentStatus, ForceCommand, IntrinsicReward, SceneState
from rclpy.clock import Clock, ClockType
from rclpy.node import Node

from intuphys_sim import validation as v
from intuphys_sim.conversions import arrays, vector3
from intuphys_sim.health import NodeHealth
from intuphys_sim.params import Range, Spec, declare
from intuphys_sim.qos import COMMANDS, INBOX, LATCHED_INBOX, STREAM

from .core import tensorboard_log
from .core.roles import ActorRole, RoleCache
from .node_common import COMMON, checkpoint_path, declare_agent_config, run

SECONDS = Range(0.0, low_open=True)
PARAMETERS = {
    "max_interactions": Spec(75000, "stop acting after this many interactions (paper's cap: 75000)",
                             Range(1, integer=True), read_only=False),
    "stop_at_full_coverage": Spec(False, "stop acting once action coverage reaches 1", read_only=False),
    "reward_timeout": Spec(10.0, "seconds to wait for a reward before the watchdog acts [s]", SECONDS,
                           read_only=False),
    "command_timeout": Spec(2.0, "seconds after which a command the simulator still waits on is sent again [s]",
                            SECONDS, read_only=False),
    "exit_when_done": Spec(False, "exit (status 0) once done, so `ros2 launch` can end the run"),
    "tensorboard_dir": Spec("", "folder for the actor's TensorBoard scalars (dqn/loss, on no topic); '' = none"),
    "status_window": Spec(100, "interactions averaged in agent_status mean_loss / mean_reward",
                          Range(1, integer=True)),
}
EXIT_LINGER = 1.0  # [s] between done and exit: the last agent_status reaches its subscribers
PEERS_WITH_SCENE = ("predictor", "motivator")  # must have the scene (their /diagnostics say) before the first command
PEER_SCENE_TIMEOUT = 10.0  # [s] then act anyway (a peer that publishes no diagnostics)


class Pending:
    """The interaction the actor sent and waits to learn from."""

    def __init__(self, interaction_id, choice, pos, vel, command):
        self.id, self.choice, self.pos, self.vel, self.command = interaction_id, choice, pos, vel, command
        self.sent = self.resent = time.monotonic()
        self.reward: IntrinsicReward | None = None


class ActorNode(Node):
    NODE_NAME = "actor"

    def __init__(self):
        super().__init__(self.NODE_NAME)
        self.config = declare_agent_config(self, skip_prefixes=("predictor.", "motivator."))
        if self.config.dqn.encoder == "predictor":
            # The paper's shared encoder lives in the predictor node's process; the graph has no way
            # to share its weights every step, so the no-ROS loop is the one place it runs.
            raise ValueError("parameter dqn.encoder: 'predictor' (the paper's shared relation encoder) runs only "
                             "in the no-ROS loop, where the predictor is in the same process; the ROS graph "
                             "accepts 'own'")
        # One dict: the live parameters are updated in it on `ros2 param set`.
        self.params = declare(self, {**COMMON, **PARAMETERS}, on_change=self.on_param)
        self.ckpt = checkpoint_path(self.params, self.NODE_NAME)
        self.tb = None
        if self.params["tensorboard_dir"]:
            self.tb = tensorboard_log.writer(self.params["tensorboard_dir"])
        self.roles = RoleCache(lambda *scene: ActorRole(self.config, *scene))
        self.role: ActorRole | None = None
        if self.ckpt and self.params["resume"] and self.ckpt.is_file():
            self.role = ActorRole.load(self.ckpt)
            self.roles.add(self.role)
            cov = self.role.coverage
            self.get_logger().info(f"resumed from {self.ckpt}: {self.role.interactions} interactions, "
                                   f"coverage {cov.action_coverage():.1%}")
        self.scene: v.SceneRef | None = None
        self.state: SceneState | None = None  # the latest state the simulator waits on
        self.next_states: dict[int, dict] = {}  # interaction id -> arrays of that state
        self.pending: Pending | None = None
        self.last_sent = -1  # interaction id of the last command sent: act once per state
        self.window = collections.deque(maxlen=self.params["status_window"])
        self.done = False
        self.done_at: float | None = None
        self.health = NodeHealth(self, self.status)
        self.cmd_pub = self.create_publisher(ForceCommand, "force_command", COMMANDS)
        self.status_pub = self.create_publisher(AgentStatus, "agent_status", STREAM)
        self.create_subscription(SceneState, "scene_state", self.on_state, LATCHED_INBOX)
        self.create_subscription(IntrinsicReward, "intrinsic_reward", self.on_reward, INBOX)
        self.create_timer(0.5, self.watchdog, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.waiting_logged = False
        self.peers_seen: float | None = None  # when all peers were first seen
        self.peers_with_scene: set[str] = set()
        self.diag_sub = self.create_subscription(DiagnosticArray, "/diagnostics", self.on_diagnostics, 10)

    def on_diagnostics(self, msg: DiagnosticArray) -> None:
        """Which peers have the simulator's scene: only then has the simulator matched them, so the
        first transition is not published before they listen (on a loaded machine the first one
        was lost to that race, and the loop waited reward_timeout for its reward)."""
        for st in msg.status:
            name = st.name.rsplit("/", 1)[-1]
            if name in PEERS_WITH_SCENE and st.name.endswith(f"{self.get_namespace().rstrip('/')}/{name}") \
                    and any(kv.key == "scene" and kv.value for kv in st.values):
                self.peers_with_scene.add(name)

    def on_param(self, name, value) -> None:
        if name in ("max_interactions", "stop_at_full_coverage") and self.done and self.done_at is None:
            self.done = False  # a higher cap (or no stop at full coverage) lets a finished actor go on
            self.step()

    def status(self):
        if self.role is None:
            return "OK", "waiting for the simulator's scene_state", {}
        state = ("done" if self.done else f"waiting for interaction {self.pending.id}" if self.pending
                 else "waiting for the simulator, predictor and motivator" if self.peers_seen is None else "acting")
        cov = self.role.coverage
        return "OK", state, {"interactions": self.role.interactions, "action coverage": cov.action_coverage(),
                             "triples tried": cov.triple_fraction(), "scene": self.scene.name if self.scene else ""}

    # -- callbacks ------------------------------------------------------------------------
    def on_state(self, msg: SceneState) -> None:
        problem, scene, objects = v.read_scene_state(msg, arrays)
        if problem:
            return self.health.reject("scene_state", *problem)
        if not scene.same(self.scene):
            if self.scene is not None:
                self.get_logger().warning(f"the simulator now serves scene {msg.scene!r}; following it")
            self.scene, self.role = scene, None  # act() takes the role of this scene
            self.pending, self.next_states, self.last_sent = None, {}, -1
            if msg.mode != self.config.mode:
                self.get_logger().warning(f"the simulator runs mode {msg.mode!r} but this actor's targets are for "
                                          f"{self.config.mode!r}; set the actor's `mode` parameter to match")
        elif self.state is not None and msg.interaction_id < self.state.interaction_id:
            self.get_logger().warning(f"the simulator restarted (expects interaction {msg.interaction_id}); following it")
            self.pending, self.next_states, self.last_sent = None, {}, -1
        self.state = msg
        self.next_states[msg.interaction_id] = objects
        self.step()

    def check_reward(self, msg: IntrinsicReward) -> v.Problem:
        p = self.pending
        if p is None or msg.interaction_id != p.id or p.reward is not None:
            return "unasked", (f"reward for interaction {msg.interaction_id} arrived late, twice or unasked "
                               f"(waiting for {p.id if p and p.reward is None else 'none'})")
        if (msg.focus, msg.relation, msg.action) != tuple(p.choice):
            return "other command", (f"(focus, relation, action) ({msg.focus}, {msg.relation}, {msg.action}) is not "
                                     f"the command sent, {tuple(p.choice)}")
        problem = v.check_unit(reward=msg.reward) or v.check_nonnegative(loss=msg.loss)
        if problem:
            return problem
        if not (math.isfinite(msg.upper_bound) and msg.upper_bound > 0):
            return "out of range", f"upper_bound {msg.upper_bound!r} must be finite and > 0"
        return None

    def on_reward(self, msg: IntrinsicReward) -> None:
        problem = self.check_reward(msg)
        if problem:
            return self.health.reject("intrinsic_reward", *problem)
        self.pending.reward = msg
        self.step()

    def watchdog(self) -> None:
        now = time.monotonic()
        if self.done_at is not None and now - self.done_at > EXIT_LINGER:
            raise SystemExit(0)  # exit_when_done: run_nodes' finally checkpoints and shuts down
        p = self.pending
        if p is None:
            if not self.done:
                self.step()  # e.g. waiting for peers to appear
            return
        still_waits = self.state is not None and self.state.interaction_id == p.id
        if still_waits and now - p.resent > self.params["command_timeout"]:
            # The simulator never took the command (lost, or pushed out of its queue by a flood). A
            # reward that came meanwhile cannot be for it: drop it and wait for the real one.
            self.get_logger().warning(f"the simulator still waits on interaction {p.id} after "
                                      f"{now - p.resent:.1f} s: command lost? sending it again",
                                      throttle_duration_sec=5.0)
            p.reward = None
            self.cmd_pub.publish(p.command)
            p.resent = now
        elif not still_waits and now - p.sent > self.params["reward_timeout"]:
            what = "reward" if p.reward is None else "next state"
            self.get_logger().warning(f"no {what} for interaction {p.id} after {self.params['reward_timeout']} s "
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
        if self.tb:
            tensorboard_log.add(self.tb, "dqn/loss", self.role.last_train_loss, self.role.interactions)
        self.health.rates.add("interactions")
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
        # Seen in this node's graph view; the peers' own matching (simulator -> predictor, motivator)
        # is done once they have the latched scene_state, which their /diagnostics say.
        waited = time.monotonic() - self.peers_seen
        if self.peers_with_scene >= set(PEERS_WITH_SCENE) or waited > PEER_SCENE_TIMEOUT:
            if self.diag_sub is not None:
                self.destroy_subscription(self.diag_sub)  # not needed on the per-interaction path
                self.diag_sub = None
            return waited > 0.5
        return False

    def act(self) -> None:
        s = self.state
        if s is None or self.done or s.interaction_id <= self.last_sent or not self.ready():
            return
        objects = self.next_states[s.interaction_id]
        if self.role is None:
            self.role, new = self.roles.get(objects["initial_position"], objects["radius"], objects["mass"])
            self.get_logger().info(f"{'actor' if new else 'back to the actor'} for {self.role.num_objects} spheres, "
                                   f"{self.role.num_actions} actions ({self.config.selector}), K = {self.role.coverage.K}")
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
        # Sim time, like every stamp of the graph: the state it answers (the simulation waits meanwhile).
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
            # The agent_status of the last interaction learned is the final one: no second
            # status (it used to repeat it with a NaN reward, outside the message's [0..1]).
            self.done = True
            self.get_logger().info(f"done: {why} ({n} interactions, coverage {cov.action_coverage():.1%})")
            if self.params["exit_when_done"]:
                self.done_at = time.monotonic()
        return self.done

    def publish_status(self, last_reward: float) -> None:
        cov = self.role.coverage
        losses, rewards = zip(*self.window)
        msg = AgentStatus(interactions=self.role.interactions, action_coverage=cov.action_coverage(),
                          triples_tried=cov.triple_fraction(), full_coverage_at=int(cov.full_at or 0),
                          mean_loss=float(np.mean(losses)), mean_reward=float(np.mean(rewards)),
                          last_reward=float(last_reward), num_objects=self.role.num_objects,
                          num_actions=self.role.num_actions)
        # The sim time of the state the simulator now waits on: one time base for every stamp of a
        # recording (the wall clock here used to mix two).
        msg.header.stamp = self.state.header.stamp
        msg.header.frame_id = self.state.header.frame_id
        self.status_pub.publish(msg)

    def destroy_node(self):
        if self.ckpt and self.role is not None:
            self.role.save(self.ckpt)
        if self.tb:
            self.tb.close()
        super().destroy_node()


def main(args=None):
    run(ActorNode, args)


if __name__ == "__main__":
    main()
