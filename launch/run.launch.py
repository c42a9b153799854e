"""ros2 launch catenary_sim run.launch.py [scenario:=pantocat] [speed:=320] [stepper:=central-difference] [out:=DIR]

A whole lock-stepped run in one process (the batch job of `catenary-sim run`), started from a ROS 2 launch
description; its recording is a rosbag2 directory that `ros2 bag info/play` reads. The node suite's launch
files (catenary_node with N pantograph_node processes) come with it.
"""
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, ExecuteProcess
from launch.substitutions import LaunchConfiguration


def generate_launch_description() -> LaunchDescription:
    arguments = [DeclareLaunchArgument('scenario', default_value='pantocat'),
                 DeclareLaunchArgument('speed', default_value='320', description='train speed, km/h'),
                 DeclareLaunchArgument('stepper', default_value='central-difference'),
                 DeclareLaunchArgument('out', default_value='out/launch-run')]
    run = ExecuteProcess(
        cmd=['catenary-sim', 'run', LaunchConfiguration('scenario'), '--speed', LaunchConfiguration('speed'),
             '--stepper', LaunchConfiguration('stepper'), '--out', LaunchConfiguration('out')],
        output='screen', sigterm_timeout='30')
    return LaunchDescription(arguments + [run])
