"""ros2 launch catenary_sim nodes.launch.py [scenario:=pantocat] [pantographs:=1] [spacing:=0.0] [speed:=320]
                                          [real_time:=false] [out:=out/ros-run]

The node suite in a ROS 2 graph: one catenary_node and N pantograph_node processes (namespaces
/pantograph_0 … /pantograph_<N-1>), lock-stepped over ROS 2 topics; the catenary node records the run.
"""
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def _nodes(context):
    value = {name: LaunchConfiguration(name).perform(context)
             for name in ('scenario', 'pantographs', 'spacing', 'speed', 'real_time', 'out')}
    count = int(value['pantographs'])
    shared = {'scenario': value['scenario'], 'pantographs': count, 'spacing': float(value['spacing']),
              'speed': float(value['speed']), 'real_time': value['real_time'].lower() == 'true'}
    catenary = Node(package='catenary_sim', executable='catenary_node', name='catenary_node', output='screen',
                    parameters=[{**shared, 'out': value['out']}], sigterm_timeout='30')
    pantographs = [Node(package='catenary_sim', executable='pantograph_node', name='pantograph_node',
                        namespace=f'pantograph_{i}', output='screen', parameters=[{**shared, 'index': i}])
                   for i in range(count)]
    return [catenary, *pantographs]


def generate_launch_description() -> LaunchDescription:
    return LaunchDescription([
        DeclareLaunchArgument('scenario', default_value='pantocat'),
        DeclareLaunchArgument('pantographs', default_value='1'),
        DeclareLaunchArgument('spacing', default_value='0.0', description='m between pantographs'),
        DeclareLaunchArgument('speed', default_value='320', description='train speed, km/h'),
        DeclareLaunchArgument('real_time', default_value='false'),
        DeclareLaunchArgument('out', default_value='out/ros-run'),
        OpaqueFunction(function=_nodes),
    ])
