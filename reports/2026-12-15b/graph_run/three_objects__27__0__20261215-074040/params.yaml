simulator:
  ros__parameters:
    scene: three_objects
    mode: stationary
predictor:
  ros__parameters:
    seed: 0
    checkpoint_dir: reports/2026-12-15b/graph_run/three_objects__27__0__20261215-074040/checkpoints
motivator:
  ros__parameters:
    checkpoint_dir: reports/2026-12-15b/graph_run/three_objects__27__0__20261215-074040/checkpoints
actor:
  ros__parameters:
    seed: 0
    checkpoint_dir: reports/2026-12-15b/graph_run/three_objects__27__0__20261215-074040/checkpoints
    action_set: '27'
    mode: stationary
    max_interactions: 300
    stop_at_full_coverage: true
    tensorboard_dir: reports/2026-12-15b/graph_run/three_objects__27__0__20261215-074040/tensorboard/actor
recorder:
  ros__parameters:
    output: reports/2026-12-15b/graph_run/three_objects__27__0__20261215-074040/recording
    append: true
