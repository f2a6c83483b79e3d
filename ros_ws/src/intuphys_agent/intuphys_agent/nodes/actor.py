"""ROS 2 node `actor`: the object-oriented DQN that picks focus, relation and action (paper Sec. 4.1).

Lockstep, as in the paper: it acts on the `scene_state` the simulator waits on
only once the `intrinsic_reward` of its previous interaction has arrived and
been learned from. A watchdog on a steady clock (it runs with use_sim_time too,
where /clock stands still while the actor waits) covers every wait: if the
simulator still waits on the command after `command_timeout` seconds the command
was lost and is sent again (each unanswered resend doubles the wait, up to 16 x
command_timeout; a scene_state of that interaction from the simulator starts it
over); if the simulator moved on but no reward (or no next state) came within
`reward_timeout` (a restarted predictor or motivator), the actor says so and goes
on without it. A restarted actor resumes from its
checkpoint and acts on the latched state. All maths is core.roles.ActorRole.

Every message is checked first (intuphys_sim.plumbing.validation): a scene_state must be a
well-formed scene; a reward is taken only for the command this actor sent (same
interaction id, focus, relation and action), finite and in [0, 1]. A refused one
is counted and reported on /diagnostics. The scene it acts in changes only when
the simulator's scene_state names another scene; the role of the scene it left is
kept (core.roles.RoleCache).

With `envs` E > 1 one actor acts for E simulators in namespaces env0 .. env<E-1>
(intuphys_sim.plumbing.envs), in rounds: it waits until every environment it sent a command
has its reward and next state in, learns from them, then selects for every
environment that waits with ONE batched call (ActorRole.act_many: one forward
pass, distinct choices, so E environments in the same state do not all push the
same way). Coverage is the agent's, counted once over all environments. A
simulator that takes no command, or publishes no next state, for `reward_timeout`
seconds (dead, say) drops out of the rounds, and the actor says so; the others go
on, and it rejoins with its next scene_state (a restarted simulator). With the
AgentConfig field `parallel_updates` = 'per_round' the DQN trains once per round,
its batch holding the round's transitions (`train(latest=n)`), instead of once per
transition ('predictor_per_round': per transition, as each reward arrives; only the
predictor trains per round). All environments serve one
scene: a scene_state of another scene than the actor's is refused (with E = 1 the
actor follows the simulator to another scene, as before).

With `command_readers` / `status_readers` N > 0 the first command waits until
force_command (of every environment) and agent_status have matched N readers each
(intuphys_sim.plumbing.readers), so that a recorder or a runner's monitor gets the first ones.
"""
from __future__ import annotations

import collections
import math
import os
import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.clock import Clock, ClockType
from rclpy.node import Node

from intuphys_agent.core import tensorboard_log
from intuphys_agent.core.config import ExperimentConfig
from intuphys_agent.core.lockstep import Env, Pending
from intuphys_agent.core.roles import ActorRole, RoleCache
from intuphys_agent.nodes.common import COMMON, checkpoint_path, declare_agent_config, run
from intuphys_msgs.msg import AgentStatus, ForceCommand, IntrinsicReward, SceneState
from intuphys_sim.plumbing import envs as environments
from intuphys_sim.plumbing import validation as v
from intuphys_sim.plumbing.conversions import arrays, vector3
from intuphys_sim.plumbing.health import INSTANCE, NodeHealth
from intuphys_sim.plumbing.node_utils import subscribe_decoded
from intuphys_sim.plumbing.params import declare
from intuphys_sim.plumbing.qos import COMMANDS, INBOX, LATCHED_INBOX, STREAM
from intuphys_sim.plumbing.readers import ReaderGate, readers_spec
from intuphys_sim.spec import Range, Spec

SECONDS = Range(0.0, low_open=True)
PARAMETERS = {
    # The run's stopping rule has one default, ExperimentConfig's (full coverage, at most the paper's 75000):
    # `ros2 launch`, `ros2 run`, `experiment` and the no-ROS loop stop alike.
    "max_interactions": Spec(ExperimentConfig.max_interactions, "stop acting after this many interactions (paper's "
                             "cap: 75000)",
                             Range(1, integer=True), read_only=False),
    "stop_at_full_coverage": Spec(ExperimentConfig.stop_at_full_coverage, "stop acting once action coverage reaches "
                                  "1 (false: run to max_interactions, the paper's protocol)", read_only=False),
    "reward_timeout": Spec(10.0, "seconds to wait for a reward before the watchdog acts [s]", SECONDS,
                           read_only=False),
    "command_timeout": Spec(2.0, "seconds after which a command the simulator still waits on is sent again; each "
                            "unanswered resend doubles the wait, up to 16 x [s]", SECONDS, read_only=False),
    "exit_when_done": Spec(False, "exit (status 0) once done, so `ros2 launch` can end the run"),
    "tensorboard_dir": Spec("", "folder for the actor's TensorBoard scalars (dqn/loss, on no topic); '' = none"),
    "command_readers": readers_spec("force_command", "simulator, recorder, ...; per environment"),
    "status_readers": readers_spec("agent_status", "recorder, a runner's monitor, ..."),
    "status_window": Spec(100, "interactions averaged in agent_status mean_loss / mean_reward",
                          Range(1, integer=True)),
}
EXIT_LINGER = 1.0  # [s] between done and exit: the last agent_status reaches its subscribers
PEERS_WITH_SCENE = ("predictor", "motivator")  # must have the scene (their /diagnostics say) before the first command
PEER_SCENE_TIMEOUT = 10.0  # [s] then act anyway (a peer that publishes no diagnostics)
# A predictor or motivator started again (a new `instance` on /diagnostics, with the scene): the reward of
# an interaction sent before it will never come. After this grace (a reward already on its way) the actor
# goes on without it instead of waiting reward_timeout. A peer's restarts count at most once per
# NEWCOMER_INTERVAL, so a rogue /diagnostics publisher cannot make it drop every interaction.
NEWCOMER_GRACE = 0.3  # [s]
PEER_FRESH = 3.0  # [s] a reader that said nothing for this long is gone: a rejoin does not wait for it
REJOIN_RESEND = 0.25  # [s] the first command to a rejoined simulator goes again this often until taken
NEWCOMER_INTERVAL = 2.0  # [s]


class ActorNode(Node):
    NODE_NAME = "actor"

    def __init__(self):
        super().__init__(self.NODE_NAME)
        self.config = declare_agent_config(self, skip_prefixes=ActorRole.UNUSED)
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
        self.num_envs = declare(self, {"envs": environments.ENVS})["envs"]
        self.unlearned = 0  # transitions stored since the DQN last trained (per_round)
        self.envs = [Env(k, self.num_envs) for k in range(self.num_envs)]
        self.window = collections.deque(maxlen=self.params["status_window"])
        self.done = False
        self.done_at: float | None = None
        self.health = NodeHealth(self, self.status)
        # Gated (intuphys_sim.plumbing.readers), and the first command waits until every gate is open (ready()),
        # so nothing is ever held: the recorder and a runner's monitor get the first command and status.
        self.status_pub = ReaderGate(self, self.create_publisher(AgentStatus, "agent_status", STREAM),
                                     self.params["status_readers"])
        for env in self.envs:
            env.cmd_pub = ReaderGate(self, self.create_publisher(ForceCommand, self.topic(env, "force_command"),
                                                                 COMMANDS), self.params["command_readers"])
            subscribe_decoded(self, SceneState, self.topic(env, "scene_state"), lambda m, e=env: self.on_state(e, m),
                              LATCHED_INBOX)
            self.create_subscription(IntrinsicReward, self.topic(env, "intrinsic_reward"),
                                     lambda m, e=env: self.on_reward(e, m), INBOX)
        self.create_timer(0.25, self.watchdog, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.waiting_logged = False
        self.peers_seen: float | None = None  # when all peers were first seen
        self.peers_with_scene: set[str] = set()
        self.instances: dict[str, str] = {}  # peer -> its process (NodeHealth's instance) with the scene
        # (peer's status name, env) -> (interaction its latest state names, when it said so)
        self.peer_states: dict[tuple[str, int], tuple[int, float]] = {}
        self.newcomer_at: dict[str, float] = {}  # peer -> when a restart of it was last taken
        self.create_subscription(DiagnosticArray, "/diagnostics", self.on_diagnostics, 10)

    def topic(self, env: Env, name: str) -> str:
        return environments.topic(self.num_envs, env.k, name)

    def on_diagnostics(self, msg: DiagnosticArray) -> None:
        """Which peers have the simulator's scene: only then has the simulator matched them, so the
        first transition is not published before they listen (on a loaded machine the first one
        was lost to that race, and the loop waited reward_timeout for its reward). And whether one of
        them is a new process (started again by hand): see newcomer()."""
        for st in msg.status:
            name = st.name.rsplit("/", 1)[-1]
            values = {kv.key: kv.value for kv in st.values}
            if name in PEERS_WITH_SCENE and st.name.endswith(f"{self.get_namespace().rstrip('/')}/{name}") \
                    and values.get("scene"):
                self.peers_with_scene.add(name)
                instance = values.get(INSTANCE, "")
                if self.instances.setdefault(name, instance) != instance:
                    self.instances[name] = instance
                    self.newcomer(name)
            # Every reader of the simulators that says which state it has (predictor, motivator, recorder).
            for e in self.envs:
                state_id = values.get(environments.state_key(self.num_envs, e.k), "")
                if state_id.isascii() and state_id.isdigit():
                    self.peer_states[(st.name, e.k)] = (int(state_id), time.monotonic())
        if any(e.rejoined_at is not None for e in self.envs):
            self.step()

    def newcomer(self, name: str) -> None:
        """A predictor or motivator restarted (by hand, or respawned without this actor's knowing): the
        reward of each interaction sent before it came is lost with its predecessor; the actor goes on
        without it after NEWCOMER_GRACE rather than after reward_timeout."""
        now = time.monotonic()
        if now - self.newcomer_at.get(name, -NEWCOMER_INTERVAL) < NEWCOMER_INTERVAL:
            return
        self.newcomer_at[name] = now
        lost = [e for e in self.envs if e.pending is not None and e.pending.reward is None]
        self.get_logger().info(f"the {name} is a new process (restarted?)"
                               + (f"; going on without the reward of interaction "
                                  f"{', '.join(e.label + str(e.pending.id) for e in lost)}" if lost else ""))
        for e in lost:
            e.pending.given_up_at = now + NEWCOMER_GRACE

    def on_param(self, name, value) -> None:
        if name in ("max_interactions", "stop_at_full_coverage") and self.done and self.done_at is None:
            self.done = False  # a higher cap (or no stop at full coverage) lets a finished actor go on
            self.step()

    def status(self):
        if self.role is None:
            return "OK", "waiting for the simulator's scene_state", {}
        pending = [e for e in self.envs if e.pending is not None]
        state = ("done" if self.done else
                 f"waiting for interaction {', '.join(e.label + str(e.pending.id) for e in pending)}" if pending
                 else "waiting for the simulator, predictor and motivator" if self.peers_seen is None else "acting")
        cov = self.role.coverage
        values = {"interactions": self.role.interactions, "action coverage": cov.action_coverage(),
                  "triples tried": cov.triple_fraction(), "scene": self.scene.name if self.scene else ""}
        if self.num_envs > 1:
            values["environments acting"] = sum(e.state is not None and not e.silent for e in self.envs)
            values["environments silent"] = ", ".join(f"env{e.k}" for e in self.envs if e.silent)
        return "OK", state, values

    # -- callbacks ------------------------------------------------------------------------
    def on_state(self, env: Env, msg: SceneState) -> None:
        problem, scene, objects = v.read_scene_state(msg, arrays)
        if problem:
            return self.health.reject(self.topic(env, "scene_state"), *problem)
        if not scene.same(self.scene):
            if self.scene is not None and self.num_envs > 1:
                # One agent, one scene: an environment of another scene (a rogue state, or a simulator
                # started with another scene) must not switch the agent under the others.
                return self.health.reject(self.topic(env, "scene_state"), "other scene",
                                          f"scene {msg.scene!r} ({len(msg.objects)} spheres) is not the scene "
                                          f"{self.scene.name!r} the other environments serve")
            if self.scene is not None:
                self.get_logger().warning(f"the simulator now serves scene {msg.scene!r}; following it")
            self.scene, self.role = scene, None  # act() takes the role of this scene
            for e in self.envs:
                e.reset()
            if msg.mode != self.config.mode:
                self.get_logger().warning(f"the simulator runs mode {msg.mode!r} but this actor's targets are for "
                                          f"{self.config.mode!r}; set the actor's `mode` parameter to match")
        elif env.state is not None and msg.interaction_id < env.state.interaction_id:
            env.restarted()
            self.get_logger().warning(f"{env.label}the simulator restarted (expects interaction {msg.interaction_id}); "
                                      f"following it, from the run's next interaction {env.floor}")
        if env.silent and (env.state is None or msg.interaction_id != env.state.interaction_id):
            env.silent = False  # it moves again
            self.get_logger().info(f"{env.label}the simulator answers again; it rejoins the rounds")
        if env.pending is not None and msg.interaction_id == env.pending.id:
            env.pending.alive_again()
        env.state = msg
        env.next_states[msg.interaction_id] = objects
        self.step()

    def check_reward(self, env: Env, msg: IntrinsicReward) -> v.Problem:
        p = env.pending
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

    def on_reward(self, env: Env, msg: IntrinsicReward) -> None:
        problem = self.check_reward(env, msg)
        if problem:
            return self.health.reject(self.topic(env, "intrinsic_reward"), *problem)
        env.pending.reward = msg
        self.step()

    def watchdog(self) -> None:
        now = time.monotonic()
        if self.done_at is not None and now - self.done_at > EXIT_LINGER:
            raise SystemExit(0)  # exit_when_done: run_nodes' finally checkpoints and shuts down
        for env in self.envs:
            self.watch(env, now)
        if not self.done or any(e.pending is not None for e in self.envs):
            self.step()  # e.g. waiting for peers to appear

    def watch(self, env: Env, now: float) -> None:
        p = env.pending
        still_waits = p is not None and env.waits_on(p)
        timeout = self.params["command_timeout"]
        if still_waits and p.rejoin and p.resend_due(now, min(timeout, REJOIN_RESEND)):
            p.mark_resent(now)  # quietly: until the new simulator has matched this writer (act())
            env.cmd_pub.publish(p.command)
            return
        if still_waits and p.resend_due(now, timeout):
            # The simulator never took the command (lost, or pushed out of its queue by a flood). A
            # reward that came meanwhile cannot be for it: drop it and wait for the real one. Each
            # resend is logged (they back off, so the log stays short; the fuzz test counts them).
            waited = now - p.resent
            p.mark_resent(now)
            self.get_logger().warning(f"{env.label}the simulator still waits on interaction {p.id} after "
                                      f"{waited:.1f} s: command lost? sending it again (the next in "
                                      f"{p.resend_after(timeout):.0f} s if it still waits)")
            p.reward = None
            env.cmd_pub.publish(p.command)
        if p is not None and p.reward is None and p.given_up_at is not None and now > p.given_up_at:
            env.pending, env.idle_since = None, now  # its reward went with a predictor or motivator (newcomer)
            return
        if p is not None and not still_waits and now - p.sent > self.params["reward_timeout"]:
            what = "reward" if p.reward is None else "next state"
            self.get_logger().warning(f"{env.label}no {what} for interaction {p.id} after "
                                      f"{self.params['reward_timeout']} s (predictor or motivator restarted?); "
                                      "going on without it")
            env.pending, env.idle_since = None, now
        why = env.stalled(now, self.params["reward_timeout"]) if self.num_envs > 1 else None
        if why:
            # The other environments must not wait on it. A command in flight stays so (and is resent)
            # until it answers; a new scene_state from it brings it back (on_state).
            env.silent = True
            self.get_logger().warning(f"{env.label}the simulator {why} (dead?); the other environments go on "
                                      "without it")

    # -- the loop -------------------------------------------------------------------------
    def step(self) -> None:
        """Learn from each pending interaction whose reward (and next state) are in; once none is in
        flight (but those of silent environments), train (per_round) and act for every waiting one."""
        for env in self.envs:
            p = env.pending
            if p is None:
                continue
            nxt = env.next_states.get(p.id + 1)
            if p.reward is None or (nxt is None and not p.reward.reset):
                continue
            nxt = nxt or {"position": p.pos, "velocity": p.vel}
            self.learn(env, p, nxt)
            env.pending, env.idle_since = None, time.monotonic()
        if any(e.pending is not None and not e.silent for e in self.envs):
            return  # the round is not over
        if self.unlearned:
            # per_round: one training step for the round, its batch holding the round's transitions.
            self.role.train(latest=self.unlearned)
            self.unlearned = 0
        self.act()

    def learn(self, env: Env, p: Pending, nxt: dict) -> None:
        r = p.reward
        args = (p.choice, p.pos, p.vel, r.reward, nxt["position"], nxt["velocity"], r.reset)
        if self.config.dqn_per_round:
            self.role.store(*args)
            self.unlearned += 1
        else:
            self.role.observe(*args)
        self.window.append((r.loss, r.reward))
        if self.tb:
            tensorboard_log.add(self.tb, "dqn/loss", self.role.last_train_loss, self.role.interactions)
        self.health.rates.add("interactions")
        cov = self.role.coverage
        if cov.full_at == self.role.interactions:
            self.get_logger().info(f"full action coverage after {cov.full_at} interactions "
                                   f"({cov.full_at / cov.K:.2f} x K, K = {cov.K})")
        self.publish_status(env, r.reward)
        if self.ckpt and self.role.interactions % self.params["checkpoint_every"] == 0:
            self.role.save(self.ckpt)
        for k in [k for k in env.next_states if k <= p.id]:
            del env.next_states[k]

    def ready(self) -> bool:
        """True once the simulator, predictor and motivator are all up (graph queries only until then:
        they are not needed on the per-interaction path; a peer that goes away later is the watchdog's)."""
        if self.peers_seen is None:
            # The predictor's and the motivator's subscriptions too, not only their publishers:
            # the first transition must not be sent before anyone listens for it. Every environment's.
            # A client of a Fast DDS Discovery Server learns only of the endpoints on topics it uses
            # itself (the server relays what matches), so there the actor cannot see who listens to
            # transition or prediction_loss: it checks its own topics, and the peers' /diagnostics
            # (below) say that the predictor and motivator have the simulator's state.
            others = not os.environ.get("ROS_DISCOVERY_SERVER")
            up = all(e.cmd_pub.get_subscription_count() > 0
                     and self.count_publishers(self.topic(e, "intrinsic_reward")) > 0
                     and (not others or (self.count_subscribers(self.topic(e, "transition")) > 0
                                         and self.count_publishers(self.topic(e, "prediction_loss")) > 0
                                         and self.count_subscribers(self.topic(e, "prediction_loss")) > 0))
                     for e in self.envs)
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
            return waited > 0.5 and all([e.cmd_pub.ready() for e in self.envs] + [self.status_pub.ready()])
        return False

    def rejoined(self, env: Env) -> bool:
        """A simulator started again (no id_file) gets its first command, the run's next id, only once
        every reader that says which state it has (the predictor, the motivator and the recorder, on
        /diagnostics, within PEER_FRESH) has its state: they have matched the new simulator then, and its
        first transition, the one it adopts the id for, reaches them all (as at the run's start)."""
        if env.rejoined_at is None:
            return True
        # The new simulator counts from below the run's ids: a learner that has its state says an id no
        # larger than that state's (before, it said the old simulator's, at least the run's).
        now = time.monotonic()
        peers = [said for (_, k), (said, at) in self.peer_states.items() if k == env.k and now - at < PEER_FRESH]
        seen = len(peers) >= len(PEERS_WITH_SCENE) and all(
            said <= env.state.interaction_id < env.floor for said in peers)
        # Or it has taken the run's ids by itself: a command resent to the simulator that died (it had not
        # taken it) reached the new one first, which adopted that id and now waits on the next.
        joined = env.state.interaction_id >= env.floor
        if seen or joined or time.monotonic() - env.rejoined_at > PEER_SCENE_TIMEOUT:
            env.rejoined_at = None
        return env.rejoined_at is None

    def act(self) -> None:
        """One batched selection (ActorRole.act_many) for every environment that waits."""
        waiting = [e for e in self.envs if e.waiting() and self.rejoined(e)]
        if not waiting or self.done or not self.ready():
            return
        objects = waiting[0].next_states[waiting[0].state.interaction_id]
        if self.role is None:
            self.role, new = self.roles.get(objects["initial_position"], objects["radius"], objects["mass"])
            self.get_logger().info(f"{'actor' if new else 'back to the actor'} for {self.role.num_objects} spheres, "
                                   f"{self.role.num_actions} actions ({self.config.selector}), "
                                   f"K = {self.role.coverage.K}")
        if self.finished():
            return
        # Not past the cap. A silent environment's command in flight does not count: it may never be
        # answered (a dead simulator), and the cap must still be reached; if it is answered after all,
        # the run ends at most E - 1 interactions past the cap.
        room = self.params["max_interactions"] - self.role.interactions - sum(
            e.pending is not None and not e.silent for e in self.envs)
        waiting = waiting[:max(0, room)]
        if not waiting:
            return
        states = [e.next_states[e.state.interaction_id] for e in waiting]
        choices = self.role.act_many(np.stack([o["position"] for o in states]),
                                     np.stack([o["velocity"] for o in states]))
        for env, choice, objects in zip(waiting, choices, states):
            s = env.state
            force = self.role.force(choice)
            if np.any(np.abs(force) > s.max_force):
                self.get_logger().error(f"action {choice.action} needs {force.tolist()} N, beyond the simulator's "
                                        f"max_force {s.max_force} N; set max_force of both to the same value")
                self.done = True
                return
            cmd = ForceCommand(interaction_id=env.next_id(), focus=int(choice.focus),
                               relation=int(choice.relation), action=int(choice.action), force=vector3(force))
            # Sim time, like every stamp of the graph: the state it answers (the simulation waits meanwhile).
            cmd.header.stamp = s.header.stamp
            cmd.header.frame_id = s.header.frame_id
            env.pending = Pending(cmd.interaction_id, choice, objects["position"], objects["velocity"], cmd)
            # The run's next id to a simulator that counts from below it: the new simulator's command
            # reader may not have matched this writer yet, so it goes again soon (see watch()).
            env.pending.rejoin = cmd.interaction_id > s.interaction_id
            env.last_sent = cmd.interaction_id
            env.cmd_pub.publish(cmd)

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

    def publish_status(self, env: Env, last_reward: float) -> None:
        cov = self.role.coverage
        losses, rewards = zip(*self.window)
        msg = AgentStatus(interactions=self.role.interactions, action_coverage=cov.action_coverage(),
                          triples_tried=cov.triple_fraction(), full_coverage_at=int(cov.full_at or 0),
                          mean_loss=float(np.mean(losses)), mean_reward=float(np.mean(rewards)),
                          last_reward=float(last_reward), num_objects=self.role.num_objects,
                          num_actions=self.role.num_actions)
        # The sim time of the state the simulator now waits on: one time base for every stamp of a
        # recording (the wall clock here used to mix two).
        msg.header.stamp = env.state.header.stamp
        msg.header.frame_id = env.state.header.frame_id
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
