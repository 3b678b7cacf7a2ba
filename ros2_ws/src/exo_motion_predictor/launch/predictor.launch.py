"""Launch the exo motion predictor (placeholder).

For now this only runs the model step of the predictor's command line
(`exo-predict model --urdf <urdf>`); the planning node and the controller
bridge are added by a later issue. Needs `launch` (a system ROS 2 install:
the PyPI wheels do not ship it).
"""
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, ExecuteProcess
from launch.substitutions import LaunchConfiguration


def generate_launch_description():
    urdf = LaunchConfiguration('urdf')
    return LaunchDescription([
        DeclareLaunchArgument(
            'urdf', default_value='build/human.urdf',
            description='Where `exo-predict model` writes the body model (URDF).'),
        ExecuteProcess(
            cmd=['exo-predict', 'model', '--urdf', urdf],
            output='screen'),
    ])
