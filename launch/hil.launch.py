"""ros2 launch catenary_sim hil.launch.py [scenario:=pantocat] [speed:=320] [pantographs:=1] [spacing:=0.0]
                                        [relay:=topics] [rig:=127.0.0.1:47300] [emulate_rig:=true]
                                        [compensate_delay:=0.0] [controller_timeout:=1.0] [real_time:=false]
                                        [out:=out/hil-run]

A HIL rig in a ROS 2 graph: catenary_node, N pantograph_node in relay mode (namespaces /pantograph_<i>),
each forwarding its uplift to a controller and returning the controller's measured force, over the
controller stack's topics (relay:=topics; std_msgs/Float64MultiArray commands on
/pantograph_<i>/rig/command, geometry_msgs/WrenchStamped answers on /pantograph_<i>/rig/wrench; remap
them to your controller's) or the rig UDP protocol (relay:=udp; pantograph i's rig at rig's port + i).
With emulate_rig:=true an emulated rig (rig_emulator_node) stands in for each controller; set it false to
relay to real ones. compensate_delay:=S (> 0) compensates an actuator delay of S seconds.
"""
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

ARGUMENTS = {'scenario': 'pantocat', 'speed': '320', 'pantographs': '1', 'spacing': '0.0', 'relay': 'topics',
             'rig': '127.0.0.1:47300', 'emulate_rig': 'true', 'compensate_delay': '0.0',
             'controller_timeout': '1.0', 'real_time': 'false', 'out': 'out/hil-run'}


def _nodes(context):
    value = {name: LaunchConfiguration(name).perform(context) for name in ARGUMENTS}
    count = int(value['pantographs'])
    shared = {'scenario': value['scenario'], 'pantographs': count, 'spacing': float(value['spacing']),
              'speed': float(value['speed']), 'real_time': value['real_time'].lower() == 'true'}
    relay = {'relay': value['relay'], 'rig': value['rig'], 'controller_timeout': float(value['controller_timeout'])}
    if float(value['compensate_delay']) > 0:
        relay['compensate_delay'] = float(value['compensate_delay'])
    nodes = [Node(package='catenary_sim', executable='catenary_node', name='catenary_node', output='screen',
                  parameters=[{**shared, 'out': value['out']}], sigterm_timeout='30')]
    for i in range(count):
        nodes.append(Node(package='catenary_sim', executable='pantograph_node', name='pantograph_node',
                          namespace=f'pantograph_{i}', output='screen', parameters=[{**shared, **relay, 'index': i}]))
        if value['emulate_rig'].lower() == 'true':
            nodes.append(Node(package='catenary_sim', executable='rig_emulator_node', name='rig_emulator',
                              namespace=f'pantograph_{i}', output='screen',
                              parameters=[{**shared, 'interface': value['relay'], 'listen': value['rig'],
                                           'index': i}]))
    return nodes


def generate_launch_description() -> LaunchDescription:
    return LaunchDescription([*(DeclareLaunchArgument(name, default_value=default)
                                for name, default in ARGUMENTS.items()),
                              OpaqueFunction(function=_nodes)])
