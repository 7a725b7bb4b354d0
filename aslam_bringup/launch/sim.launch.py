"""Everything in simulation: sim (LD-OEM and base emulators), both drivers, the off-board stack.

ros2 launch aslam_bringup sim.launch.py world:=paper_corridor speed:=2.0
The drivers talk to the emulators exactly as to the hardware: TCP to 127.0.0.1:lidar_port, a
serial pty linked at base_port; every node runs on the simulator's /clock. The LoRa key file
is created on first use (32 random bytes, mode 0600), as the demo does. Every node of the
stack is required: when one exits the whole launch shuts down (the explorer then aborts an
active Explore goal, so its client gets a result); the Foxglove bridge and the recorder may
exit alone.
"""

from launch import LaunchDescription
from launch.actions import (
    DeclareLaunchArgument,
    IncludeLaunchDescription,
    OpaqueFunction,
    RegisterEventHandler,
    SetLaunchConfiguration,
    Shutdown,
)
from launch.event_handlers import OnProcessExit
from launch.launch_description_sources import PythonLaunchDescriptionSource
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.substitutions import FindPackageShare

REQUIRED = ('sim', 'ld_oem_driver', 'base_driver', 'slam', 'frontier', 'planner', 'explorer')


def share(*parts):
    return PathJoinSubstitution([FindPackageShare('aslam_bringup'), *parts])


def create_key(context):
    """Create the LoRa key file unless it exists (mode 0600); pass on its expanded path."""
    from aslam_bringup.processes import ensure_key_file
    path = ensure_key_file(LaunchConfiguration('key_file').perform(context))
    return [SetLaunchConfiguration('key_file', str(path))]


def shutdown_if_required(event, _context):
    """Shut the whole launch down, naming the node, when a node of the stack exited."""
    name = getattr(event.action, 'node_executable', None) or event.process_name
    if name in REQUIRED:
        return [Shutdown(reason=f'{name} exited with code {event.returncode}')]
    return None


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
        DeclareLaunchArgument('key_file', default_value='~/.config/aslam/lora.key',
                              description='LoRa link key shared by emulator and driver; '
                                          'created (0600) when missing'),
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
        launch_arguments={'use_sim_time': 'true', 'foxglove_address': '127.0.0.1',
                          'robot_params_file': LaunchConfiguration('robot_params_file'),
                          'foxglove': LaunchConfiguration('foxglove'),
                          'bag': LaunchConfiguration('bag')}.items())
    on_exit = RegisterEventHandler(OnProcessExit(on_exit=shutdown_if_required))
    return LaunchDescription(args + [OpaqueFunction(function=create_key), on_exit,
                                     sim, robot, offboard])
