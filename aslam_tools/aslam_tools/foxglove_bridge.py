"""`ros2 run aslam_tools foxglove_bridge`: ROS topics live in Foxglove (foxglove-sdk WebSocket).

Every ROS topic the graph shows becomes a Foxglove channel with its ros2msg schema and ``cdr``
encoding, so Foxglove's Map, 3D, Plot and Raw Messages panels decode the native ROS types. The
bytes are forwarded as received (raw subscriptions, no re-encoding). A ROS subscription exists
only while at least one WebSocket client subscribes to the channel; latched (transient local)
topics keep their last messages and send them to each client that subscribes later. Log time is
the receive time of the node clock (simulation time with use_sim_time; the Time capability then
broadcasts /clock to the clients).

The SDK server listens on a loopback port that browsers refuse to open (a Fetch standard "bad
port", so no web page can reach it directly) behind core.ws_gate, which alone serves
``address:port``: it refuses browser pages from other origins (HTTP 403) and, with ``token`` or
``token_file``, clients that do not present the token (HTTP 401). Binding anything but a
loopback address logs a warning.
"""

import collections
import queue
import re

import foxglove
from foxglove import Channel, Schema
from foxglove.websocket import Capability
from rclpy.clock import Clock, ClockType
from rclpy.node import Node

from aslam_common.params import ParameterError
from aslam_common.ros.params import NodeParameters
from aslam_common.ros.runner import main_for

from .config import FoxgloveBridgeConfig
from .conversions import message_class, offered_qos, to_rclpy_qos
from .core import qos_yaml
from .core.recording import is_hidden
from .core.schemas import message_definition
from .core.ws_gate import (
    BROWSER_BLOCKED_PORTS,
    TokenFileError,
    WebSocketGate,
    is_loopback,
    read_token_file,
)


class _Listener:
    """foxglove ServerListener: forwards (un)subscribe events to the ROS thread."""

    def __init__(self, requests, wake):
        self._requests = requests
        self._wake = wake

    def on_subscribe(self, client, channel):
        self._requests.put(('subscribe', client.id, channel.topic))
        self._wake()

    def on_unsubscribe(self, client, channel):
        self._requests.put(('unsubscribe', client.id, channel.topic))
        self._wake()


class _Bridged:
    """One bridged topic: its Foxglove channel, ROS subscription and client subscriptions."""

    def __init__(self, topic, type_name, channel, latched, keep):
        self.topic = topic
        self.type_name = type_name
        self.channel = channel
        self.latched = latched
        self.clients = set()
        self.subscription = None
        self.cache = collections.deque(maxlen=keep)


class FoxgloveBridge(Node):
    """Advertise ROS topics as Foxglove channels and forward their CDR bytes on demand."""

    def __init__(self):
        super().__init__('foxglove_bridge')
        self.params = NodeParameters(self, FoxgloveBridgeConfig)
        cfg = self.params[FoxgloveBridgeConfig]
        self.address = cfg.address
        self._whitelist = [re.compile(p) for p in cfg.topic_whitelist]
        self._include_hidden = cfg.include_hidden
        self._depth = cfg.max_qos_depth
        self._use_sim_time = self.get_parameter('use_sim_time').value
        self._topics = {}
        self._unavailable = set()
        self._requests = queue.SimpleQueue()
        self._guard = self.create_guard_condition(self._apply_requests)
        self.forwarded = 0
        self._fox_context = foxglove.Context()
        capabilities = [Capability.Time] if self._use_sim_time else []
        token = cfg.token or None
        if cfg.token_file:
            try:
                token = read_token_file(cfg.token_file)
            except TokenFileError as exc:
                self.destroy_node()
                raise ParameterError('token_file', str(exc)) from None
        self.server = self._start_sdk_server(capabilities, cfg.send_buffer_limit)
        self.gate = WebSocketGate(cfg.address, cfg.port, self.server.port, cfg.allowed_origins,
                                  token, on_refused=self._refused)
        try:
            self.port = self.gate.start()
        except OSError as exc:
            self.server.stop()
            self.destroy_node()
            raise ParameterError('port', f'cannot serve ws://{cfg.address}:{cfg.port}: '
                                 f'{exc}') from exc
        if not is_loopback(cfg.address):
            self.get_logger().warning(
                f'serving ws://{cfg.address}:{self.port} to other machines: anyone who reaches '
                f'it sees every bridged topic' + ('' if token else
                                                   '; set token_file to require a token'))
        self._discover()
        steady = Clock(clock_type=ClockType.STEADY_TIME)   # fires without /clock too
        self._timer = self.create_timer(cfg.discovery_period_s, self._discover, clock=steady)
        if self._use_sim_time:
            self._time_timer = self.create_timer(0.1, self._broadcast_time, clock=steady)
        self.get_logger().info(
            f'Foxglove WebSocket on ws://{cfg.address}:{self.port} (subprotocol '
            f'foxglove.sdk.v1{", token required" if token else ""}); browser origins: local '
            f'pages{"".join(", " + o for o in cfg.allowed_origins)}; SDK server behind it on '
            f'127.0.0.1:{self.server.port}')

    def _start_sdk_server(self, capabilities, backlog):
        """Start the SDK server on loopback, on a port browsers refuse to open if one is free.

        Only the gate should reach it; a web page could otherwise scan loopback for it and skip
        the Origin check. Web browsers never connect to the Fetch standard's "bad ports".
        """
        for port in (*BROWSER_BLOCKED_PORTS, 0):
            try:
                server = foxglove.start_server(
                    name='aslam', host='127.0.0.1', port=port, capabilities=capabilities,
                    server_listener=_Listener(self._requests, self._guard.trigger),
                    context=self._fox_context, message_backlog_size=backlog)
            except (OSError, RuntimeError):
                continue
            if port == 0:
                self.get_logger().warning(
                    f'every browser-blocked port is taken: the SDK server is on loopback port '
                    f'{server.port}, which a local web page could find and open ungated')
            return server
        raise ParameterError('port', 'cannot start the WebSocket server on 127.0.0.1')

    # -- graph -> channels -------------------------------------------------------------
    def _wanted(self, topic):
        if is_hidden(topic) and not self._include_hidden:
            return False
        return any(p.fullmatch(topic) for p in self._whitelist)

    def _discover(self):
        seen = set()
        for topic, types in self.get_topic_names_and_types():
            seen.add(topic)
            if topic in self._topics or topic in self._unavailable or not self._wanted(topic):
                continue
            offers = offered_qos(self, topic)
            if offers:
                self._advertise(topic, types[0], offers)
        for topic in [t for t in self._topics if t not in seen]:
            self._unadvertise(topic)

    def _advertise(self, topic, type_name, offers):
        definition = message_definition(type_name)
        if not definition.encoding:
            self.get_logger().warning(f'not bridging {topic}: no definition of {type_name}')
            self._unavailable.add(topic)
            return
        channel = Channel(topic, schema=Schema(name=type_name, encoding=definition.encoding,
                                               data=definition.text.encode('utf-8')),
                          message_encoding='cdr', context=self._fox_context,
                          metadata={'offered_qos_profiles': qos_yaml.dump_profiles(offers)})
        latched = all(p.durability == 'transient_local' for p in offers)
        self._topics[topic] = _Bridged(topic, type_name, channel, latched,
                                       self._depth if latched else 0)
        self.get_logger().info(f'advertised {topic} [{type_name}]')

    def _unadvertise(self, topic):
        bridged = self._topics.pop(topic)
        if bridged.subscription is not None:
            self.destroy_subscription(bridged.subscription)
        bridged.channel.close()

    # -- client subscriptions -> ROS subscriptions ----------------------------------------
    def _apply_requests(self):
        while True:
            try:
                action, client_id, topic = self._requests.get_nowait()
            except queue.Empty:
                return
            bridged = self._topics.get(topic)
            if bridged is None:
                continue
            if action == 'subscribe':
                bridged.clients.add(client_id)
                if bridged.subscription is None:
                    self._subscribe(bridged)
                else:
                    for data, t_ns in list(bridged.cache):
                        bridged.channel.log(data, log_time=t_ns)
            else:
                bridged.clients.discard(client_id)
                if not bridged.clients and bridged.subscription is not None:
                    self.destroy_subscription(bridged.subscription)
                    bridged.subscription = None
                    bridged.cache.clear()

    def _subscribe(self, bridged):
        try:
            msg_type = message_class(bridged.type_name)
        except ImportError as exc:
            self.get_logger().error(f'cannot subscribe {bridged.topic}: {exc}')
            return
        profile, warning = qos_yaml.subscription_profile(
            offered_qos(self, bridged.topic), bridged.topic, depth=self._depth)
        if warning:
            self.get_logger().warning(warning)
        clock = self.get_clock()
        channel = bridged.channel
        cache = bridged.cache

        def forward(data):
            t_ns = clock.now().nanoseconds
            if cache.maxlen:
                cache.append((data, t_ns))
            channel.log(data, log_time=t_ns)
            self.forwarded += 1
        bridged.subscription = self.create_subscription(
            msg_type, bridged.topic, forward, to_rclpy_qos(profile), raw=True)

    def _refused(self, peer, status, origin):
        """Log a refused connection (the gate's thread; at most one line per 5 s)."""
        why = {401: 'no or wrong token',
               403: f'origin {origin!r} not allowed (add it to allowed_origins to allow that '
                    f'page)'}.get(status, 'bad request')
        self.get_logger().warning(f'refused a WebSocket client from {peer[0]}: {why} '
                                  f'(HTTP {status})', throttle_duration_sec=5.0)

    def _broadcast_time(self):
        self.server.broadcast_time(self.get_clock().now().nanoseconds)

    def shutdown(self):
        """Stop the WebSocket server and close every channel (the runner calls this)."""
        self.gate.stop()
        self.server.stop()
        for topic in list(self._topics):
            self._unadvertise(topic)


main = main_for(FoxgloveBridge, 'foxglove_bridge')
