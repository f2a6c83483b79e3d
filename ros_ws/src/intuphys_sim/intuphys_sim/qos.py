"""The QoS profiles of the intuphys graph, chosen on purpose (shared by every node).

- LATCHED (scene_state, markers): reliable, transient local, depth 1. The
  simulator waits on the last state it published, so a subscriber that joins
  late (a restarted actor, `ros2 topic echo`, RViz) must still get it.
- STREAM (transition, prediction_loss, intrinsic_reward, agent_status):
  reliable, volatile, depth 100. Every interaction is a training sample, a
  reward and a line in the log; a burst must not drop one.
- COMMANDS (force_command, the actor's writer): reliable, volatile, depth 10.
- INBOX (every subscription to force_command, transition, prediction_loss and
  intrinsic_reward): reliable, volatile, depth 1000. Any process can publish on
  these topics, and a keep-last reader queue is shared by every writer: with
  depth 10, 8,900 of a flood of 10,000 bad commands were pushed out of the queue
  uncounted (and the actor's valid one can be pushed out the same way) before the
  simulator could count and refuse them. The refusals cost O(1), so a deep queue is drained at once.
- CLOCK (/clock): reliable, depth 1; compatible with rclpy's best-effort clock
  subscription, so nodes started with use_sim_time follow the simulation.
"""
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
STREAM = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
COMMANDS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
INBOX = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
LATCHED_INBOX = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                           durability=DurabilityPolicy.TRANSIENT_LOCAL)
CLOCK = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE)
