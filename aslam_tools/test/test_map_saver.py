"""map_saver over real DDS: the latched /map, published before it starts, saved in nav2 format."""

import sys

from nav_msgs.msg import OccupancyGrid
import numpy as np
import rclpy
from rclpy.qos import DurabilityPolicy, QoSProfile

from aslam_common import map_io
from aslam_testing import NodeProcess, wait_for


class _Node(NodeProcess):
    def output(self):
        if not self._log.closed:
            self._log.flush()
        return self.log_path.read_text(errors='replace')


def _run(tmp_path, args, timeout=40):
    node = _Node('aslam_tools', 'map_saver', None, args, log_dir=tmp_path)
    finished = wait_for(lambda: not node.alive(), timeout)
    node.stop()
    sys.stdout.write(node.output())
    assert finished
    return node


def test_saves_the_latched_map(rclpy_context, tmp_path):
    ros = rclpy.create_node('map_pub', context=rclpy_context)
    pub = ros.create_publisher(OccupancyGrid, '/map', QoSProfile(
        depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL))
    grid = np.full((30, 50), -1, np.int8)
    grid[5:25, 5:45] = 0
    grid[5, 5:45] = 100
    grid[0, 0] = 100                                 # bottom-left cell: checks the row flip
    msg = OccupancyGrid()
    msg.header.frame_id = 'map'
    msg.info.width, msg.info.height, msg.info.resolution = 50, 30, 0.1
    msg.info.origin.position.x, msg.info.origin.position.y = -1.5, 2.0
    msg.info.origin.orientation.w = 1.0
    msg.data = grid.ravel().tolist()
    pub.publish(msg)
    node = _run(tmp_path, ['-f', str(tmp_path / 'saved' / 'office')])
    assert node.proc.returncode == 0
    loaded = map_io.load_map(str(tmp_path / 'saved' / 'office.yaml'))
    assert loaded.data.shape == (30, 50) and abs(loaded.resolution - 0.1) < 1e-6
    assert np.allclose(loaded.origin_xy[:2], (-1.5, 2.0))
    assert (np.sign(loaded.data) == np.sign(grid)).all()
    assert (tmp_path / 'saved' / 'office.pgm').is_file()
    ros.destroy_node()


def test_times_out_without_a_map(ros_domain, tmp_path):
    node = _run(tmp_path, ['-f', str(tmp_path / 'none'), '--timeout', '1.5'])
    assert node.proc.returncode == 1 and 'no map' in node.output()
    assert not (tmp_path / 'none.yaml').exists()


def test_bad_thresholds_are_rejected(ros_domain, tmp_path):
    node = _run(tmp_path, ['--occ', '0.2', '--free', '0.5'])
    assert node.proc.returncode == 2 and '--free' in node.output()
