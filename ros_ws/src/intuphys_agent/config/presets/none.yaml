# Preset 'none' as ROS parameters: generated from intuphys_agent/core/presets.py by
# `python -m intuphys_agent.nodes.parameters --write-presets`; do not edit (a test compares them).
# The launch file applies it on top of params_file: `preset:=none`.
# Sections are keyed /**/<node>, so they apply in any namespace.
# No overrides: each section sets checkpoint_dir, which the launch file overrides in turn.
/**/actor:
  ros__parameters:
    checkpoint_dir: ''
/**/motivator:
  ros__parameters:
    checkpoint_dir: ''
/**/predictor:
  ros__parameters:
    checkpoint_dir: ''
