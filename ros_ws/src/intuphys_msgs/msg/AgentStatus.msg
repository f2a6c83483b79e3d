# Progress of the actor, published after every interaction it has learned from.

# stamp = simulation time of the SceneState the simulator waits on after this
# interaction (the graph's one time base); frame_id = its frame.
std_msgs/Header header

# Interactions the agent has completed (rewards received).
uint64 interactions

# Paper's action coverage: covered actions / |A| [fraction, 0..1].
float64 action_coverage

# Fraction of all (focus, relation, action) triples tried at least once [0..1].
float64 triples_tried

# Interaction count at which coverage first reached 1; 0 if not yet.
uint64 full_coverage_at

# Mean prediction loss over the last window of interactions [m + m/s].
float64 mean_loss

# Mean intrinsic reward over the last window of interactions [0..1].
float64 mean_reward

# Last reward received [0..1].
float64 last_reward

# Number of objects in the scene.
uint32 num_objects

# Size |A| of the agent's action set.
uint32 num_actions
