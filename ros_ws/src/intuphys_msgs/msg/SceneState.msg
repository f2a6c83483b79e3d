# The state of the whole scene while the simulator waits for the next command.
#
# The simulator is lockstep: it publishes one SceneState, then waits for a
# ForceCommand whose interaction_id equals the interaction_id below. It is
# published with transient-local durability, so a subscriber that joins late
# (a restarted actor, a `ros2 topic echo` started later) still receives the state
# the simulator is waiting on.

# stamp = simulation time of this state; frame_id = world frame of all positions.
std_msgs/Header header

# The interaction id the simulator expects in the next ForceCommand.
uint64 interaction_id

# Episode counter: 0 at start, incremented on every reset of the scene.
uint64 episode

# Name of the scene (the scene file's name without .yaml), e.g. "three_objects".
string scene

# Mode of the simulator: "stationary" or "non_stationary".
string mode

# Largest accepted magnitude of each force component [N].
float64 max_force

# Commands rejected so far (stale or future interaction_id, unknown focus or
# relation, non-finite or too large force) [count]. After rejections the
# simulator publishes this state again, unchanged but for this counter, at most
# twice a second (a flood of bad commands costs O(1) each), so a sender learns
# that it was refused and what the simulator still waits for. /diagnostics has
# the counts per reason.
uint64 rejected_commands

# Every object of the scene, in index order (objects[i].id == i).
ObjectState[] objects
