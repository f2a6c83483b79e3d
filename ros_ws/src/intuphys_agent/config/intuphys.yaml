# ROS parameters of the intuphys graph (ROS parameter-file format, one section
# per node). Each section is keyed /**/<node>, so it applies to that node in any
# namespace: with envs:=2 the simulators run as /env0/simulator and /env1/simulator,
# and a bare `simulator:` key would be ignored for them (rcl matches a bare key only
# in the root namespace). `ros2 param describe /<node> <name>` shows each description;
# every name under predictor.* / dqn.* / motivator.* / buffers.*
# is a field of the core's config dataclasses (intuphys_agent/core/config.py).
/**/simulator:
  ros__parameters:
    scene: three_objects
    mode: stationary
    max_force: 400.0

/**/predictor:
  ros__parameters:
    seed: 0
    checkpoint_every: 500
    predictor.batch_size: 1024
    buffers.prediction_capacity: 2500000

/**/motivator:
  ros__parameters:
    motivator.phi: identity
    motivator.upper_bound: running_max

/**/actor:
  ros__parameters:
    seed: 0
    action_set: "27"
    mode: stationary
    max_force: 400.0
    selector: agent
    reward_timeout: 10.0
    dqn.batch_size: 1024
    buffers.actor_capacity: 100000

/**/recorder:
  ros__parameters:
    chunk_size: 262144
