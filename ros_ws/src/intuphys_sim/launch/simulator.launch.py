"""Launch the intuphys simulator alone.

    ros2 launch intuphys_sim simulator.launch.py scene:=six_objects mode:=non_stationary
"""
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue
from launch_ros.substitutions import FindPackageShare


def generate_launch_description():
    params_file = LaunchConfiguration("params_file")
    return LaunchDescription([
        DeclareLaunchArgument("scene", default_value="three_objects",
                              description="scene name (share/intuphys_sim/scenes/<name>.yaml) or path to a .yaml"),
        DeclareLaunchArgument("mode", default_value="stationary", description="stationary | non_stationary"),
        DeclareLaunchArgument("gui", default_value="false", description="open pybullet's GUI window"),
        DeclareLaunchArgument("respawn", default_value="false", description="restart the simulator 1 s after it dies"),
        DeclareLaunchArgument(
            "params_file",
            default_value=PathJoinSubstitution([FindPackageShare("intuphys_sim"), "config", "simulator.yaml"]),
            description="ROS parameter file for the simulator"),
        Node(
            package="intuphys_sim",
            executable="simulator",
            name="simulator",
            output="screen",
            respawn=LaunchConfiguration("respawn"),
            respawn_delay=1.0,
            # launch_ros reads a substituted value as YAML: strings are wrapped so that a
            # scene named like a number (or `true`) stays a string; gui is meant as a YAML bool.
            parameters=[params_file, {
                "scene": ParameterValue(LaunchConfiguration("scene"), value_type=str),
                "mode": ParameterValue(LaunchConfiguration("mode"), value_type=str),
                "gui": LaunchConfiguration("gui"),
            }],
        ),
    ])
