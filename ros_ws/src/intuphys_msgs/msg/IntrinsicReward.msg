# The internal motivator's normalized reward for one interaction.
#
# reward = phi(loss) / U (Choi & Yoon, Eq. normR), clipped to [0, 1].

# stamp = stamp of the PredictionLoss it was computed from.
std_msgs/Header header

# The id of the interaction the reward is about.
uint64 interaction_id

# Index of the focus object, echoed from the ForceCommand.
uint32 focus

# Index of the relation object, echoed from the ForceCommand.
uint32 relation

# Index of the action in the agent's action set, echoed from the ForceCommand.
uint32 action

# Normalized intrinsic reward, in [0, 1] [dimensionless].
float64 reward

# The prediction loss it was computed from [m + m/s, see PredictionLoss].
float64 loss

# The upper bound U used for this reward [same unit as loss].
float64 upper_bound

# True if the scene was reset after this interaction (ends the episode).
bool reset
