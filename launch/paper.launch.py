"""
Start the paper scenario's node graph with one params file (needs a ROS 2 install).

    ros2 launch twolink_ros paper.launch.py
    ros2 launch twolink_ros paper.launch.py params_file:=/path/to/my.yaml record:=false

The same graph as `twolink run`: plant, trajectory, disturbance and controller, each
its own process, all reading the same params file; the recorder writes a bag into
``bag`` unless ``record:=false``.
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

GRAPH = ('plant', 'trajectory', 'disturbance', 'controller')


def generate_launch_description():
    """Launch description of the four nodes and the recorder."""
    default_params = os.path.join(get_package_share_directory('twolink_ros'), 'config',
                                  'paper.yaml')
    params = LaunchConfiguration('params_file')
    nodes = [Node(package='twolink_ros', executable=name, name=name, output='screen',
                  parameters=[params]) for name in GRAPH]
    recorder = Node(package='twolink_ros', executable='recorder', name='recorder',
                    output='screen', condition=IfCondition(LaunchConfiguration('record')),
                    parameters=[params, {'bag': LaunchConfiguration('bag')}])
    return LaunchDescription([
        DeclareLaunchArgument('params_file', default_value=default_params,
                              description='ROS 2 params file for every node'),
        DeclareLaunchArgument('record', default_value='true',
                              description='record a bag of the run'),
        DeclareLaunchArgument('bag', default_value='twolink_bag',
                              description='bag folder to write'),
        recorder,
        *nodes,
    ])
