"""Start one ``attitude_sim`` node.

    ros2 launch sdf_rotation_ros attitude_sim.launch.py [namespace:=sc1] [clock_mode:=master]
        [real_time_factor:=10.0] [use_sim_time:=true] [name:=attitude_sim] [params_file:=FILE]

``params_file`` defaults to the installed ``config/attitude_sim.yaml``; ``clock_mode``,
``real_time_factor`` and ``use_sim_time`` override what it says.
"""

# ruff: noqa: I001  (ruff takes this repository's launch/ folder for the launch package)
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue
from launch_ros.substitutions import FindPackageShare


def generate_launch_description() -> LaunchDescription:
    """The launch arguments and the node."""
    default_params = PathJoinSubstitution(
        [FindPackageShare("sdf_rotation_ros"), "config", "attitude_sim.yaml"])
    arguments = [
        DeclareLaunchArgument("params_file", default_value=default_params,
                              description="ROS 2 parameter file (YAML) for the node"),
        DeclareLaunchArgument("namespace", default_value="",
                              description="namespace of the node and its topics"),
        DeclareLaunchArgument("name", default_value="attitude_sim", description="node name"),
        DeclareLaunchArgument("clock_mode", default_value="realtime",
                              choices=["realtime", "sim_time", "master"],
                              description="time source: system clock, /clock, or publish /clock"),
        DeclareLaunchArgument("real_time_factor", default_value="1.0",
                              description="speed in master mode; 0 = as fast as it can"),
        DeclareLaunchArgument("use_sim_time", default_value="false",
                              description="true: the node's ROS time follows /clock"),
    ]
    node = Node(
        package="sdf_rotation_ros",
        executable="attitude_sim",
        namespace=LaunchConfiguration("namespace"),
        name=LaunchConfiguration("name"),
        parameters=[
            LaunchConfiguration("params_file"),
            {
                "clock_mode": ParameterValue(LaunchConfiguration("clock_mode"), value_type=str),
                "real_time_factor": ParameterValue(LaunchConfiguration("real_time_factor"),
                                                   value_type=float),
                "use_sim_time": ParameterValue(LaunchConfiguration("use_sim_time"),
                                               value_type=bool),
            },
        ],
        output="screen",
    )
    return LaunchDescription([*arguments, node])
