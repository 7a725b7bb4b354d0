"""Off-board computer: SLAM, goal selection, A* planner and the exploration loop (+ Foxglove).

ros2 launch aslam_bringup offboard.launch.py foxglove:=true bag:=runs/today
Start the exploration with the Explore action (/explore), or explorer autostart:=true in
explorer.yaml. Open Foxglove at ws://127.0.0.1:8765 with config/foxglove_layout.json. For
viewers on other machines: foxglove_address:=0.0.0.0 foxglove_token_file:=/etc/aslam/viewer.token
(mode 0600), then open ws://<this machine>:8765/?token=<the token>.
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution, PythonExpression
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue
from launch_ros.substitutions import FindPackageShare


def config(name):
    return PathJoinSubstitution([FindPackageShare('aslam_bringup'), 'config', name])


def generate_launch_description():
    args = [
        DeclareLaunchArgument('use_sim_time', default_value='false',
                              description='use /clock (simulation or bag replay)'),
        DeclareLaunchArgument('robot_params_file', default_value=config('robot.yaml'),
                              description='robot geometry, read by every node first'),
        DeclareLaunchArgument('slam_params_file', default_value=config('slam.yaml')),
        DeclareLaunchArgument('frontier_params_file', default_value=config('frontier.yaml')),
        DeclareLaunchArgument('planner_params_file', default_value=config('planner.yaml')),
        DeclareLaunchArgument('explorer_params_file', default_value=config('explorer.yaml')),
        DeclareLaunchArgument('foxglove', default_value='true',
                              description='start the Foxglove WebSocket bridge'),
        DeclareLaunchArgument('foxglove_address', default_value='127.0.0.1',
                              description='bridge address; another than loopback serves the '
                              'LAN (use with foxglove_token_file)'),
        DeclareLaunchArgument('foxglove_port', default_value='8765'),
        DeclareLaunchArgument('foxglove_token_file', default_value='',
                              description='file (mode 0600) with the token remote viewers '
                              'add to the URL: ws://HOST:PORT/?token=...'),
        DeclareLaunchArgument('bag', default_value='',
                              description='record every topic into this bag directory'),
    ]
    use_sim_time = {'use_sim_time': LaunchConfiguration('use_sim_time')}
    robot = LaunchConfiguration('robot_params_file')
    bag = LaunchConfiguration('bag')
    nodes = [
        Node(package='aslam_slam', executable='slam', name='slam', output='screen',
             parameters=[robot, LaunchConfiguration('slam_params_file'), use_sim_time]),
        Node(package='aslam_frontier', executable='frontier', name='frontier', output='screen',
             parameters=[robot, LaunchConfiguration('frontier_params_file'), use_sim_time]),
        Node(package='aslam_planner', executable='planner', name='planner', output='screen',
             parameters=[robot, LaunchConfiguration('planner_params_file'), use_sim_time]),
        Node(package='aslam_explorer', executable='explorer', name='explorer', output='screen',
             parameters=[robot, LaunchConfiguration('explorer_params_file'), use_sim_time]),
        Node(package='aslam_tools', executable='foxglove_bridge', name='foxglove_bridge',
             output='screen', condition=IfCondition(LaunchConfiguration('foxglove')),
             parameters=[{'address': LaunchConfiguration('foxglove_address'),
                          'port': LaunchConfiguration('foxglove_port'),
                          # an empty string must stay a string (YAML would make it null)
                          'token_file': ParameterValue(
                              LaunchConfiguration('foxglove_token_file'), value_type=str),
                          'use_sim_time': LaunchConfiguration('use_sim_time')}]),
        Node(package='aslam_tools', executable='record', name='recorder', output='screen',
             arguments=['-o', bag, '--all'],
             condition=IfCondition(PythonExpression(["'", bag, "' != ''"])),
             parameters=[use_sim_time]),
    ]
    return LaunchDescription(args + nodes)
