"""ros2 launch catenary_sim nodes.launch.py [scenario:=pantocat] [pantographs:=N] [spacing:=M] [speed:=KMH]
                                          [real_time:=false] [out:=out/ros-run]

The node suite in a ROS 2 graph: one catenary_node and N pantograph_node processes (namespaces
/pantograph_0 … /pantograph_<N-1>), lock-stepped over ROS 2 topics; the catenary node records the run.
Arguments left out take the scenario's values; the launch exits 1 if any node exits non-zero.
"""
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from catenary_sim.config import load_scenario
from catenary_sim.ros_launch import RUN_ARGUMENTS, failures_fail_the_launch, run_parameters


def _nodes(context):
    values = {name: LaunchConfiguration(name).perform(context) for name in (*RUN_ARGUMENTS, 'out')}
    shared = run_parameters(values)
    count = shared.get('pantographs', load_scenario(shared['scenario']).train.pantographs)
    catenary = Node(package='catenary_sim', executable='catenary_node', name='catenary_node', output='screen',
                    parameters=[{**shared, 'out': values['out']}], sigterm_timeout='30')
    pantographs = [Node(package='catenary_sim', executable='pantograph_node', name='pantograph_node',
                        namespace=f'pantograph_{i}', output='screen', parameters=[{**shared, 'index': i}])
                   for i in range(count)]
    return [catenary, *pantographs]


def generate_launch_description() -> LaunchDescription:
    return LaunchDescription([
        *(DeclareLaunchArgument(name, default_value=default, description=description)
          for name, (default, description) in RUN_ARGUMENTS.items()),
        DeclareLaunchArgument('out', default_value='out/ros-run', description='bag directory to create'),
        failures_fail_the_launch(),
        OpaqueFunction(function=_nodes),
    ])
