"""The QoS profiles of the intuphys graph, chosen on purpose (shared by every node).

- LATCHED (scene_state, markers): reliable, transient local, depth 1. The
  simulator waits on the last state it published, so a subscriber that joins
  late (a restarted actor, `ros2 topic echo`, RViz) must still get it.
- STREAM (transition, prediction_loss, intrinsic_reward, agent_status):
  reliable, volatile, depth 1000. Every interaction is a training sample, a
  reward and a line in the log; a burst must not drop one.
- COMMANDS (force_command, the actor's writer): reliable, volatile, depth 1000.

  Why 1000: a reliable keep-last writer drops the oldest sample a reader has not
  acknowledged once its depth is exceeded. The lockstep nodes never fall behind
  (one interaction is in flight), but the recorder is outside the lockstep: while
  it stalls, the graph goes on publishing. Measured (2026-12-23, 3 objects, 400
  interactions, the recorder SIGSTOPped for 3 s mid-run): with force_command at
  depth 10 the bag lost 89 of 400 commands; at depth 1000 it lost none, nor of
  1000 interactions with an 8 s stall (tests/graph/test_recorder_stall.py). A
  keep-last writer never blocks its node, so a stalled reader still cannot stall
  the graph. What a writer holds is lost when its node exits: at a run's end the
  experiment runner waits for the recorder's counts first (wait_for_recording).
  scene_state stays depth 1 (a late
  joiner must get only the state the simulator waits on), so a stalled recorder
  keeps only the newest of the states published meanwhile; every transition
  carries its before and after states.
- INBOX (every subscription to force_command, transition, prediction_loss and
  intrinsic_reward): reliable, volatile, keep all. Any process can publish on
  these topics, and a keep-last reader queue is shared by every writer: with
  depth 10, 8,900 of a flood of 10,000 bad commands were pushed out uncounted, and
  the actor's valid command can be pushed out the same way. Measured here
  (tests/sim/test_simulator_node.py, the flood test): with keep-last 1000 the
  simulator still saw only about 2,500 of 10,000 sent in 0.3 s and lost the valid
  command sent among them; with keep all it counted all 10,000 and applied the
  valid command, in its turn, within 4 s. Keep all makes a full reader hold back
  its writers (reliable flow control) instead of dropping samples, so a flood
  slows its sender, not the graph.
- LATCHED_INBOX (every subscription to scene_state): LATCHED, but keep all. A
  depth-1 reader keeps only the newest sample, so a burst of bad states would
  overwrite the simulator's real one before the callback saw it, and the loop
  would wait on a state it never received.
"""
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
STREAM = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
COMMANDS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
INBOX = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE)
LATCHED_INBOX = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE,
                           durability=DurabilityPolicy.TRANSIENT_LOCAL)
CLOCK = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE)


def graph_topics() -> dict[str, tuple[str, QoSProfile]]:
    """Each topic of the graph (relative names resolve in a node's namespace): its type and the QoS
    its publishers offer. The recorder and the live view subscribe from this one table."""
    return {
        "scene_state": ("intuphys_msgs/msg/SceneState", LATCHED),
        "force_command": ("intuphys_msgs/msg/ForceCommand", COMMANDS),
        "transition": ("intuphys_msgs/msg/Transition", STREAM),
        "prediction_loss": ("intuphys_msgs/msg/PredictionLoss", STREAM),
        "intrinsic_reward": ("intuphys_msgs/msg/IntrinsicReward", STREAM),
        "agent_status": ("intuphys_msgs/msg/AgentStatus", STREAM),
        "markers": ("visualization_msgs/msg/MarkerArray", LATCHED),
        "/clock": ("rosgraph_msgs/msg/Clock", CLOCK),
        "/diagnostics": ("diagnostic_msgs/msg/DiagnosticArray", STREAM),
    }
