# Preset 'rollouts' as ROS parameters: generated from intuphys_agent/core/presets.py by
# `python -m intuphys_agent.nodes.parameters --write-presets`; do not edit (a test compares them).
# The launch file applies it on top of params_file: `preset:=rollouts`.
# Sections are keyed /**/<node>, so they apply in any namespace.
/**/predictor:
  ros__parameters:
    predictor.prior_damping: true
    predictor.train_objects: all
