# Preset 'paper' as ROS parameters: generated from intuphys_agent/core/presets.py by
# `python -m intuphys_agent.nodes.parameters --write-presets`; do not edit (a test compares them).
# The launch file applies it on top of params_file: `preset:=paper`.
# Sections are keyed /**/<node>, so they apply in any namespace.
# Graph exception: dqn.encoder = 'own' (the preset's 'predictor' needs the no-ROS loop).
/**/actor:
  ros__parameters:
    buffers.prediction_capacity: 2500000
    buffers.stratified: true
    dqn.activation: relu
    dqn.batch_size: 1024
    dqn.encoder: own
    dqn.epsilon: 0.0
    dqn.grad_clip: 0.0
    dqn.include_latest: false
    dqn.init_logit_std: 1.0
    dqn.logit_penalty: 0.0
    dqn.normalize: action
    dqn.ns_target: clipped
    dqn.refresh_reward: false
    dqn.scale_by_count: false
    dqn.updates_per_step: 1
    max_force: 400.0
/**/motivator:
  ros__parameters:
    motivator.fixed_value: 100.0
    motivator.outlier_ratio: 0.0
    motivator.phi: identity
    motivator.upper_bound: fixed
/**/predictor:
  ros__parameters:
    buffers.prediction_capacity: 2500000
    buffers.stratified: true
    max_force: 400.0
    predictor.batch_size: 1024
    predictor.contact: none
    predictor.frame: world
    predictor.grad_clip: 0.0
    predictor.include_latest: false
    predictor.prior: none
    predictor.reach: 0.0
    predictor.train_loss: paper
    predictor.updates_per_step: 1
