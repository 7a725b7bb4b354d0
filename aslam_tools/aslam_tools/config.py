"""Parameters of the `foxglove_bridge` node (the other tools are CLIs with argparse options).

Plain Python (no rclpy): ``scripts/gen_params.py`` generates config/foxglove_bridge.yaml and the
README table from ``NODES``.
"""

from dataclasses import dataclass
import re

from aslam_common.params import param, require

from .core.ws_gate import MIN_TOKEN_CHARS


@dataclass(frozen=True)
class FoxgloveBridgeConfig:
    """WebSocket server address, which topics are bridged, queue depths and discovery rate."""

    address: str = param('127.0.0.1', 'address to bind; anything but loopback serves other '
                         'machines (logs a warning; set token_file)')
    port: int = param(8765, 'WebSocket port (0 = any free port)', low=0, high=65535)
    allowed_origins: tuple = param((), 'browser origins allowed besides local pages '
                                   '(http(s)://localhost|127.0.0.1|[::1]), e.g. '
                                   'https://app.foxglove.dev; * = any', type='strs')
    token: str = param('', 'shared token remote viewers must present (ws://HOST:PORT/?token=...'
                       ' or Authorization: Bearer); prefer token_file: a parameter is readable '
                       'on the ROS graph')
    token_file: str = param('', 'file holding the token (mode 0600 or 0400)')
    topic_whitelist: tuple = param(('.*',), 'regular expressions; only matching topics are '
                                   'advertised')
    include_hidden: bool = param(False, 'also advertise hidden topics (/_action/..., service '
                                 'events)')
    max_qos_depth: int = param(10, 'queue depth of the ROS subscriptions and of the latched '
                               'cache', low=1, high=1000)
    discovery_period_s: float = param(0.5, 'time between ROS graph scans for new or vanished '
                                      'topics', unit='s', low=0.01, high=60.0)
    send_buffer_limit: int = param(1024, 'messages buffered per client before the oldest is '
                                   'dropped', low=1, high=100000)

    def validate(self):
        """Check the address, the token options and every whitelist regular expression."""
        require(self.address.strip(), 'address', 'must not be empty (127.0.0.1: this machine)')
        require(not (self.token and self.token_file), 'token',
                'give token or token_file, not both')
        require(not self.token or len(self.token) >= MIN_TOKEN_CHARS, 'token',
                f'must be at least {MIN_TOKEN_CHARS} characters')
        for pattern in self.topic_whitelist:
            try:
                re.compile(pattern)
            except re.error as exc:
                require(False, 'topic_whitelist', f'bad regular expression {pattern!r}: {exc}')


NODES = {'foxglove_bridge': (FoxgloveBridgeConfig,)}
