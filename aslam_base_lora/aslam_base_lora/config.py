"""base_driver parameters: one dataclass field per ROS parameter (no rclpy here).

``BaseDriverConfig`` is declared by the node through aslam_common.ros.params; its methods build
the protocol objects (radio, sub-band, geometry, HostLink settings) once at start-up. Only
``path_simplify_tolerance_m`` is applied while the node runs (the next path is thinned with
the new value); every other parameter shapes the link, the session or the wiring and is
read-only.
"""

from dataclasses import dataclass

from aslam_common.params import ParameterError, param, require
from aslam_lora_protocol.airtime import BANDWIDTHS_HZ, RadioConfig, time_on_air
from aslam_lora_protocol.duty_cycle import sub_band
from aslam_lora_protocol.frames import OVERHEAD
from aslam_lora_protocol.key_file import KeyFileError, read_key_file
from aslam_lora_protocol.kinematics import MecanumGeometry
from aslam_lora_protocol.link_state import LinkConfig

INSECURE_TEST_KEY = b'aslam-insecure-test-key-000000000'
FRAME_PARAMETERS = ('map_frame', 'odom_frame', 'base_frame')
_COVARIANCE = (0.001, 0.001, 1e6, 1e6, 1e6, 0.01)
# Checked in validate(): > 0 (param() bounds are inclusive).
@dataclass(frozen=True)
class BaseDriverConfig:
    """Every parameter of the base_driver node."""

    port: str = param('/dev/ttyUSB0', 'serial device of the LoRa module, or a pyserial URL '
                      '(socket://host:port, rfc2217://...)')
    baud: int = param(9600, 'UART baud rate of the module (E32/E22 default 9600)',
                      unit='baud', low=300, high=4_000_000)
    sf: int = param(7, 'LoRa spreading factor (must match the base)', low=5, high=12)
    bw_khz: float = param(125.0, 'LoRa bandwidth: 125, 250 or 500 (must match the base)',
                          unit='kHz')
    cr: int = param(1, 'LoRa coding rate index 1..4 = 4/5..4/8', low=1, high=4)
    preamble: int = param(8, 'LoRa preamble length', unit='symbols', low=6, high=65535)
    region: str = param('EU868', 'regulatory region: EU868 or US915')
    sub_band: str = param('g3', 'EU868: k, g, g1, g2, g3 (10 %), g4; US915: hopping, '
                          'single_channel')
    duty_window_s: float = param(0.0, 'duty-cycle window; 0 = the regulatory one (3600 s '
                                 'EU868)', unit='s', low=0.0)
    max_packet: int = param(58, 'largest air packet: 58 for E32-class, up to 240 for E22',
                            unit='bytes', low=40, high=255)
    key_file: str = param('', 'file with the raw link key (>= 16 bytes, mode 0600 or 0400; '
                          'shared with the base)')
    insecure_no_key: bool = param(False, 'tests only: run with a fixed, public key')
    wheel_radius: float = param(0.05, 'wheel radius r (paper eq. 1-2)', unit='m', gt=0.0)
    l: float = param(0.2, 'half wheelbase l: centre to axle along x', unit='m', gt=0.0)  # noqa: E741
    b: float = param(0.2, 'half track b: centre to wheel along y', unit='m', gt=0.0)
    max_speed_mps: float = param(0.4, 'path speed when a goal does not ask for one, and its '
                                 'cap', unit='m/s', gt=0.0)
    max_vx_mps: float = param(0.5, 'manual (cmd_vel) limit along x', unit='m/s', gt=0.0)
    max_vy_mps: float = param(0.5, 'manual (cmd_vel) limit along y', unit='m/s', gt=0.0)
    max_wz_radps: float = param(1.0, 'yaw rate limit', unit='rad/s', gt=0.0)
    max_wheel_radps: float = param(0.0, 'wheel speed limit for cmd_vel; 0 = off',
                                   unit='rad/s', low=0.0)
    goal_tolerance_m: float = param(0.05, 'distance at which the base considers the last '
                                    'waypoint reached', unit='m', gt=0.0)
    telemetry_period: float = param(1.0, 'ODOM period asked of the base (the budget may '
                                    'lengthen it)', unit='s', gt=0.0)
    command_timeout: float = param(1.0, 'deadman: the base stops after this long without a '
                                   'frame', unit='s', gt=0.0)
    keepalive_period: float = param(0.45, 'keepalive spacing while the base moves, > 0 and < '
                                    'command_timeout', unit='s', gt=0.0)
    link_timeout: float = param(3.0, 'link reported down after this long without telemetry, '
                                '> 0', unit='s', gt=0.0)
    ack_timeout: float = param(0.0, 'first acknowledgement timeout; 0 = from the time on air',
                               unit='s', low=0.0)
    max_retries: int = param(12, 'retransmissions before a command or path delivery fails',
                             low=0, high=1000)
    backoff: float = param(1.5, 'retransmission timeout growth factor', low=1.0, high=4.0)
    velocity_share: float = param(0.5, 'share of the duty-cycle budget VELOCITY frames may '
                                  'use, in (0, 1]', high=1.0)
    cmd_vel_timeout: float = param(0.5, 'a VELOCITY stays valid this long past the next send '
                                   'slot', unit='s', low=0.0)
    path_simplify_tolerance_m: float = param(0.02, 'Douglas-Peucker tolerance before sending; '
                                             '0 = off (applied to the next path)', unit='m',
                                             low=0.0, runtime=True)
    path_timeout_s: float = param(0.0, 'follow_path gives up after this long; 0 = from '
                                  'length/speed', unit='s', low=0.0)
    path_refresh_m: float = param(0.0, 'send the rest of a map-frame path again when '
                                  'map->odom moved its waypoints by more than this in odom '
                                  '(slip drift corrected by SLAM); 0 = off', unit='m', low=0.0)
    path_refresh_period_s: float = param(2.0, 'at most one such refresh per this many seconds '
                                         '(air time)', unit='s', low=0.0)
    path_refresh_horizon_m: float = param(2.0, 'path_refresh measures the drift over this much '
                                          'path ahead of the robot', unit='m', gt=0.0)
    path_refresh_smoothing_s: float = param(3.0, 'path_refresh uses the mean map->odom of this '
                                            'many seconds (SLAM jitters from scan to scan)',
                                            unit='s', low=0.0)
    follow_plan_topic: bool = param(False, 'also follow paths published on /plan')
    assume_identity_map_odom: bool = param(True, 'map-frame paths with no map->odom seen: '
                                           'assume identity')
    map_frame: str = param('map', 'map frame id')
    odom_frame: str = param('odom', 'odometry frame id')
    base_frame: str = param('base_link', 'robot body frame id')
    publish_tf: bool = param(True, 'publish odom->base_link on /tf for every telemetry frame')
    pose_covariance_diagonal: tuple = param(
        _COVARIANCE, 'x y z roll pitch yaw variances of /odom pose (1e6 = not measured)',
        low=0.0, length=6)
    twist_covariance_diagonal: tuple = param(
        _COVARIANCE, 'vx vy vz wx wy wz variances of /odom twist (1e6 = not measured)',
        low=0.0, length=6)
    wheel_every: int = param(0, 'ask the base to append wheel speeds to every n-th ODOM; '
                             '0 = never', low=0, high=255)
    status_period: float = param(1.0, '/base/status and /diagnostics period', unit='s', gt=0.0)
    poll_period: float = param(0.01, 'serial polling period (wall clock)', unit='s', gt=0.0)
    connect_deadline_s: float = param(0.0, 'exit (code 1) after the serial port could not be '
                                      'opened for this long; 0 = keep retrying (1 s, doubling '
                                      'to 8 s)', unit='s', low=0.0)

    def validate(self):
        require(self.port.strip(), 'port', 'must name a serial device or pyserial URL')
        require(self.velocity_share > 0, 'velocity_share',
                f'must be in (0, 1], got {self.velocity_share!r}')
        require(self.keepalive_period < self.command_timeout, 'keepalive_period',
                f'({self.keepalive_period}) must be shorter than command_timeout '
                f'({self.command_timeout})')
        require(any(abs(self.bw_khz * 1000.0 - b) < 1.0 for b in BANDWIDTHS_HZ), 'bw_khz',
                f'must be a LoRa bandwidth (125, 250, 500 ...), got {self.bw_khz!r}')
        for name in FRAME_PARAMETERS:
            require(getattr(self, name).strip().lstrip('/'), name, 'must not be empty')
        band = self.band()
        radio = self.radio()
        if band.max_dwell_s is not None:
            require(time_on_air(OVERHEAD + 25, radio) <= band.max_dwell_s, 'sf',
                    f'SF{self.sf} frames exceed the {band.region} '
                    f'{band.max_dwell_s * 1000:.0f} ms dwell limit')
            toa = time_on_air(self.max_packet, radio)
            require(toa <= band.max_dwell_s, 'max_packet',
                    f'{self.max_packet} bytes last {toa * 1000:.0f} ms on air, over the '
                    f'{band.max_dwell_s * 1000:.0f} ms dwell limit')

    # -- the protocol objects these parameters describe ----------------------------------------
    def radio(self):
        """Return the LoRa modulation (SX126x rules below SF7)."""
        return RadioConfig(sf=self.sf, bw_hz=self.bw_khz * 1000.0, cr=self.cr,
                           preamble=self.preamble, chip='sx126x' if self.sf < 7 else 'sx127x')

    def band(self):
        """Return the regulatory SubBand; ParameterError names region or sub_band."""
        try:
            return sub_band(self.region, self.sub_band)
        except ValueError as exc:
            name = 'region' if 'region' in str(exc) else 'sub_band'
            raise ParameterError(name, str(exc)) from None

    def duty_window(self):
        """Return the duty-cycle window [s], or None for the band's regulatory one."""
        return self.duty_window_s or None

    def geometry(self):
        return MecanumGeometry(self.wheel_radius, self.l, self.b)

    def link_config(self):
        """Return the HostLink settings."""
        return LinkConfig(
            max_packet=self.max_packet, telemetry_period_s=self.telemetry_period,
            command_timeout_s=self.command_timeout, keepalive_period_s=self.keepalive_period,
            link_timeout_s=self.link_timeout, ack_timeout_s=self.ack_timeout,
            max_retries=self.max_retries, backoff=self.backoff,
            velocity_share=self.velocity_share, velocity_hold_s=self.cmd_vel_timeout,
            max_speed_mps=self.max_speed_mps, max_wz_radps=self.max_wz_radps,
            goal_tolerance_m=self.goal_tolerance_m, wheel_every=self.wheel_every)

    def frame_id(self, name):
        """Return map_frame, odom_frame or base_frame without a leading '/'."""
        return getattr(self, name).strip().lstrip('/')

    def key(self):
        """Return the link key: key_file's bytes, or the public test key with insecure_no_key."""
        if self.insecure_no_key and not self.key_file:
            return INSECURE_TEST_KEY
        return read_key(self.key_file)


def read_key(path):
    """Return the raw key bytes in path; raise ParameterError naming key_file if unusable.

    Unusable: missing, shorter than 16 bytes, or readable by group or others (not 0600/0400;
    the message gives the chmod that fixes it).
    """
    if not path:
        raise ParameterError('key_file', 'is required (a file of >= 16 raw key bytes; '
                             'insecure_no_key:=true only for tests)')
    try:
        return read_key_file(path)
    except KeyFileError as exc:
        raise ParameterError('key_file', str(exc)) from None


NODES = {'base_driver': (BaseDriverConfig,)}
