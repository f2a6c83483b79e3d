simulator:
  ros__parameters:
    scene: three_objects
    mode: stationary
predictor:
  ros__parameters:
    seed: 0
    checkpoint_dir: /tmp/r5/full2/graph_run/three_objects__27__0__20261214-221737/checkpoints
motivator:
  ros__parameters:
    checkpoint_dir: /tmp/r5/full2/graph_run/three_objects__27__0__20261214-221737/checkpoints
actor:
  ros__parameters:
    seed: 0
    checkpoint_dir: /tmp/r5/full2/graph_run/three_objects__27__0__20261214-221737/checkpoints
    action_set: '27'
    mode: stationary
    max_interactions: 300
    stop_at_full_coverage: true
recorder:
  ros__parameters:
    output: /tmp/r5/full2/graph_run/three_objects__27__0__20261214-221737/recording
