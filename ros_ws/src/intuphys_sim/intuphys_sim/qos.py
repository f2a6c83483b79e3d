"""The QoS profiles of the intuphys graph, chosen on purpose (shared by every node).

- LATCHED (scene_state, markers): reliable, transient local, depth 1. The
  simulator waits on the last state it published, so a subscriber that joins
  late (a restarted actor, `ros2 topic echo`, RViz) must still get it.
- STREAM (transition, prediction_loss, intrinsic_reward, agent_status):
  reliable, volatile, depth 100. Every interaction is a training sample, a
  reward and a line in the log; a burst must not drop one.
- COMMANDS (force_command): reliable, volatile, depth 10.
- CLOCK (/clock): reliable, depth 1; compatible with rclpy's best-effort clock
  subscription, so nodes started with use_sim_time follow the simulation.
"""
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
STREAM = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
COMMANDS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
CLOCK = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE)
