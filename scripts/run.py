"""`make run` (for now): the simulator node driven by a scripted demo client.

The learning agent (predictor, motivator, actor) is not built yet; until it is,
this runs the real simulator node as its own process and pushes every sphere
with every action of the paper's 27-action set, in order, printing what each
push did. Options: --scene, --mode, --interactions.
"""
import argparse
import itertools
import os
import pathlib
import sys
import tempfile

ROOT = pathlib.Path(__file__).resolve().parent.parent
sys.path[:0] = [str(ROOT / "tests"), str(ROOT / "ros_ws" / "src" / "intuphys_sim")]
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", default="three_objects")
    ap.add_argument("--mode", default="stationary", choices=["stationary", "non_stationary"])
    ap.add_argument("--interactions", type=int, default=81)
    args = ap.parse_args()

    import numpy as np
    import rclpy
    from intuphys_msgs.msg import ForceCommand, SceneState, Transition
    from rclpy.node import Node
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    from intuphys_sim.conversions import arrays
    from rosutil import Proc, spin_until

    print("intuphys demo: the learning agent is not built yet; a scripted client drives the simulator node.")
    actions = [(x, y, z) for x in (-1, 0, 1) for y in (-1, 0, 1) for z in (0.0, 0.75, 1.0)]
    rclpy.init()
    with tempfile.TemporaryDirectory() as tmp:
        sim = Proc("intuphys_sim", "simulator", "-p", f"scene:={args.scene}", "-p", f"mode:={args.mode}",
                   log_dir=pathlib.Path(tmp))
        node = Node("demo_client")
        states, transitions = [], []
        latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        node.create_subscription(SceneState, "scene_state", states.append, latched)
        node.create_subscription(Transition, "transition", transitions.append, 100)
        pub = node.create_publisher(ForceCommand, "force_command", 10)
        try:
            spin_until(node, lambda: states and pub.get_subscription_count() > 0, 30, "the simulator")
            n = len(states[-1].objects)
            plan = itertools.islice(itertools.cycle(itertools.product(range(n), range(len(actions)))), args.interactions)
            for k, (focus, a) in enumerate(plan):
                cmd = ForceCommand(interaction_id=k, focus=focus, relation=(focus + 1) % n, action=a)
                cmd.force.x, cmd.force.y, cmd.force.z = (400.0 * c for c in actions[a])
                pub.publish(cmd)
                spin_until(node, lambda: len(transitions) > k, 10, f"interaction {k}")
                t = transitions[k]
                before, after = arrays(t.before), arrays(t.after)
                moved = np.linalg.norm(after["position"] - before["position"], axis=1)
                print(f"{k:4d} push object {focus} with {actions[a]} x 400 N: "
                      f"speed {np.linalg.norm(after['velocity'][focus]):5.2f} m/s, "
                      f"objects moved {np.array2string(moved, precision=3)} m, reset={t.reset}")
        except KeyboardInterrupt:
            pass
        finally:
            node.destroy_node()
            sim.stop()
            rclpy.shutdown()


if __name__ == "__main__":
    main()
