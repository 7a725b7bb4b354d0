"""The `sim` node with walking people, over real DDS and TCP: markers, and scans that see them.

The scans are read from the node's LD-OEM emulator with a minimal USP host on aslam_usp (the
driver is another package); the people come from /sim/people.
"""

import select
import socket
import time

import numpy as np
import pytest
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from visualization_msgs.msg import MarkerArray

from aslam_sim.raycast import cast_rays
from aslam_sim.world import World
from aslam_testing import wait_for
from aslam_usp import services as svc
from aslam_usp.angles import TICKS_PER_REV, device_to_laser_rad
from aslam_usp.codec import StreamDecoder, encode_telegram
from aslam_usp.profile import PROFILE_REPLY, RANGE_FORMAT, parse_profile
from aslam_usp.replies import plausible_reply

NO_ECHO_RAW = 250 * 256
BOX_M = 10.0
START = (5.0, 5.0)


class Host:
    """Just enough of a USP host to start the stream and read profiles."""

    def __init__(self, port):
        self.sock = socket.create_connection(('127.0.0.1', port), timeout=2.0)
        self.decoder = StreamDecoder(validator=plausible_reply)
        self.pending = []

    def next(self, wanted, timeout_s=3.0):
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            while self.pending:
                payload = self.pending.pop(0)
                if wanted(payload):
                    return payload
            ready, _, _ = select.select([self.sock], [], [], 0.05)
            if ready:
                data = self.sock.recv(65536)
                assert data, 'the emulator closed the connection'
                self.pending += self.decoder.feed(data)
        raise AssertionError('no reply from the emulator')

    def request(self, payload):
        self.sock.sendall(encode_telegram(payload))
        want = svc.reply_service(svc.service_of(payload))
        return self.next(lambda p: svc.service_of(p) == want)

    def start(self):
        for request in (svc.trans_idle(), svc.set_config_global(1, 10, 8), svc.trans_rotate(10),
                        svc.trans_measure(), svc.get_profile(0, RANGE_FORMAT)):
            self.request(request)

    def profile(self):
        return parse_profile(self.next(lambda p: svc.service_of(p) == PROFILE_REPLY
                                       and len(p) > 4))


class PeopleListener(Node):
    def __init__(self, context):
        super().__init__('people_listener', context=context)
        self.people = []
        self.create_subscription(MarkerArray, '/sim/people', self.people.append, 10)


@pytest.fixture
def listener(rclpy_context):
    node = PeopleListener(rclpy_context)
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(node)
    node.spin = lambda period: executor.spin_once(timeout_sec=period)
    yield node
    executor.shutdown()
    node.destroy_node()


def box_yaml(tmp_path):
    n = int(BOX_M / 0.05)
    occ = np.zeros((n, n), bool)
    occ[:5, :] = occ[-5:, :] = occ[:, :5] = occ[:, -5:] = True
    world = World(occ, 0.05, (0.0, 0.0), start_pose=(*START, 0.0), name='box')
    return world, world.save_yaml(tmp_path / 'box.yaml')


def _free_port():
    with socket.socket() as probe:
        probe.bind(('127.0.0.1', 0))
        return probe.getsockname()[1]


def _stamp(marker_array):
    s = marker_array.markers[0].header.stamp
    return s.sec + s.nanosec * 1e-9


def test_two_people_are_published_and_seen_in_the_scans(tmp_path, launch, listener):
    world, yaml_path = box_yaml(tmp_path)
    port = _free_port()
    sim = launch('aslam_sim', 'sim', {'world': yaml_path, 'people': 2, 'people_seed': 4,
                                      'lidar_port': port, 'speed': 0.5,
                                      'scan_noise_std_m': 0.0})
    assert wait_for(lambda: len(listener.people) > 3, 30.0, spin=listener.spin), sim.output()
    first = listener.people[-1]
    assert [m.id for m in first.markers] == [0, 1]
    assert all(m.header.frame_id == 'map' and m.scale.x == pytest.approx(0.4)
               for m in first.markers)
    host = Host(port)
    host.start()
    walls = None
    hits_near_people = 0
    for _ in range(15):
        (sector,) = host.profile().sectors
        ticks = (sector.start_dir_ticks + sector.step_ticks * np.arange(sector.n_points)) \
            % TICKS_PER_REV
        angles = device_to_laser_rad(ticks)            # robot yaw 0: laser = world angles
        if walls is None:
            walls = cast_rays(world, *START, angles, 30.0)
        raw = sector.distance_raw.astype(float)
        ranges = np.where((raw > 0) & (raw < NO_ECHO_RAW), raw / 256.0, np.inf)
        short = ranges < walls - 0.1                   # a beam stopped before the wall
        if not short.any():
            continue
        t_scan = sector.t_start_ms / 1000.0              # the revolution's start, sim time
        assert wait_for(lambda t=t_scan: _stamp(listener.people[-1]) > t + 0.3, 10.0,
                        spin=listener.spin)
        near = [m for m in listener.people if -0.1 < _stamp(m) - t_scan < 0.3]
        assert near, (t_scan, [_stamp(m) for m in listener.people[-3:]])
        people = np.array([[mk.pose.position.x, mk.pose.position.y] for m in near
                           for mk in m.markers])
        hx = START[0] + ranges[short] * np.cos(angles[short])
        hy = START[1] + ranges[short] * np.sin(angles[short])
        gap = np.hypot(hx[:, None] - people[None, :, 0], hy[:, None] - people[None, :, 1])
        assert (gap.min(axis=1) < 0.2 + 0.35).all(), gap.min(axis=1)
        hits_near_people += 1
    assert hits_near_people >= 5
    host.sock.close()
    moved = np.array([[mk.pose.position.x, mk.pose.position.y]
                      for mk in listener.people[-1].markers])
    start = np.array([[mk.pose.position.x, mk.pose.position.y] for mk in first.markers])
    assert np.hypot(*(moved - start).T).max() > 0.2         # they walk
    assert sim.stop() == 0
