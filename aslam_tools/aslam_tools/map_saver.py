"""`ros2 run aslam_tools map_saver -f PREFIX`: save the latched /map once (nav2 map_saver_cli).

Subscribes to the map topic (reliable, transient local, so a map published before we started
still arrives), waits for one OccupancyGrid, writes ``PREFIX.yaml`` + ``PREFIX.pgm`` in nav2
map_server format through aslam_common.map_io.save_map (atomic), and exits 0; exits 1 if no map
arrives within --timeout seconds.
"""

import argparse
import sys
import time

from nav_msgs.msg import OccupancyGrid
import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.utilities import remove_ros_args

from aslam_common.ros.conversions import occupancy_from_msg
from aslam_common.ros.qos import MAP_QOS


def parse_args(argv):
    parser = argparse.ArgumentParser(prog='map_saver', description='Save /map to nav2 files.')
    parser.add_argument('-f', '--file', default='map', help='output prefix (PREFIX.yaml/.pgm)')
    parser.add_argument('-t', '--topic', default='map', help='map topic (default map)')
    parser.add_argument('--occ', type=float, default=0.65, help='occupied threshold (0..1)')
    parser.add_argument('--free', type=float, default=0.25, help='free threshold (0..1)')
    parser.add_argument('--fmt', default='pgm', choices=['pgm', 'png'], help='image format')
    parser.add_argument('--mode', default='trinary', choices=['trinary', 'scale', 'raw'],
                        help='nav2 map mode')
    parser.add_argument('--timeout', type=float, default=10.0,
                        help='seconds to wait for a map')
    args = parser.parse_args(argv)
    if not 0.0 <= args.free < args.occ <= 1.0:
        parser.error('need 0 <= --free < --occ <= 1')
    if not args.timeout > 0:
        parser.error('--timeout must be > 0')
    return args


def main(args=None):
    argv = sys.argv if args is None else args
    options = parse_args(remove_ros_args(argv)[1:])
    rclpy.init(args=argv)
    node = rclpy.create_node('map_saver')
    received = []
    node.create_subscription(OccupancyGrid, options.topic, received.append, MAP_QOS)
    code = 1
    try:
        deadline = time.monotonic() + options.timeout
        while not received and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.1)
        if not received:
            node.get_logger().error(f'no map on {node.resolve_topic_name(options.topic)} '
                                    f'within {options.timeout:g} s')
        else:
            from aslam_common import map_io
            data, geometry, yaw = occupancy_from_msg(received[0])
            path = map_io.save_map(options.file, data, geometry.resolution, geometry.origin_xy,
                                   occupied_thresh=options.occ, free_thresh=options.free,
                                   mode=options.mode, image_format=options.fmt,
                                   origin_yaw=yaw)
            node.get_logger().info(f'saved {data.shape[1]}x{data.shape[0]} map to {path}')
            code = 0
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (OSError, ValueError) as exc:
        node.get_logger().error(f'could not save the map: {exc}')
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return code


if __name__ == '__main__':
    sys.exit(main())
