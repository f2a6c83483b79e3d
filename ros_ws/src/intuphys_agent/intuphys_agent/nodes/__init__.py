"""The agent's ROS nodes, one per file: predictor, motivator, actor (the paper's three learning roles),
recorder (every topic to MCAP), foxglove (the live view), composed (all nodes in one process); common
and parameters are what they share (the AgentConfig fields as ROS parameters). Each node converts
messages to arrays and back around intuphys_agent.core, which never imports rclpy."""
