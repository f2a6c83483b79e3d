"""ROS 2 node `simulator`: a thin adapter over intuphys_sim.world.World.

Lockstep protocol: publish `scene_state` (the state and the interaction_id the
node expects), wait for a `force_command` carrying that id, push, publish
`transition`, reset if due, publish the next `scene_state`.

QoS: see intuphys_sim.qos (scene_state and markers are latched, so a late
subscriber still gets the state the simulator waits on). Topic names are relative, so `--ros-args -r __ns:=/env0` runs several
simulators side by side.
"""
from __future__ import annotations

from builtin_interfaces.msg import Time
from intuphys_msgs.msg import ForceCommand, SceneState, Transition
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from std_srvs.srv import Trigger
from visualization_msgs.msg import Marker, MarkerArray

from .conversions import object_states, vector_array
from .node_utils import run_nodes
from .qos import CLOCK, COMMANDS, LATCHED, STREAM
from .scenes import load_scene
from .world import MODES, CommandError, World, WorldConfig

PARAMETERS = {  # name: (default, description); the type is the default's type
    "scene": ("three_objects", "scene name (file share/intuphys_sim/scenes/<name>.yaml) or path to a scene .yaml"),
    "mode": ("stationary", "'stationary' (reset after every push) or 'non_stationary' (reset when out of bounds)"),
    "max_force": (400.0, "largest accepted magnitude of each force component [N]"),
    "bounds": (3.0, "side of the square objects must stay in, non_stationary mode [m]"),
    "frame_id": ("world", "frame of every position, velocity and marker"),
    "publish_markers": (True, "publish visualization_msgs/MarkerArray on 'markers' with every scene_state"),
    "gui": (False, "open pybullet's GUI window (needs a display) instead of DIRECT mode"),
    "first_interaction": (0, "interaction id to wait for first (a restarted simulator continues a run's count)"),
}


class SimulatorNode(Node):
    def __init__(self):
        super().__init__("simulator")
        p = {name: self.declare_parameter(name, default, ParameterDescriptor(description=desc)).value
             for name, (default, desc) in PARAMETERS.items()}
        if p["mode"] not in MODES:
            raise ValueError(f"parameter mode={p['mode']!r} is not one of {MODES}")
        if p["first_interaction"] < 0:
            raise ValueError(f"parameter first_interaction={p['first_interaction']} must be >= 0")
        self.frame_id = p["frame_id"]
        self.publish_markers = p["publish_markers"]
        self.world = World(load_scene(p["scene"]), WorldConfig(
            mode=p["mode"], max_force=float(p["max_force"]), bounds=float(p["bounds"]), gui=p["gui"]))
        self.expected_id = p["first_interaction"]
        self.rejected = 0
        self.state_pub = self.create_publisher(SceneState, "scene_state", LATCHED)
        self.transition_pub = self.create_publisher(Transition, "transition", STREAM)
        self.marker_pub = self.create_publisher(MarkerArray, "markers", LATCHED)
        self.clock_pub = self.create_publisher(Clock, "/clock", CLOCK)
        self.create_subscription(ForceCommand, "force_command", self.on_command, COMMANDS)
        self.create_service(Trigger, "reset", self.on_reset)
        w = self.world
        self.get_logger().info(
            f"scene {w.scene.name!r} ({w.num_objects} spheres), mode {w.config.mode}, "
            f"max_force {w.config.max_force} N; waiting for interaction {self.expected_id}")
        self.publish_state()

    def stamp(self) -> Time:
        t = self.world.sim_time
        return Time(sec=int(t), nanosec=int(round((t - int(t)) * 1e9)) % 1_000_000_000)

    def objects(self, position, velocity):
        w = self.world
        return object_states(position, velocity, w.initial_position, w.radii, w.masses)

    def publish_state(self) -> None:
        w = self.world
        stamp = self.stamp()
        pos, vel = w.state()
        msg = SceneState(interaction_id=self.expected_id, episode=w.episode, scene=w.scene.name,
                         mode=w.config.mode, max_force=w.config.max_force,
                         rejected_commands=self.rejected, objects=self.objects(pos, vel))
        msg.header.stamp, msg.header.frame_id = stamp, self.frame_id
        self.last_state = msg
        self.clock_pub.publish(Clock(clock=stamp))
        self.state_pub.publish(msg)
        if self.publish_markers:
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

    def reject(self, why: str) -> None:
        self.rejected += 1
        self.get_logger().warning(f"rejected command #{self.rejected}: {why}; still waiting for interaction {self.expected_id}")
        self.last_state.rejected_commands = self.rejected
        self.state_pub.publish(self.last_state)

    def on_command(self, cmd: ForceCommand) -> None:
        if cmd.interaction_id != self.expected_id:
            return self.reject(f"interaction_id {cmd.interaction_id} is not the expected {self.expected_id}")
        try:
            result = self.world.push(cmd.focus, vector_array(cmd.force))
        except CommandError as err:
            return self.reject(str(err))
        msg = Transition(interaction_id=cmd.interaction_id, episode=result.episode, command=cmd, reset=result.reset,
                         before=self.objects(result.before_position, result.before_velocity),
                         after=self.objects(result.after_position, result.after_velocity))
        msg.header.stamp, msg.header.frame_id = self.stamp(), self.frame_id
        self.transition_pub.publish(msg)
        self.expected_id += 1
        self.publish_state()

    def on_reset(self, request, response):
        self.world.reset()
        self.publish_state()
        response.success, response.message = True, f"reset to the initial state; episode {self.world.episode}"
        return response

    def destroy_node(self):
        self.world.close()
        super().destroy_node()


def main(args=None):
    run_nodes([SimulatorNode], "simulator", args)


if __name__ == "__main__":
    main()
