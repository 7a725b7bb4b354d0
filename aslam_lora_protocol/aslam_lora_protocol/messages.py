"""Link messages and their compact fixed-point payloads (docs/lora_protocol.md, section 3).

All integers are big endian. Units are in the field names: mm, cm, mm/s, mrad/s, 1e-4 rad
(``yaw_e4``), 0.01 rad/s (``wheel_crads``), ms. Each class has ``TYPE``, ``encode()`` -> payload
bytes and ``decode(payload)``; ``decode_message(type, payload)`` dispatches.
"""

from dataclasses import dataclass, field
import math
import struct

PROTOCOL_VERSION = 1

# Base -> host types have bit 7 set (frames.DIR_BASE_TO_HOST).
HELLO, PATH, CANCEL, STOP, VELOCITY, KEEPALIVE = 0x01, 0x02, 0x03, 0x04, 0x05, 0x06
HELLO_ACK, PATH_ACK, ACK, ODOM, PROGRESS = 0x81, 0x82, 0x83, 0x84, 0x85
TYPE_NAMES = {HELLO: 'HELLO', PATH: 'PATH', CANCEL: 'CANCEL', STOP: 'STOP',
              VELOCITY: 'VELOCITY', KEEPALIVE: 'KEEPALIVE', HELLO_ACK: 'HELLO_ACK',
              PATH_ACK: 'PATH_ACK', ACK: 'ACK', ODOM: 'ODOM', PROGRESS: 'PROGRESS'}
SESSIONLESS = (HELLO, HELLO_ACK)    # authenticated with the long-term key, counter 0

# Path states (same values as aslam_msgs/BaseStatus PATH_*).
PATH_NONE, PATH_SENDING, PATH_FOLLOWING, PATH_DONE = 0, 1, 2, 3
PATH_BLOCKED, PATH_CANCELLED, PATH_FAILED = 4, 5, 6
PATH_STATE_NAMES = ('none', 'sending', 'following', 'done', 'blocked', 'cancelled', 'failed')

# PROGRESS / ACK reasons.
REASON_NONE, REASON_LINK_LOST, REASON_COLLISION, REASON_STALL = 0, 1, 2, 3
REASON_REJECTED, REASON_PREEMPTED, REASON_CANCELLED, REASON_STOPPED = 4, 5, 6, 7

# ODOM status bits (low byte of BaseStatus.base_flags).
STATUS_MOVING, STATUS_DEADMAN, STATUS_BLOCKED, STATUS_LOW_BATTERY = 0x01, 0x02, 0x04, 0x08
STATUS_ESTOP, STATUS_VELOCITY_MODE, STATUS_WHEELS, STATUS_BUDGET = 0x10, 0x20, 0x40, 0x80

# PATH flags. A chunk without ACK_REQUEST announces more chunks: the base stays silent and
# acknowledges after BURST_GAP_S without another chunk (in case the flagged one was lost).
PATH_FLAG_ACK_REQUEST = 0x01
PATH_FLAG_LOSSY = 0x02          # the host sees losses: the base sends its PATH_ACK twice
BURST_GAP_S = 0.15

NONCE_LEN = 8
PATH_HEADER_LEN = 8
WAYPOINT_LEN = 4
WAYPOINT_LIMIT_M = 327.67


def _i24(value):
    value = int(value)
    if not -0x800000 <= value <= 0x7FFFFF:
        raise ValueError('value out of int24 range')
    return (value & 0xFFFFFF).to_bytes(3, 'big')


def _from_i24(data):
    value = int.from_bytes(data, 'big')
    return value - 0x1000000 if value & 0x800000 else value


def _clamp_i16(value):
    return max(-32768, min(32767, int(round(value))))


@dataclass(frozen=True)
class Hello:
    """Host -> base: start a session; requested timing and limits."""

    TYPE = HELLO
    _FMT = struct.Struct('>B8sHHHHHB')
    host_nonce: bytes
    telemetry_period_ms: int = 1000
    command_timeout_ms: int = 1000
    max_speed_mm_s: int = 500
    max_wz_mrad_s: int = 1000
    goal_tolerance_mm: int = 50
    wheel_every: int = 0            # append wheel speeds to every n-th ODOM (0 = never)
    version: int = PROTOCOL_VERSION

    def encode(self):
        return self._FMT.pack(self.version, self.host_nonce, self.telemetry_period_ms,
                              self.command_timeout_ms, self.max_speed_mm_s, self.max_wz_mrad_s,
                              self.goal_tolerance_mm, self.wheel_every)

    @classmethod
    def decode(cls, p):
        v, nonce, tp, ct, ms, mw, gt, we = cls._FMT.unpack(p)
        return cls(nonce, tp, ct, ms, mw, gt, we, v)


@dataclass(frozen=True)
class HelloAck:
    """Base -> host: session accepted; the timing and limits the base will actually use."""

    TYPE = HELLO_ACK
    _FMT = struct.Struct('>B8s8sHHHHHB')
    host_nonce: bytes
    base_nonce: bytes
    telemetry_period_ms: int
    command_timeout_ms: int
    max_speed_mm_s: int
    max_wz_mrad_s: int
    max_waypoints: int
    firmware_version: int = 1
    version: int = PROTOCOL_VERSION

    def encode(self):
        return self._FMT.pack(self.version, self.host_nonce, self.base_nonce,
                              self.telemetry_period_ms, self.command_timeout_ms,
                              self.max_speed_mm_s, self.max_wz_mrad_s, self.max_waypoints,
                              self.firmware_version)

    @classmethod
    def decode(cls, p):
        v, hn, bn, tp, ct, ms, mw, mx, fw = cls._FMT.unpack(p)
        return cls(hn, bn, tp, ct, ms, mw, mx, fw, v)


@dataclass(frozen=True)
class PathChunk:
    """Host -> base: waypoints [first_index, first_index + n) of path path_id, odom frame, cm."""

    TYPE = PATH
    _FMT = struct.Struct('>HHBBBB')
    path_id: int
    total_waypoints: int
    chunk_index: int
    chunk_count: int
    speed_cm_s: int
    flags: int
    waypoints_cm: tuple = field(default=())     # ((x_cm, y_cm), ...)

    def encode(self):
        head = self._FMT.pack(self.path_id, self.total_waypoints, self.chunk_index,
                              self.chunk_count, self.speed_cm_s, self.flags)
        return head + b''.join(struct.pack('>hh', x, y) for x, y in self.waypoints_cm)

    @classmethod
    def decode(cls, p):
        if len(p) < PATH_HEADER_LEN or (len(p) - PATH_HEADER_LEN) % WAYPOINT_LEN:
            raise ValueError('bad PATH length')
        pid, total, idx, count, speed, flags = cls._FMT.unpack_from(p)
        wps = tuple(struct.iter_unpack('>hh', p[PATH_HEADER_LEN:]))
        if count == 0 or idx >= count or not wps:
            raise ValueError('bad PATH chunk index')
        return cls(pid, total, idx, count, speed, flags, wps)

    def without_flags(self):
        return PathChunk(self.path_id, self.total_waypoints, self.chunk_index, self.chunk_count,
                         self.speed_cm_s, 0, self.waypoints_cm)


@dataclass(frozen=True)
class PathAck:
    """Base -> host: which chunks of path_id arrived (bit i of the bitmap = chunk i)."""

    TYPE = PATH_ACK
    path_id: int
    chunk_count: int
    received: frozenset
    status: int = 0                 # 0 receiving, 1 complete, 2 rejected

    RECEIVING, COMPLETE, REJECTED = 0, 1, 2

    def encode(self):
        bitmap = sum(1 << i for i in self.received)
        nbytes = (self.chunk_count + 7) // 8
        return (struct.pack('>HBB', self.path_id, self.chunk_count, self.status)
                + bitmap.to_bytes(nbytes, 'little'))

    @classmethod
    def decode(cls, p):
        pid, count, status = struct.unpack_from('>HBB', p)
        if len(p) != 4 + (count + 7) // 8:
            raise ValueError('bad PATH_ACK length')
        bitmap = int.from_bytes(p[4:], 'little')
        return cls(pid, count, frozenset(i for i in range(count) if bitmap >> i & 1), status)


@dataclass(frozen=True)
class Cancel:
    """Host -> base: abandon path_id (0xFFFF = whatever is running) and stop."""

    TYPE = CANCEL
    command_id: int
    path_id: int

    def encode(self):
        return struct.pack('>HH', self.command_id, self.path_id)

    @classmethod
    def decode(cls, p):
        return cls(*struct.unpack('>HH', p))


@dataclass(frozen=True)
class Stop:
    """Host -> base: stop now and drop any path or velocity command."""

    TYPE = STOP
    command_id: int

    def encode(self):
        return struct.pack('>H', self.command_id)

    @classmethod
    def decode(cls, p):
        return cls(*struct.unpack('>H', p))


@dataclass(frozen=True)
class Velocity:
    """Host -> base: body twist for duration_ms (then stop); not acknowledged."""

    TYPE = VELOCITY
    vx_mm_s: int
    vy_mm_s: int
    wz_mrad_s: int
    duration_ms: int

    def encode(self):
        return struct.pack('>hhhH', self.vx_mm_s, self.vy_mm_s, self.wz_mrad_s, self.duration_ms)

    @classmethod
    def decode(cls, p):
        return cls(*struct.unpack('>hhhH', p))


@dataclass(frozen=True)
class Keepalive:
    """Host -> base: empty frame that feeds the deadman while the base moves."""

    TYPE = KEEPALIVE

    def encode(self):
        return b''

    @classmethod
    def decode(cls, p):
        if p:
            raise ValueError('KEEPALIVE has no payload')
        return cls()


@dataclass(frozen=True)
class Ack:
    """Base -> host: command acked_type with command_id was executed (result = reason code)."""

    TYPE = ACK
    acked_type: int
    command_id: int
    result: int = 0

    def encode(self):
        return struct.pack('>BHB', self.acked_type, self.command_id, self.result)

    @classmethod
    def decode(cls, p):
        return cls(*struct.unpack('>BHB', p))


@dataclass(frozen=True)
class Odom:
    """Base -> host telemetry: wheel-odometry pose and twist at base time t_ms, status, path."""

    TYPE = ODOM
    t_ms: int
    x_mm: int
    y_mm: int
    yaw_e4: int
    vx_mm_s: int
    vy_mm_s: int
    wz_mrad_s: int
    status: int
    path_state: int
    path_id: int
    waypoint_index: int
    battery_dv: int = 0             # 0.1 V, 0 = unknown
    wheel_crads: tuple | None = None    # 4 x int16, 0.01 rad/s, FL FR RR RL
    path_reason: int = REASON_NONE  # why the path ended (high nibble of the path byte)

    _HEAD = struct.Struct('>I')
    _TAIL = struct.Struct('>hhhhBBHHB')

    def encode(self):
        status = (self.status & ~STATUS_WHEELS) | (STATUS_WHEELS if self.wheel_crads else 0)
        data = (self._HEAD.pack(self.t_ms & 0xFFFFFFFF) + _i24(self.x_mm) + _i24(self.y_mm)
                + self._TAIL.pack(self.yaw_e4, self.vx_mm_s, self.vy_mm_s, self.wz_mrad_s,
                                  status, (self.path_state & 0x0F) | (self.path_reason << 4),
                                  self.path_id, self.waypoint_index, self.battery_dv))
        if self.wheel_crads is not None:
            data += struct.pack('>4h', *self.wheel_crads)
        return data

    @classmethod
    def decode(cls, p):
        base_len = 4 + 6 + cls._TAIL.size
        if len(p) not in (base_len, base_len + 8):
            raise ValueError('bad ODOM length')
        (t,) = cls._HEAD.unpack_from(p)
        x, y = _from_i24(p[4:7]), _from_i24(p[7:10])
        yaw, vx, vy, wz, st, ps, pid, wi, bat = cls._TAIL.unpack_from(p, 10)
        wheels = None
        if st & STATUS_WHEELS:
            if len(p) != base_len + 8:
                raise ValueError('ODOM wheel flag without wheel speeds')
            wheels = struct.unpack_from('>4h', p, base_len)
        elif len(p) != base_len:
            raise ValueError('ODOM wheel speeds without flag')
        return cls(t, x, y, yaw, vx, vy, wz, st, ps & 0x0F, pid, wi, bat, wheels, ps >> 4)

    @classmethod
    def from_state(cls, t_s, pose, twist, status, path_state, path_id, waypoint_index,
                   battery_v=None, wheel_radps=None, path_reason=REASON_NONE):
        """Quantise SI values (s, m, rad, m/s, rad/s) into an ODOM message."""
        x, y, yaw = pose
        vx, vy, wz = twist
        yaw = (yaw + math.pi) % (2 * math.pi) - math.pi
        bat = 0 if battery_v is None else max(1, min(255, int(round(battery_v * 10))))
        wheels = None if wheel_radps is None else tuple(_clamp_i16(w * 100) for w in wheel_radps)
        return cls(int(round(t_s * 1000)) & 0xFFFFFFFF, int(round(x * 1000)),
                   int(round(y * 1000)), _clamp_i16(yaw * 1e4), _clamp_i16(vx * 1000),
                   _clamp_i16(vy * 1000), _clamp_i16(wz * 1000), status, path_state,
                   path_id, waypoint_index, bat, wheels, path_reason & 0x0F)

    @property
    def pose(self):
        return self.x_mm / 1000.0, self.y_mm / 1000.0, self.yaw_e4 / 1e4

    @property
    def twist(self):
        return self.vx_mm_s / 1000.0, self.vy_mm_s / 1000.0, self.wz_mrad_s / 1000.0

    @property
    def battery_v(self):
        return self.battery_dv / 10.0 if self.battery_dv else None


@dataclass(frozen=True)
class Progress:
    """Base -> host: the path changed state or reached a waypoint."""

    TYPE = PROGRESS
    path_id: int
    path_state: int
    waypoint_index: int
    waypoint_count: int
    reason: int = REASON_NONE

    def encode(self):
        return struct.pack('>HBHHB', self.path_id, self.path_state, self.waypoint_index,
                           self.waypoint_count, self.reason)

    @classmethod
    def decode(cls, p):
        return cls(*struct.unpack('>HBHHB', p))


MESSAGE_CLASSES = {cls.TYPE: cls for cls in (Hello, HelloAck, PathChunk, PathAck, Cancel, Stop,
                                             Velocity, Keepalive, Ack, Odom, Progress)}


def decode_message(msg_type, payload):
    """Decode a payload by its frame type; raise ValueError on unknown types or bad lengths."""
    cls = MESSAGE_CLASSES.get(msg_type)
    if cls is None:
        raise ValueError(f'unknown message type 0x{msg_type:02x}')
    try:
        return cls.decode(bytes(payload))
    except struct.error as exc:
        raise ValueError(f'bad {TYPE_NAMES[msg_type]} payload: {exc}') from None
