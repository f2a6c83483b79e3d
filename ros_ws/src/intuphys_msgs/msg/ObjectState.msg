# The physical state of one rigid sphere of a scene, as the simulator measures it.
#
# Positions are in the world frame (the frame_id of the enclosing SceneState or
# Transition header, "world" by default): x and y on the floor plane, z up, the
# floor at z = 0. The paper's object-centric coordinates (xy from the object's
# own initial centre, z from its initial height above the floor) are derived from
# position and initial_position by the learner; they are not sent twice.

# Index of the object in its scene, 0-based; stable for the life of a scene.
uint32 id

# Centre of the sphere, world frame [m].
geometry_msgs/Point position

# Linear velocity of the centre, world frame [m/s].
geometry_msgs/Vector3 velocity

# Centre of the sphere at the start of the episode, world frame [m].
geometry_msgs/Point initial_position

# Radius of the sphere [m].
float64 radius

# Mass of the sphere [kg].
float64 mass
