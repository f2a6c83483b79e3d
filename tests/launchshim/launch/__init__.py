"""A test-only stand-in for ROS 2 `launch` (3.4.3, Jazzy): just what the intuphys launch files use.

Neither `launch` nor `launch_ros` can be installed on these machines (no PyPI wheels), yet
the launch files must be right for the real tools. This package and `launch_ros/` next to
it mirror the real semantics closely enough to evaluate those files the way `ros2 launch`
does: launch arguments and their defaults, substitutions, conditions, and the command line
launch_ros builds for each node (with its parameter files). Each class names the real
module it follows. Anything the launch files do not use raises instead of guessing.

Never on the installed path: pytest.ini puts tests/launchshim on the test process's path.
"""
from .launch_context import LaunchContext
from .launch_description import LaunchDescription
from .substitution import Substitution

__all__ = ["LaunchContext", "LaunchDescription", "Substitution"]
