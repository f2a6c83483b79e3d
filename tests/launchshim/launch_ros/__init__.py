"""A test-only stand-in for `launch_ros` (0.26.6, Jazzy); see ../launch/__init__.py for why."""
