"""Small helpers shared by every intuphys node (rclpy nodes passed in; no import of rclpy here)."""
from __future__ import annotations


def warn_unknown_parameters(node) -> list[str]:
    """Log every parameter given to the node (params file, -p) that it does not declare.

    ROS ignores such overrides silently, so a typo in a YAML file (`dqn.lrr`) would
    otherwise leave the default in force without a word."""
    unknown = sorted(name for name in getattr(node, "_parameter_overrides", {})
                     if not node.has_parameter(name) and name != "use_sim_time")
    for name in unknown:
        node.get_logger().warning(f"parameter {name!r} was given but {node.get_name()} has no such parameter "
                                  f"(ignored); `ros2 param list /{node.get_name()}` shows the accepted ones")
    return unknown
