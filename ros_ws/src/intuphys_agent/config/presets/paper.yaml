# Preset 'paper' as ROS parameters: generated from intuphys_agent/core/presets.py by
# `python -m intuphys_agent.nodes.parameters --write-presets`; do not edit (a test compares them).
# The launch file applies it on top of params_file: `preset:=paper`.
# Sections are keyed /**/<node>, so they apply in any namespace.
# Graph exception: dqn.encoder = 'own' (the preset's 'predictor' needs the no-ROS loop).
/**/actor:
  ros__parameters:
    buffers.actor_capacity: 100000
    buffers.prediction_capacity: 2500000
    buffers.stratified: true
    dqn.activation: relu
    dqn.batch_size: 1024
    dqn.encoder: own
    dqn.epsilon: 0.0
    dqn.gamma: 0.9
    dqn.grad_clip: 0.0
    dqn.hidden: 128
    dqn.include_latest: false
    dqn.init_logit_std: 1.0
    dqn.layers: 2
    dqn.logit_penalty: 0.0
    dqn.lr: 0.001
    dqn.normalize: action
    dqn.ns_target: clipped
    dqn.refresh_reward: false
    dqn.scale_by_count: false
    dqn.untried_margin: 0.0
    dqn.updates_per_step: 1
    max_force: 400.0
/**/motivator:
  ros__parameters:
    motivator.fixed_value: 2.71e+38
    motivator.outlier_ratio: 0.0
    motivator.phi: identity
    motivator.upper_bound: fixed
/**/predictor:
  ros__parameters:
    buffers.actor_capacity: 100000
    buffers.prediction_capacity: 2500000
    buffers.stratified: true
    max_force: 400.0
    predictor.batch_size: 1024
    predictor.contact: none
    predictor.frame: world
    predictor.grad_clip: 0.0
    predictor.hidden: 128
    predictor.include_latest: false
    predictor.layers: 2
    predictor.lr: 0.001
    predictor.prior: none
    predictor.reach: 0.0
    predictor.relation_dim: 64
    predictor.train_loss: paper
    predictor.updates_per_step: 1
