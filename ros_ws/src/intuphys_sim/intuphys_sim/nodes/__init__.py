"""The simulator's ROS node (`ros2 run intuphys_sim simulator`): one per file."""
