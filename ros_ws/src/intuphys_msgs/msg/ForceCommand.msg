# One interaction chosen by the agent: push the focus object with a force.
#
# The simulator applies `force` to the centre of the focus object during the
# first physics step (1/240 s) of the next frame, then steps the whole frame
# (8 steps, 1/30 s). The impulse given to the object is force * 1/240 [N s].
# relation and action are the agent's bookkeeping, echoed back in the
# Transition; the simulator only checks that relation is an object other than
# focus.

# stamp = simulation time of the SceneState this command answers (the
# simulation waits while the agent decides); frame_id = frame of `force` (world).
std_msgs/Header header

# Must equal the interaction_id of the SceneState being answered; any other
# value is rejected (counted and logged) and the simulator keeps waiting.
uint64 interaction_id

# Index of the object pushed; must be a valid index of the scene.
uint32 focus

# Index of the relation object the agent attends to; an object index other
# than focus.
uint32 relation

# Index of the action in the agent's action set (bookkeeping).
uint32 action

# Force applied to the focus object, world frame [N]. Every component must be
# finite and of magnitude at most the simulator's max_force.
geometry_msgs/Vector3 force
