<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>intuphys_agent</name>
  <version>0.1.0</version>
  <description>Learning agent of intuphys: graph physics network predictor, internal motivator with intrinsic reward normalization, object-oriented DQN actor, MCAP recorder.</description>
  <maintainer email="maintainers@intuphys.org">intuphys maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>intuphys_msgs</exec_depend>
  <exec_depend>intuphys_sim</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <!-- The recorder imports these by type name (markers, /clock). -->
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <!-- The nodes publish /diagnostics. -->
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <!-- launch/intuphys.launch.py: `ros2 launch` is ros2launch. -->
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>ros2launch</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <!-- evaluation.py; rosdistro's rosdep/python.yaml key (pip package pybullet). -->
  <exec_depend>python3-pybullet-pip</exec_depend>
  <!-- torch (2.13.0, CPU), mcap, mcap-ros2-support, rosbags, foxglove-sdk, tensorboard and ray
       (2.61.0, the reproduction's cluster executor, imported only when a Ray address is given)
       are pip dependencies without reliable rosdep keys: docker/Dockerfile and
       requirements.txt install them. -->
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
