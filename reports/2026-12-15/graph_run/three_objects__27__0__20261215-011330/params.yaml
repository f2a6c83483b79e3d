simulator:
  ros__parameters:
    scene: three_objects
    mode: stationary
predictor:
  ros__parameters:
    seed: 0
    checkpoint_dir: /work/main/reports/2026-12-15/graph_run/three_objects__27__0__20261215-011330/checkpoints
motivator:
  ros__parameters:
    checkpoint_dir: /work/main/reports/2026-12-15/graph_run/three_objects__27__0__20261215-011330/checkpoints
actor:
  ros__parameters:
    seed: 0
    checkpoint_dir: /work/main/reports/2026-12-15/graph_run/three_objects__27__0__20261215-011330/checkpoints
    action_set: '27'
    mode: stationary
    max_interactions: 300
    stop_at_full_coverage: true
recorder:
  ros__parameters:
    output: /work/main/reports/2026-12-15/graph_run/three_objects__27__0__20261215-011330/recording
