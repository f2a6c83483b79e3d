"""intuphys_sim: the pybullet world of intuphys and its ROS 2 simulator node.

`intuphys_sim.scenes` and `intuphys_sim.world` never import rclpy, so the physics
can be tested and reused (offline evaluation, the no-ROS loop) on its own;
`intuphys_sim.nodes.simulator` is the thin rclpy adapter.
"""
