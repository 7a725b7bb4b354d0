"""base_driver parameters: one table (name, default, meaning) and validation into typed settings.

No rclpy here: the node declares every row of ``PARAMETERS`` and hands the values to
``settings_from_values``, which raises ``ValueError`` naming the first bad parameter.
"""

from dataclasses import dataclass
import math
import os

from aslam_lora_protocol.airtime import BANDWIDTHS_HZ, RadioConfig, time_on_air
from aslam_lora_protocol.duty_cycle import SubBand, sub_band
from aslam_lora_protocol.frames import OVERHEAD
from aslam_lora_protocol.kinematics import MecanumGeometry
from aslam_lora_protocol.link_state import LinkConfig

INSECURE_TEST_KEY = b'aslam-insecure-test-key-000000000'

PARAMETERS = (
    ('port', '/dev/ttyUSB0', 'serial device of the LoRa module, or a pyserial URL '
                             '(socket://host:port, rfc2217://...)'),
    ('baud', 9600, 'UART baud rate of the module (E32/E22 default 9600)'),
    ('sf', 7, 'LoRa spreading factor 5..12 (must match the base)'),
    ('bw_khz', 125.0, 'LoRa bandwidth [kHz]: 125, 250 or 500 (must match the base)'),
    ('cr', 1, 'LoRa coding rate index 1..4 = 4/5..4/8'),
    ('preamble', 8, 'LoRa preamble length [symbols]'),
    ('region', 'EU868', 'regulatory region: EU868 or US915'),
    ('sub_band', 'g3', 'EU868: k, g, g1, g2, g3 (10 %), g4; US915: hopping, single_channel'),
    ('duty_window_s', 0.0, 'duty-cycle window [s]; 0 = the regulatory one (3600 s EU868)'),
    ('max_packet', 58, 'largest air packet [bytes]: 58 for E32-class, up to 240 for E22'),
    ('key_file', '', 'file with the raw link key (>= 16 bytes; shared with the base)'),
    ('insecure_no_key', False, 'tests only: run with a fixed, public key'),
    ('wheel_radius', 0.05, 'wheel radius r [m] (paper eq. 1-2)'),
    ('l', 0.2, 'half wheelbase l [m]: centre to axle along x'),
    ('b', 0.2, 'half track b [m]: centre to wheel along y'),
    ('max_speed_mps', 0.4, 'path speed when a goal does not ask for one, and its cap [m/s]'),
    ('max_vx_mps', 0.5, 'manual (cmd_vel) limit along x [m/s]'),
    ('max_vy_mps', 0.5, 'manual (cmd_vel) limit along y [m/s]'),
    ('max_wz_radps', 1.0, 'yaw rate limit [rad/s]'),
    ('max_wheel_radps', 0.0, 'wheel speed limit for cmd_vel [rad/s]; 0 = off'),
    ('goal_tolerance_m', 0.05, 'distance at which the base considers the last waypoint reached'),
    ('telemetry_period', 1.0, 'ODOM period asked of the base [s] (the budget may lengthen it)'),
    ('command_timeout', 1.0, 'deadman: the base stops after this long without a frame [s]'),
    ('keepalive_period', 0.45, 'keepalive spacing while the base moves [s] (< command_timeout)'),
    ('link_timeout', 3.0, 'link reported down after this long without telemetry [s]'),
    ('ack_timeout', 0.0, 'first acknowledgement timeout [s]; 0 = from the time on air'),
    ('max_retries', 12, 'retransmissions before a command or path delivery fails'),
    ('backoff', 1.5, 'retransmission timeout growth factor'),
    ('velocity_share', 0.5, 'share of the duty-cycle budget VELOCITY frames may use'),
    ('cmd_vel_timeout', 0.5, 'a VELOCITY stays valid this long past the next send slot [s]'),
    ('path_simplify_tolerance_m', 0.02, 'Douglas-Peucker tolerance before sending [m]; 0 = off'),
    ('path_timeout_s', 0.0, 'follow_path gives up after this long [s]; 0 = from length/speed'),
    ('path_refresh_m', 0.0, 'send the rest of a map-frame path again when map->odom moved its '
     'waypoints by more than this in odom [m] (slip drift corrected by SLAM); 0 = off'),
    ('path_refresh_period_s', 2.0, 'at most one such refresh per this many seconds (air time)'),
    ('path_refresh_horizon_m', 2.0, 'path_refresh measures the drift over this much path ahead '
     'of the robot [m]'),
    ('path_refresh_smoothing_s', 3.0, 'path_refresh uses the mean map->odom of this many '
     'seconds (SLAM jitters from scan to scan) [s]'),
    ('follow_plan_topic', False, 'also follow paths published on /plan'),
    ('assume_identity_map_odom', True, 'map-frame paths with no map->odom seen: assume identity'),
    ('map_frame', 'map', 'map frame id'),
    ('odom_frame', 'odom', 'odometry frame id'),
    ('base_frame', 'base_link', 'robot body frame id'),
    ('publish_tf', True, 'publish odom->base_link on /tf for every telemetry frame'),
    ('pose_covariance_diagonal', [0.001, 0.001, 1e6, 1e6, 1e6, 0.01],
     'x y z roll pitch yaw variances of /odom pose (1e6 = not measured)'),
    ('twist_covariance_diagonal', [0.001, 0.001, 1e6, 1e6, 1e6, 0.01],
     'vx vy vz wx wy wz variances of /odom twist (1e6 = not measured)'),
    ('wheel_every', 0, 'ask the base to append wheel speeds to every n-th ODOM; 0 = never'),
    ('status_period', 1.0, '/base/status and /diagnostics period [s]'),
    ('poll_period', 0.01, 'serial polling period [s, wall clock]'),
)


@dataclass(frozen=True)
class DriverSettings:
    """Validated base_driver configuration."""

    port: str
    baud: int
    radio: RadioConfig
    band: SubBand
    duty_window_s: float | None
    key: bytes
    insecure: bool
    geometry: MecanumGeometry
    link: LinkConfig
    max_vx_mps: float
    max_vy_mps: float
    max_wheel_radps: float | None
    path_simplify_tolerance_m: float
    path_timeout_s: float
    path_refresh_m: float
    path_refresh_period_s: float
    path_refresh_horizon_m: float
    path_refresh_smoothing_s: float
    follow_plan_topic: bool
    assume_identity_map_odom: bool
    map_frame: str
    odom_frame: str
    base_frame: str
    publish_tf: bool
    pose_covariance_diagonal: tuple
    twist_covariance_diagonal: tuple
    status_period_s: float
    poll_period_s: float


def _positive(values, name):
    v = float(values[name])
    if not (v > 0 and math.isfinite(v)):
        raise ValueError(f"parameter '{name}' must be > 0, got {values[name]!r}")
    return v


def _non_negative(values, name):
    v = float(values[name])
    if not (v >= 0 and math.isfinite(v)):
        raise ValueError(f"parameter '{name}' must be >= 0, got {values[name]!r}")
    return v


def _int_in(values, name, lo, hi):
    v = values[name]
    if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
        raise ValueError(f"parameter '{name}' must be an integer in [{lo}, {hi}], got {v!r}")
    return v


def read_key(path):
    """Return the raw key bytes in path; raise ValueError naming key_file if unusable."""
    if not path:
        raise ValueError("parameter 'key_file' is required (a file of >= 16 raw key bytes; "
                         'insecure_no_key:=true only for tests)')
    try:
        with open(os.path.expanduser(path), 'rb') as f:
            key = f.read(4096)
    except OSError as exc:
        raise ValueError(f"parameter 'key_file': cannot read {path!r} ({exc.strerror})") from None
    if len(key) < 16:
        raise ValueError(f"parameter 'key_file': {path!r} holds {len(key)} bytes, need >= 16")
    return key


def settings_from_values(values):
    """Validate the parameter values (dict name -> value) into DriverSettings."""
    port = str(values['port']).strip()
    if not port:
        raise ValueError("parameter 'port' must name a serial device or pyserial URL")
    baud = _int_in(values, 'baud', 300, 4_000_000)
    bw_hz = float(values['bw_khz']) * 1000.0
    if not any(abs(bw_hz - b) < 1.0 for b in BANDWIDTHS_HZ):
        raise ValueError(f"parameter 'bw_khz' must be a LoRa bandwidth (125, 250, 500 ...), "
                         f"got {values['bw_khz']!r}")
    sf = _int_in(values, 'sf', 5, 12)
    radio = RadioConfig(sf=sf, bw_hz=bw_hz, cr=_int_in(values, 'cr', 1, 4),
                        preamble=_int_in(values, 'preamble', 6, 65535),
                        chip='sx126x' if sf < 7 else 'sx127x')
    try:
        band = sub_band(values['region'], values['sub_band'])
    except ValueError as exc:
        name = 'region' if 'region' in str(exc) else 'sub_band'
        raise ValueError(f"parameter '{name}': {exc}") from None
    window = _non_negative(values, 'duty_window_s') or None
    max_packet = _int_in(values, 'max_packet', 40, 255)
    toa = time_on_air(max_packet, radio)
    if band.max_dwell_s is not None and time_on_air(OVERHEAD + 25, radio) > band.max_dwell_s:
        raise ValueError(f"parameter 'sf': SF{sf} frames exceed the {band.region} "
                         f'{band.max_dwell_s * 1000:.0f} ms dwell limit')
    if band.max_dwell_s is not None and toa > band.max_dwell_s:
        raise ValueError(f"parameter 'max_packet': {max_packet} bytes last {toa * 1000:.0f} ms "
                         f'on air, over the {band.max_dwell_s * 1000:.0f} ms dwell limit')
    insecure = bool(values['insecure_no_key'])
    key = INSECURE_TEST_KEY if insecure and not values['key_file'] else read_key(
        values['key_file'])
    try:
        geometry = MecanumGeometry(_positive(values, 'wheel_radius'), _positive(values, 'l'),
                                   _positive(values, 'b'))
    except ValueError as exc:
        raise ValueError(f'parameter {exc}') from None
    command_timeout = _positive(values, 'command_timeout')
    keepalive = _positive(values, 'keepalive_period')
    if keepalive >= command_timeout:
        raise ValueError(f"parameter 'keepalive_period' ({keepalive}) must be shorter than "
                         f'command_timeout ({command_timeout})')
    backoff = float(values['backoff'])
    if not 1.0 <= backoff <= 4.0:
        raise ValueError(f"parameter 'backoff' must be in [1, 4], got {values['backoff']!r}")
    share = float(values['velocity_share'])
    if not 0.0 < share <= 1.0:
        raise ValueError(f"parameter 'velocity_share' must be in (0, 1], got {share!r}")
    link = LinkConfig(
        max_packet=max_packet, telemetry_period_s=_positive(values, 'telemetry_period'),
        command_timeout_s=command_timeout, keepalive_period_s=keepalive,
        link_timeout_s=_positive(values, 'link_timeout'),
        ack_timeout_s=_non_negative(values, 'ack_timeout'),
        max_retries=_int_in(values, 'max_retries', 0, 1000), backoff=backoff,
        velocity_share=share, velocity_hold_s=_non_negative(values, 'cmd_vel_timeout'),
        max_speed_mps=_positive(values, 'max_speed_mps'),
        max_wz_radps=_positive(values, 'max_wz_radps'),
        goal_tolerance_m=_positive(values, 'goal_tolerance_m'),
        wheel_every=_int_in(values, 'wheel_every', 0, 255))
    covs = []
    for name in ('pose_covariance_diagonal', 'twist_covariance_diagonal'):
        diag = [float(v) for v in values[name]]
        if len(diag) != 6 or any(not (v >= 0 and math.isfinite(v)) for v in diag):
            raise ValueError(f"parameter '{name}' must be 6 finite values >= 0")
        covs.append(tuple(diag))
    frames = {}
    for name in ('map_frame', 'odom_frame', 'base_frame'):
        frames[name] = str(values[name]).strip().lstrip('/')
        if not frames[name]:
            raise ValueError(f"parameter '{name}' must not be empty")
    wheel = _non_negative(values, 'max_wheel_radps')
    return DriverSettings(
        port=port, baud=baud, radio=radio, band=band, duty_window_s=window, key=key,
        insecure=insecure, geometry=geometry, link=link,
        max_vx_mps=_positive(values, 'max_vx_mps'), max_vy_mps=_positive(values, 'max_vy_mps'),
        max_wheel_radps=wheel or None,
        path_simplify_tolerance_m=_non_negative(values, 'path_simplify_tolerance_m'),
        path_timeout_s=_non_negative(values, 'path_timeout_s'),
        path_refresh_m=_non_negative(values, 'path_refresh_m'),
        path_refresh_period_s=_non_negative(values, 'path_refresh_period_s'),
        path_refresh_horizon_m=_positive(values, 'path_refresh_horizon_m'),
        path_refresh_smoothing_s=_non_negative(values, 'path_refresh_smoothing_s'),
        follow_plan_topic=bool(values['follow_plan_topic']),
        assume_identity_map_odom=bool(values['assume_identity_map_odom']),
        publish_tf=bool(values['publish_tf']),
        pose_covariance_diagonal=covs[0], twist_covariance_diagonal=covs[1],
        status_period_s=_positive(values, 'status_period'),
        poll_period_s=_positive(values, 'poll_period'), **frames)
