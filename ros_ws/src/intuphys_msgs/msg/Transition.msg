# What one interaction did: the scene one frame (1/30 s) before and after a push.
#
# `before` and `after` are both taken before any reset, so (before, command,
# after) is exactly one sample of the dynamics. If reset is true, the scene was
# put back to its initial state after `after` was measured.

# stamp = simulation time of `after`; frame_id = world frame.
std_msgs/Header header

# The id of the interaction (equal to command.interaction_id).
uint64 interaction_id

# Episode in which the interaction happened.
uint64 episode

# The command as it was applied.
ForceCommand command

# Every object, just before the push.
ObjectState[] before

# Every object, one frame after the push.
ObjectState[] after

# True if the scene was reset after this frame (always in stationary mode; in
# non_stationary mode when an object left the bounds).
bool reset
