"""intuphys_agent: the learning agent of intuphys.

`intuphys_agent.core` is the ROS-free learning library (features, graph physics
network, object-oriented DQN, motivator, replay buffers, coverage, baselines);
the node modules beside it are thin rclpy adapters over it.
"""
