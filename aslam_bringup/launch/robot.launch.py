"""On the robot: the SICK LD-OEM 1000 driver (TCP) and the mecanum base driver (LoRa serial).

ros2 launch aslam_bringup robot.launch.py lidar_host:=192.168.1.10 base_port:=/dev/ttyUSB0 \
    key_file:=/etc/aslam/lora.key
The LiDAR reads its own package's YAML (aslam_lidar_driver/config: 10 Hz, the device's
range_min), not the demo's 5 Hz override. Both drivers are required: when one exits, the
whole launch shuts down (the base stops on its deadman) instead of running half a robot.
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, Shutdown
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.substitutions import FindPackageShare


def config(name, package='aslam_bringup'):
    return PathJoinSubstitution([FindPackageShare(package), 'config', name])


def generate_launch_description():
    args = [
        DeclareLaunchArgument('use_sim_time', default_value='false',
                              description='use /clock (simulation or bag replay)'),
        DeclareLaunchArgument('robot_params_file', default_value=config('robot.yaml'),
                              description='robot geometry, read by every node first'),
        DeclareLaunchArgument('lidar_params_file',
                              default_value=config('ld_oem_driver.yaml', 'aslam_lidar_driver'),
                              description="ld_oem_driver parameters (the driver package's)"),
        DeclareLaunchArgument('base_params_file', default_value=config('base_driver.yaml'),
                              description='base_driver parameters'),
        DeclareLaunchArgument('lidar_host', default_value='192.168.1.10',
                              description='LD-OEM 1000 address (factory default)'),
        DeclareLaunchArgument('lidar_port', default_value='49152',
                              description='LD-OEM 1000 TCP port (factory default)'),
        DeclareLaunchArgument('base_port', default_value='/dev/ttyUSB0',
                              description='serial device (or pyserial URL) of the LoRa module'),
        DeclareLaunchArgument('key_file', default_value='/etc/aslam/lora.key',
                              description='shared LoRa link key (raw bytes, >= 16)'),
    ]
    use_sim_time = LaunchConfiguration('use_sim_time')
    robot = LaunchConfiguration('robot_params_file')
    lidar = Node(
        package='aslam_lidar_driver', executable='ld_oem_driver', name='ld_oem_driver',
        output='screen', on_exit=Shutdown(reason='ld_oem_driver exited'),
        parameters=[robot, LaunchConfiguration('lidar_params_file'),
                    {'use_sim_time': use_sim_time,
                     'host': LaunchConfiguration('lidar_host'),
                     'port': LaunchConfiguration('lidar_port')}])
    base = Node(
        package='aslam_base_lora', executable='base_driver', name='base_driver',
        output='screen', on_exit=Shutdown(reason='base_driver exited'),
        parameters=[robot, LaunchConfiguration('base_params_file'),
                    {'use_sim_time': use_sim_time,
                     'port': LaunchConfiguration('base_port'),
                     'key_file': LaunchConfiguration('key_file')}])
    return LaunchDescription(args + [lidar, base])
