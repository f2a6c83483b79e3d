# The predictor's error on one interaction, computed before it trains on it.
#
# loss is the paper's training loss: the sum over the focus and the relation
# object of ||dpos - dpos'||_2 + ||dvel - dvel'||_2 (Choi & Yoon, Sec. 3.2).

# stamp = stamp of the Transition this loss is about.
std_msgs/Header header

# The id of the interaction the loss is about.
uint64 interaction_id

# Index of the focus object, echoed from the ForceCommand.
uint32 focus

# Index of the relation object, echoed from the ForceCommand.
uint32 relation

# Index of the action in the agent's action set, echoed from the ForceCommand.
uint32 action

# True if the scene was reset after this interaction (copied from Transition).
bool reset

# The paper's loss: sum of the position error [m] and velocity error [m/s] terms.
float64 loss

# Mean over focus and relation object of ||dpos - dpos'||_2 [m].
float64 position_error

# Mean over focus and relation object of ||dvel - dvel'||_2 [m/s].
float64 velocity_error
