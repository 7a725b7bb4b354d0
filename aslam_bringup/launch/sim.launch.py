"""Everything in simulation: sim (LD-OEM and base emulators), both drivers, the off-board stack.

ros2 launch aslam_bringup sim.launch.py world:=paper_corridor speed:=2.0
The drivers talk to the emulators exactly as to the hardware: TCP to 127.0.0.1:lidar_port, a
serial pty linked at base_port; every node runs on the simulator's /clock.
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, IncludeLaunchDescription
from launch.launch_description_sources import PythonLaunchDescriptionSource
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.substitutions import FindPackageShare


def share(*parts):
    return PathJoinSubstitution([FindPackageShare('aslam_bringup'), *parts])


def generate_launch_description():
    args = [
        DeclareLaunchArgument('world', default_value='paper_corridor',
                              description='built-in world name or nav2 map YAML'),
        DeclareLaunchArgument('seed', default_value='0'),
        DeclareLaunchArgument('speed', default_value='1.0',
                              description='simulated seconds per wall second'),
        DeclareLaunchArgument('robot_params_file', default_value=share('config', 'robot.yaml'),
                              description='robot geometry, read by every node first'),
        DeclareLaunchArgument('sim_params_file', default_value=share('config', 'sim.yaml')),
        DeclareLaunchArgument('lidar_port', default_value='49152',
                              description='TCP port of the LD-OEM emulator'),
        DeclareLaunchArgument('base_port', default_value='/tmp/aslam_base_pty',
                              description='where the base emulator links its serial pty'),
        DeclareLaunchArgument('key_file', default_value='/tmp/aslam_lora.key',
                              description='LoRa link key shared by emulator and driver'),
        DeclareLaunchArgument('foxglove', default_value='true'),
        DeclareLaunchArgument('bag', default_value=''),
    ]
    sim = Node(
        package='aslam_sim', executable='sim', name='sim', output='screen',
        parameters=[LaunchConfiguration('robot_params_file'),
                    LaunchConfiguration('sim_params_file'),
                    {'use_sim_time': True,
                     'world': LaunchConfiguration('world'),
                     'seed': LaunchConfiguration('seed'),
                     'speed': LaunchConfiguration('speed'),
                     'lidar_port': LaunchConfiguration('lidar_port'),
                     'base_port': LaunchConfiguration('base_port'),
                     'key_file': LaunchConfiguration('key_file')}])
    robot = IncludeLaunchDescription(
        PythonLaunchDescriptionSource(share('launch', 'robot.launch.py')),
        launch_arguments={'use_sim_time': 'true', 'lidar_host': '127.0.0.1',
                          'robot_params_file': LaunchConfiguration('robot_params_file'),
                          'lidar_port': LaunchConfiguration('lidar_port'),
                          'base_port': LaunchConfiguration('base_port'),
                          'key_file': LaunchConfiguration('key_file')}.items())
    offboard = IncludeLaunchDescription(
        PythonLaunchDescriptionSource(share('launch', 'offboard.launch.py')),
        launch_arguments={'use_sim_time': 'true', 'foxglove_host': '127.0.0.1',
                          'robot_params_file': LaunchConfiguration('robot_params_file'),
                          'foxglove': LaunchConfiguration('foxglove'),
                          'bag': LaunchConfiguration('bag')}.items())
    return LaunchDescription(args + [sim, robot, offboard])
