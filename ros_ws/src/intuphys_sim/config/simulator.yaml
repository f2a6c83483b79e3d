# ROS parameters of the intuphys simulator (ROS parameter-file format).
# `ros2 run intuphys_sim simulator --ros-args --params-file this.yaml`
# Keyed /**/simulator: it applies in any namespace (`-r __ns:=/env0` too).
/**/simulator:
  ros__parameters:
    scene: three_objects     # scene file name, or a path to a scene .yaml
    mode: stationary         # stationary | non_stationary
    max_force: 400.0         # [N], per component
    bounds: 3.0              # [m], side of the square (non_stationary resets)
    publish_markers: true
    gui: false
