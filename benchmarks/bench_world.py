"""Simulator speed: frames/s of the world module alone, interactions/s through the node.

    make bench            # or: . scripts/env.sh && python benchmarks/bench_world.py [--repeats 5]

The node figure is end to end: a client in this process publishes a
ForceCommand, the simulator process pushes, publishes the Transition and the next
SceneState (with markers and /clock), and the client waits for both before it
sends the next command (the lockstep protocol).
"""
import argparse
import os
import pathlib
import tempfile
import time

import numpy as np

from intuphys_sim.scenes import load_scene
from intuphys_sim.world import World

from common import machine, summary, write_json

ROOT = pathlib.Path(__file__).resolve().parent.parent
# Before rclpy is imported (in node_ips): this process's domain, on this host only.
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
os.environ.setdefault("ROS_DOMAIN_ID", str(101 - os.getpid() % 50))

SCENES = ["three_objects", "six_objects", "eight_objects"]


def pushes(n, num_objects, rng):
    focus = rng.integers(0, num_objects, n)
    force = 400.0 * rng.choice([-1.0, 0.0, 1.0], size=(n, 3))
    force[:, 2] = np.abs(force[:, 2])
    return focus, force


def world_fps(scene, frames):
    w = World(load_scene(scene))
    focus, force = pushes(frames, w.num_objects, np.random.default_rng(0))
    t = time.perf_counter()
    for k in range(frames):
        w.push(int(focus[k]), force[k])
    dt = time.perf_counter() - t
    w.close()
    return frames / dt


def node_ips(scene, interactions, log_dir):
    from rclpy.node import Node
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    from intuphys_msgs.msg import ForceCommand, SceneState, Transition

    from common import Proc, spin_until

    proc = Proc("intuphys_sim", "simulator", "-p", f"scene:={scene}", log_dir=log_dir)
    node = Node("bench_client")
    latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    last = {"state": -1, "transition": -1}
    node.create_subscription(SceneState, "scene_state", lambda m: last.__setitem__("state", m.interaction_id), latched)
    node.create_subscription(Transition, "transition", lambda m: last.__setitem__("transition", m.interaction_id), 100)
    pub = node.create_publisher(ForceCommand, "force_command", 10)
    try:
        spin_until(node, lambda: last["state"] == 0 and pub.get_subscription_count() > 0, 30, "the simulator")
        n = load_scene(scene).num_objects
        focus, force = pushes(interactions, n, np.random.default_rng(0))
        t = time.perf_counter()
        for k in range(interactions):
            # relation: any object but the focus (the simulator refuses a command naming the focus itself)
            cmd = ForceCommand(interaction_id=k, focus=int(focus[k]), relation=int((focus[k] + 1) % n))
            cmd.force.x, cmd.force.y, cmd.force.z = (float(f) for f in force[k])
            pub.publish(cmd)
            spin_until(node, lambda: last["state"] == k + 1 and last["transition"] == k, 10, f"interaction {k}")
        return interactions / (time.perf_counter() - t)
    finally:
        node.destroy_node()
        proc.stop()


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--frames", type=int, default=2000, help="pushes per world-only measurement")
    ap.add_argument("--interactions", type=int, default=500, help="interactions per node measurement")
    ap.add_argument("--no-node", action="store_true", help="skip the node measurement (no rclpy needed)")
    ap.add_argument("--json", default=str(ROOT / "docs" / "bench" / "world.json"),
                    help="raw measurements to this file [docs/bench/world.json]; '' for none")
    args = ap.parse_args()
    data = {"world_fps": {}, "node_interactions_per_s": {}}
    print(f"machine: {machine()}")
    print("world module alone: frames/s (one push + 8 steps + reading all spheres), median (min..max) of "
          f"{args.repeats}")
    for scene in SCENES:
        data["world_fps"][scene] = [world_fps(scene, args.frames) for _ in range(args.repeats)]
        print(f"  {scene:14s} {summary(data['world_fps'][scene])}")
    if args.no_node:
        if args.json:
            write_json(args.json, "bench_world", args, data)
        return
    import rclpy

    rclpy.init()
    try:
        with tempfile.TemporaryDirectory() as tmp:
            print(f"simulator node, client in another process: interactions/s, median (min..max) of {args.repeats}")
            for scene in SCENES:
                values = [node_ips(scene, args.interactions, pathlib.Path(tmp)) for _ in range(args.repeats)]
                data["node_interactions_per_s"][scene] = values
                print(f"  {scene:14s} {summary(values)}")
    finally:
        rclpy.shutdown()
    if args.json:
        write_json(args.json, "bench_world", args, data)


if __name__ == "__main__":
    main()
