"""ROS 2 node `simulator`: a thin adapter over intuphys_sim.world.World.

Lockstep protocol: publish `scene_state` (the state and the interaction_id the
node expects), wait for a `force_command` carrying that id, push, publish
`transition`, reset if due, publish the next `scene_state`.

QoS: see intuphys_sim.plumbing.qos (scene_state and markers are latched, so a late
subscriber still gets the state the simulator waits on). Topic names are relative, so
`--ros-args -r __ns:=/env0` runs several simulators side by side (intuphys_sim.plumbing.envs): each in
its own frame (`env0/world`), and only one of them (env0's) publishes the absolute /clock.

force_command is an open door: a refused command (stale or future id, bad index,
non-finite or too large force) costs O(1): it is counted per reason, logged at
most once a second per reason, and the latched state is republished at most
twice a second with the new rejected_commands count (so a sender still learns
what the simulator waits for), never once per refused command. The command
queue is deep (intuphys_sim.plumbing.qos.INBOX), so a flood does not push the actor's
valid command out before it is taken; the actor resends a command that was lost.
The reset service advances the expected interaction id: a command sent before
the reset is refused as stale instead of being applied to the reset state.

A simulator started again by hand (`ros2 run`, no id_file) would count the run's ids from 0 again.
Until it has taken its first command it therefore takes one whose id is ahead of what it expects,
if the command was made for its own state (the header stamp and frame of the state it published),
and goes on from that id: the actor, which knows the run's next id, brings it up to date, and no id
of the run is used twice (a command resent to the dead predecessor, a stale id, and any command once
one was taken are still refused).

With `transition_readers` N > 0 the simulator takes commands (and publishes its
first state) only once its transition publisher has matched N readers, or after
intuphys_sim.plumbing.readers.READERS_TIMEOUT (its ReaderGate). A restarted simulator is a new
DDS writer: a reader that has not matched it yet misses its first samples (reliable,
volatile: no history for a late match), which is how a recorder lost a restarted
simulator's first transitions.
"""
from __future__ import annotations

import time

from builtin_interfaces.msg import Time
from rclpy.clock import Clock as RosClock
from rclpy.clock import ClockType
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from std_srvs.srv import Trigger
from visualization_msgs.msg import Marker, MarkerArray

from intuphys_msgs.msg import ForceCommand, SceneState, Transition
from intuphys_sim.plumbing import cdr
from intuphys_sim.plumbing import validation as v
from intuphys_sim.plumbing.conversions import vector_array
from intuphys_sim.plumbing.health import NodeHealth
from intuphys_sim.plumbing.ids import IdFile, NextIds
from intuphys_sim.plumbing.node_utils import run_nodes
from intuphys_sim.plumbing.params import declare
from intuphys_sim.plumbing.qos import CLOCK, INBOX, LATCHED, STREAM
from intuphys_sim.plumbing.readers import ReaderGate, readers_spec
from intuphys_sim.scenes import DEFAULT_SCENE, load_scene
from intuphys_sim.spec import OneOf, Range, Spec
from intuphys_sim.world import MAX_RESET_JITTER, MODES, CommandError, World, WorldConfig

_WORLD = WorldConfig()  # the defaults of the world's settings: the parameters below start from them
PARAMETERS = {
    "scene": Spec(DEFAULT_SCENE, "scene name (file share/intuphys_sim/scenes/<name>.yaml) or path to a scene .yaml"),
    "mode": Spec(_WORLD.mode, "'stationary' (reset after every push) or 'non_stationary' (reset when out of bounds)",
                 OneOf(MODES)),
    "max_force": Spec(_WORLD.max_force, "largest accepted magnitude of each force component [N]",
                      Range(0.0, low_open=True)),
    "bounds": Spec(_WORLD.bounds, "side of the square objects must stay in, non_stationary mode [m]",
                   Range(0.0, low_open=True)),
    "frame_id": Spec("", "frame of every position, velocity and marker; '' = 'world' prefixed by the node's "
                         "namespace: world without one (one environment), env0/world under /env0"),
    "publish_markers": Spec(True, "publish visualization_msgs/MarkerArray on 'markers' (the spheres, for RViz and "
                                  "Foxglove)", read_only=False),
    "markers_rate": Spec(10.0, "at most this many MarkerArrays a second, the latest state's always last (a live "
                               "view needs no more; each is rebuilt from scene_state and the scene if need be); "
                               "0 = one with every scene_state [Hz]", Range(0.0), read_only=False),
    "publish_clock": Spec(True, "publish /clock (sim time) with every scene_state; only one simulator of a graph "
                                "may (with several environments, env0's: the launch file and experiment set "
                                "false for the others)"),
    "reset_jitter": Spec(_WORLD.reset_jitter, "at every reset move each sphere by up to this much in x and y from "
                                              "the scene's layout [m] (0: the paper's fixed layout; the first episode "
                                              "is always the scene's)",
                         Range(0.0, MAX_RESET_JITTER)),
    "reset_seed": Spec(_WORLD.reset_seed, "seed of the reset layouts: episode k's is drawn from (reset_seed, k) alone; "
                                          "give each environment its own", Range(0, integer=True)),
    "gui": Spec(_WORLD.gui, "open pybullet's GUI window (needs a display) instead of DIRECT mode"),
    "first_interaction": Spec(0, "interaction id to wait for first (a restarted simulator continues a run's count)",
                              Range(0, integer=True)),
    "first_episode": Spec(0, "episode to begin with (a restarted simulator continues a run's count; with "
                             "reset_jitter episode k is a layout, so a restart from 0 would replay the first ones)",
                          Range(0, integer=True)),
    "transition_readers": readers_spec("transition", "predictor, motivator, recorder, ...; no command is taken "
                                                      "until then"),
    "id_file": Spec("", "file that holds the next interaction id, episode and sim-time frame, written before each "
                        "transition is published; a simulator started on an existing one waits for "
                        "max(first_interaction, its id), begins episode max(first_episode, its episode) and goes "
                        "on with its sim time, so a restart never reuses an id its killed predecessor may have "
                        "sent, nor an episode it pushed in, and its /clock does not jump back ('' = none)"),
}
REPUBLISH_PERIOD = 0.5  # [s] at most this often the state is republished after refused commands
MARKERS_TRAILING = 0.1  # [s] a MarkerArray held back by markers_rate goes out this long after, if still due
JOIN_WAIT = 2.0  # [s] joining a running graph, the first transition waits at most this long for its readers


class SimulatorNode(Node):
    def __init__(self):
        super().__init__("simulator")
        self.params = p = declare(self, PARAMETERS)
        # Each environment its own frame: markers of env0 and env1 must not be drawn on top of each
        # other in one `world`. Without a namespace it is today's `world`.
        self.frame_id = p["frame_id"] or "/".join(x for x in (self.get_namespace().strip("/"), "world") if x)
        self.world = World(load_scene(p["scene"]), WorldConfig(
            mode=p["mode"], max_force=float(p["max_force"]), bounds=float(p["bounds"]), gui=p["gui"],
            reset_jitter=float(p["reset_jitter"]), reset_seed=p["reset_seed"]))
        self.ids = IdFile(p["id_file"]) if p["id_file"] else None
        stored = self.ids.read() if self.ids else NextIds(0, 0, 0)
        self.expected_id = max(p["first_interaction"], stored.interaction)
        if max(p["first_episode"], stored.episode):
            self.world.begin_episode(max(p["first_episode"], stored.episode))
        self.world.continue_time(stored.frame)  # the predecessor's clock goes on (0 without one)
        self.commanded = False  # a command taken since start: only before it can the actor's id be adopted
        self.republish_due = False  # refused commands since the state was last published
        self.last_published = 0.0
        self.health = NodeHealth(self, self.status)
        self.state_pub = self.create_publisher(SceneState, "scene_state", LATCHED)
        transition_pub = self.create_publisher(Transition, "transition", STREAM)  # gated below
        self.marker_pub = self.create_publisher(MarkerArray, "markers", LATCHED)
        self.clock_pub = self.create_publisher(Clock, "/clock", CLOCK) if p["publish_clock"] else None
        self.create_service(Trigger, "reset", self.on_reset)
        steady = RosClock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(REPUBLISH_PERIOD, self.republish, clock=steady)
        self.markers_due = None  # (positions, stamp) of the latest state whose markers are not out yet
        self.markers_at = -1e9  # monotonic time the last MarkerArray went out
        # Armed only while a MarkerArray is held back, so an idle simulator has no timer to wake for.
        self.markers_timer = self.create_timer(MARKERS_TRAILING, self.publish_markers, clock=steady)
        self.markers_timer.cancel()
        w = self.world
        self.get_logger().info(
            f"scene {w.scene.name!r} ({w.num_objects} spheres), mode {w.config.mode}, "
            f"max_force {w.config.max_force} N"
            + (f", reset_jitter {w.config.reset_jitter} m (seed {w.config.reset_seed})"
               if w.config.reset_jitter else "")
            + (f", from episode {w.episode}" if w.episode else "")
            + (f", sim time from {w.sim_time:.3f} s" if w.frame else "")
            + f"; waiting for interaction {self.expected_id}")
        # The transition publisher's gate: force_command is subscribed (and the first state published)
        # only once it opens, so no command is taken before every reader listens for its transition.
        self.transitions = ReaderGate(self, transition_pub, p["transition_readers"], on_open=self.start)

    def start(self) -> None:
        """Subscribe to force_command and publish the first state (the transition gate is open).
        Until then no command can be taken: the actor resends its command until one is."""
        self.create_subscription(ForceCommand, "force_command", self.on_command, INBOX)
        self.publish_state()

    def stamp(self) -> Time:
        t = self.world.sim_time
        return Time(sec=int(t), nanosec=int(round((t - int(t)) * 1e9)) % 1_000_000_000)

    def objects(self, position, velocity):
        """ObjectState[] as the [N, 11] block cdr writes (positions and velocities of this world's spheres)."""
        w = self.world
        return cdr.object_values(position, velocity, w.initial_position, w.radii, w.masses)

    def state_bytes(self) -> bytes:
        """The latest SceneState, serialized here (plumbing.cdr, without rclpy's object per field), with the
        rejected_commands count of now."""
        w, (stamp, interaction_id, episode, objects) = self.world, self.last_state
        return cdr.encode_scene_state(stamp, self.frame_id, interaction_id, episode, w.scene.name, w.config.mode,
                                      w.config.max_force,
                                      self.health.rejections.by_topic().get("force_command", 0), objects)

    def publish_state(self) -> None:
        w = self.world
        stamp = self.stamp()
        pos, vel = w.state()
        self.last_state = ((stamp.sec, stamp.nanosec), self.expected_id, w.episode, self.objects(pos, vel))
        if self.clock_pub:
            self.clock_pub.publish(Clock(clock=stamp))
        self.state_pub.publish(self.state_bytes())
        self.republish_due, self.last_published = False, time.monotonic()
        if self.params["publish_markers"]:
            self.markers_due = (pos, stamp)
            self.publish_markers()

    def publish_markers(self) -> None:
        """The latest state's MarkerArray, if one is due and markers_rate allows it now; else the timer
        sends it a little later, so the live view always ends on the state the simulator waits on."""
        rate = self.params["markers_rate"]
        if self.markers_due is None:
            self.markers_timer.cancel()
            return
        if rate > 0 and time.monotonic() - self.markers_at < 1.0 / rate:
            if self.markers_timer.is_canceled():
                self.markers_timer.reset()
            return
        pos, stamp = self.markers_due
        self.markers_due, self.markers_at = None, time.monotonic()
        self.markers_timer.cancel()
        self.marker_pub.publish(self.markers(pos, stamp))

    def markers(self, pos, stamp) -> MarkerArray:
        out = MarkerArray()
        for k in range(self.world.num_objects):
            m = Marker(ns="intuphys", id=k, type=Marker.SPHERE, action=Marker.ADD)
            m.header.stamp, m.header.frame_id = stamp, self.frame_id
            m.pose.position.x, m.pose.position.y, m.pose.position.z = (float(c) for c in pos[k])
            m.pose.orientation.w = 1.0
            m.scale.x = m.scale.y = m.scale.z = 2.0 * float(self.world.radii[k])
            m.color.r, m.color.g, m.color.b, m.color.a = (float(c) for c in self.world.colors[k])
            out.markers.append(m)
        return out

    def reject(self, problem) -> None:
        reason, detail = problem
        self.health.reject("force_command", reason, f"{detail}; still waiting for interaction {self.expected_id}")
        self.republish_due = True

    def republish(self) -> None:
        """The latched state again, with the new rejected_commands count (at most every REPUBLISH_PERIOD)."""
        if self.republish_due and time.monotonic() - self.last_published >= REPUBLISH_PERIOD:
            self.state_pub.publish(self.state_bytes())
            self.republish_due, self.last_published = False, time.monotonic()

    def status(self):
        n = self.world.num_objects
        return "OK", f"waiting for interaction {self.expected_id}", {
            "scene": self.world.scene.name, "objects": n, "mode": self.world.config.mode,
            "expected interaction_id": self.expected_id, "episode": self.world.episode,
            "sim time [s]": self.world.sim_time}

    def on_command(self, cmd: ForceCommand) -> None:
        force = vector_array(cmd.force)
        fields = (v.check_choice(cmd.focus, cmd.relation, self.world.num_objects)
                  or v.check_force(force, self.world.config.max_force))
        ahead = cmd.interaction_id > self.expected_id
        # Made for this simulator's own state (the actor stamps a command with the state it answers): a
        # command resent to the dead predecessor, which that one may have taken already, is not adopted.
        mine = ((cmd.header.stamp.sec, cmd.header.stamp.nanosec), cmd.header.frame_id) == (
            self.last_state[0], self.frame_id)
        if ahead and mine and not self.commanded and not fields:
            # The run's next id, from the actor (module docstring): this simulator joins the run there.
            self.get_logger().info(f"joining the run at interaction {cmd.interaction_id} (the actor's command; "
                                   f"this simulator had counted from {self.expected_id})")
            self.expected_id = cmd.interaction_id
            # The graph's readers of transition were there before this process: its first transition waits
            # until they have matched this new writer (not at all if they have), JOIN_WAIT at most.
            self.transitions.hold_again(self.count_subscribers("transition"), JOIN_WAIT)
        problem = v.check_interaction_id(cmd.interaction_id, self.expected_id) or fields
        if problem:
            return self.reject(problem)
        self.commanded = True
        try:
            result = self.world.push(cmd.focus, force)
        except CommandError as err:  # what the checks above let through but the world refuses
            return self.reject(("refused by the world", str(err)))
        self.health.rates.add("interactions")
        stamp = self.stamp()
        msg = cdr.encode_transition((stamp.sec, stamp.nanosec), self.frame_id, cmd.interaction_id, result.episode,
                                    cmd, self.objects(result.before_position, result.before_velocity),
                                    self.objects(result.after_position, result.after_velocity), bool(result.reset))
        if self.ids:  # before publishing: a kill between the two skips an id (a named gap), never reuses it
            # The episode a successor begins: this one if the push ended it (the reset has begun the next,
            # with nothing pushed in it yet), else the next (this one's state dies with the process).
            self.ids.write(cmd.interaction_id + 1, self.world.episode + (0 if result.reset else 1), self.world.frame)
        self.transitions.publish(msg)  # open: no command is taken before
        self.expected_id += 1
        self.publish_state()

    def on_reset(self, request, response):
        self.world.reset()
        # A command already on its way was made for the state before the reset: advancing the
        # expected id makes the simulator refuse it as stale instead of applying it to the reset
        # state, where the actor would learn from a state it never saw.
        self.expected_id += 1
        if self.ids:
            self.ids.write(self.expected_id, self.world.episode, self.world.frame)  # the reset began it: nothing pushed
        self.publish_state()
        response.success = True
        response.message = (f"reset to the initial state; episode {self.world.episode}, "
                            f"waiting for interaction {self.expected_id}")
        return response

    def destroy_node(self):
        self.world.close()
        if self.ids:
            self.ids.close()
        super().destroy_node()


def main(args=None):
    run_nodes([SimulatorNode], "simulator", args)


if __name__ == "__main__":
    main()
