"""Foxglove bridge over real DDS and a real WebSocket (subprotocol foxglove.sdk.v1)."""

import asyncio
import json
import math
import re
import socket
import sys
import threading
import time

from nav_msgs.msg import OccupancyGrid
import pytest
import rclpy
from rclpy.qos import DurabilityPolicy, QoSProfile, qos_profile_sensor_data
from rclpy.serialization import deserialize_message
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from sensor_msgs.msg import LaserScan
import websockets

from aslam_testing import NodeProcess, wait_for
from aslam_tools.core.foxglove_client import FoxgloveClient
from aslam_tools.core.schemas import SEPARATOR
from aslam_tools.core.ws_gate import BROWSER_BLOCKED_PORTS


class _Node(NodeProcess):
    def output(self):
        if not self._log.closed:
            self._log.flush()
        return self.log_path.read_text(errors='replace')


@pytest.fixture
def bridge(tmp_path, ros_domain):
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        port = s.getsockname()[1]
    node = _Node('aslam_tools', 'foxglove_bridge', {'port': port, 'discovery_period_s': 0.2},
                 log_dir=tmp_path)
    yield node, f'ws://127.0.0.1:{port}'
    node.stop()
    sys.stdout.write(f'\n----- bridge -----\n{node.output()[-4000:]}')


def rosbags_decode(schema_name, schema_text, payload):
    """Decode with an independent CDR implementation, using only the advertised schema."""
    parts = schema_text.split('\n' + SEPARATOR)
    types = get_types_from_msg(parts[0], schema_name)
    for part in parts[1:]:
        header, _, body = part.partition('\n')
        package, name = header[5:].split('/')
        types.update(get_types_from_msg(body, f'{package}/msg/{name}'))
    ts = get_typestore(Stores.EMPTY)
    ts.register(types)
    return ts.deserialize_cdr(payload, schema_name)


def test_client_subscribes_to_map_and_scan_and_decodes_them(rclpy_context, bridge):
    proc, url = bridge
    node = rclpy.create_node('fox_test', context=rclpy_context)
    latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    map_pub = node.create_publisher(OccupancyGrid, '/map', latched)
    scan_pub = node.create_publisher(LaserScan, '/scan', qos_profile_sensor_data)
    grid = OccupancyGrid()
    grid.header.frame_id = 'map'
    grid.info.width, grid.info.height, grid.info.resolution = 200, 100, 0.05
    grid.info.origin.position.x = -2.5
    grid.data = [(k // 200) % 101 - 1 for k in range(20000)]
    map_pub.publish(grid)
    stop = threading.Event()

    def publish_scans():
        i = 0
        while not stop.is_set():
            scan = LaserScan()
            scan.header.frame_id = 'laser'
            scan.header.stamp.sec = i
            scan.angle_min, scan.angle_increment = -math.pi, 2 * math.pi / 2881
            scan.ranges = [1.0 + 0.001 * i] * 2881
            scan_pub.publish(scan)
            i += 1
            time.sleep(0.05)
    thread = threading.Thread(target=publish_scans, daemon=True)
    thread.start()

    async def session():
        async with FoxgloveClient(url) as client:
            channels = await client.wait_for_channels(['/map', '/scan'], 30)
            time.sleep(1.0)
            unsubscribed_count = scan_pub.get_subscription_count()
            await client.subscribe(['/map', '/scan'])
            got = {}
            deadline = time.monotonic() + 20
            while ('/map' not in got or len(got.get('/scan', [])) < 3) and \
                    time.monotonic() < deadline:
                msg = await client.next_message(deadline - time.monotonic())
                got.setdefault(msg.topic, []).append(msg)
            subscribed_count = scan_pub.get_subscription_count()
        return channels, got, unsubscribed_count, subscribed_count, client.server_info

    async def late_client():
        async with FoxgloveClient(url) as client:
            await client.subscribe(['/map'])
            return await client.next_message(10)

    try:
        channels, got, before, during, info = asyncio.run(session())
        late = asyncio.run(late_client())     # the latched map reaches a later client too
    finally:
        stop.set()
        thread.join(5)
    assert info['name'] == 'aslam'
    for topic, type_name in (('/map', 'nav_msgs/msg/OccupancyGrid'),
                             ('/scan', 'sensor_msgs/msg/LaserScan')):
        ch = channels[topic]
        assert (ch.encoding, ch.schema_encoding, ch.schema_name) == ('cdr', 'ros2msg', type_name)
    assert before == 0 and during == 1        # ROS subscription only while a client listens
    m = deserialize_message(got['/map'][0].payload, OccupancyGrid)
    assert (m.info.width, m.info.height, m.info.origin.position.x) == (200, 100, -2.5)
    assert list(m.data[:401:200]) == [-1, 0, 1]
    s = deserialize_message(got['/scan'][-1].payload, LaserScan)
    assert len(s.ranges) == 2881 and s.header.frame_id == 'laser'
    independent = rosbags_decode(channels['/scan'].schema_name, channels['/scan'].schema,
                                 got['/scan'][-1].payload)
    assert independent.header.stamp.sec == s.header.stamp.sec
    assert len(independent.ranges) == 2881
    assert abs(got['/scan'][-1].log_time_ns / 1e9 - time.time()) < 60
    assert deserialize_message(late.payload, OccupancyGrid).info.width == 200
    assert wait_for(lambda: scan_pub.get_subscription_count() == 0, 15)   # client gone
    node.destroy_node()


def test_bad_port_parameter_is_a_startup_error(tmp_path, ros_domain):
    node = _Node('aslam_tools', 'foxglove_bridge', {'port': 70000}, log_dir=tmp_path)
    assert wait_for(lambda: not node.alive(), 30)
    assert node.proc.returncode != 0 and 'port' in node.output()
    node.stop()


# -- who may connect: loopback by default, Origin allow-list, shared token ----------------------

TOKEN = 'a-long-shared-viewer-token-0123'


def _free_port():
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


def _listen_addresses(port):
    """Local addresses with a TCP socket listening on port, from /proc/net/tcp{,6}."""
    found = set()
    for table in ('/proc/net/tcp', '/proc/net/tcp6'):
        with open(table) as f:
            for line in f.readlines()[1:]:
                local, state = line.split()[1], line.split()[3]
                addr, hex_port = local.split(':')
                if state == '0A' and int(hex_port, 16) == port:
                    found.add(socket.inet_ntop(
                        socket.AF_INET if len(addr) == 8 else socket.AF_INET6,
                        bytes.fromhex(addr)[::-1] if len(addr) == 8 else b''.join(
                            bytes.fromhex(addr[i:i + 8])[::-1] for i in range(0, 32, 8))))
    return found


def _start(tmp_path, **params):
    port = _free_port()
    node = _Node('aslam_tools', 'foxglove_bridge', {'port': port, **params}, log_dir=tmp_path)
    assert wait_for(lambda: port in {int(line.split()[1].split(':')[1], 16) for line in
                                     open('/proc/net/tcp').readlines()[1:]
                                     if line.split()[3] == '0A'} or not node.alive(), 30)
    return node, port


async def _server_info(url, **kwargs):
    """Open a WebSocket as Foxglove does; return the serverInfo op or the refusal's status."""
    try:
        async with websockets.connect(url, subprotocols=['foxglove.sdk.v1'],
                                      open_timeout=10, **kwargs) as ws:
            return json.loads(await asyncio.wait_for(ws.recv(), 10))
    except websockets.exceptions.InvalidStatus as exc:
        return exc.response.status_code


def test_default_bind_is_loopback_and_foreign_origins_are_refused(tmp_path, ros_domain):
    node, port = _start(tmp_path)
    try:
        assert _listen_addresses(port) == {'127.0.0.1'}
        url = f'ws://127.0.0.1:{port}'
        assert asyncio.run(_server_info(url, origin='https://evil.example')) == 403
        assert asyncio.run(_server_info(url, origin='http://localhost:3000'))['name'] == 'aslam'
        assert asyncio.run(_server_info(url))['op'] == 'serverInfo'     # no Origin: no browser
        assert wait_for(lambda: "origin 'https://evil.example' not allowed" in node.output(), 10)
        sdk = r'SDK server behind it on 127\.0\.0\.1:(\d+)'     # stdout: may come later
        assert wait_for(lambda: re.search(sdk, node.output()), 10)
        internal = int(re.search(sdk, node.output()).group(1))
        assert internal in BROWSER_BLOCKED_PORTS and _listen_addresses(internal) == {'127.0.0.1'}
        assert 'to other machines' not in node.output()
    finally:
        node.stop()


def test_token_file_is_required_when_set(tmp_path, ros_domain):
    token_file = tmp_path / 'viewer.token'
    token_file.write_text(TOKEN + '\n')
    token_file.chmod(0o600)
    node, port = _start(tmp_path, token_file=str(token_file),
                        allowed_origins=['https://app.foxglove.dev'])
    try:
        url = f'ws://127.0.0.1:{port}/'
        assert asyncio.run(_server_info(url)) == 401
        assert asyncio.run(_server_info(url + '?token=' + TOKEN[::-1])) == 401
        info = asyncio.run(_server_info(url + '?token=' + TOKEN,
                                        origin='https://app.foxglove.dev'))
        assert info['name'] == 'aslam'
        assert asyncio.run(_server_info(url, additional_headers={
            'Authorization': f'Bearer {TOKEN}'}))['name'] == 'aslam'
        assert TOKEN not in node.output()
    finally:
        node.stop()


def test_token_file_readable_by_others_is_a_startup_error(tmp_path, ros_domain):
    token_file = tmp_path / 'viewer.token'
    token_file.write_text(TOKEN)
    token_file.chmod(0o644)
    node = _Node('aslam_tools', 'foxglove_bridge', {'port': _free_port(),
                                                    'token_file': str(token_file)},
                 log_dir=tmp_path)
    assert wait_for(lambda: not node.alive(), 30)
    assert node.proc.returncode != 0
    assert 'token_file' in node.output() and f'chmod 600 {token_file}' in node.output()
    node.stop()


def test_non_loopback_address_logs_a_warning(tmp_path, ros_domain):
    token_file = tmp_path / 'viewer.token'
    token_file.write_text(TOKEN)
    token_file.chmod(0o600)
    node, port = _start(tmp_path, address='0.0.0.0', token_file=str(token_file))
    try:
        assert _listen_addresses(port) == {'0.0.0.0'}
        assert wait_for(lambda: 'to other machines' in node.output(), 10)
        assert asyncio.run(_server_info(f'ws://127.0.0.1:{port}')) == 401
    finally:
        node.stop()
