"""Validated driver configuration: parameters, sector layout and the pulse-rate check.

Everything the device would refuse (TRANS_MEASURE result codes 1-4) is rejected here first,
with the name of the parameter at fault, so a bad launch file fails at start-up instead of
in a reconnect loop.
"""

import dataclasses
import math

from aslam_usp.angles import TICKS_PER_DEG, TICKS_PER_REV, laser_to_device_ticks
from aslam_usp.limits import (
    MAX_MEAN_PULSE_HZ,
    MAX_MEASURING_SECTORS,
    MAX_MOTOR_HZ,
    MAX_PULSE_HZ,
    MAX_SECTORS,
    MAX_STEP_TICKS,
    MIN_MOTOR_HZ,
    RANGE_CEILING_M,
    STEP_QUANTUM_TICKS,
)
from aslam_usp.profile import RANGE_ECHO_FORMAT, RANGE_FORMAT
from aslam_usp.services import SectorFunction


class ConfigError(ValueError):
    """A parameter value the driver or the device cannot use; names the parameter."""

    def __init__(self, parameter, message):
        super().__init__(f'parameter {parameter!r}: {message}')
        self.parameter = parameter


@dataclasses.dataclass(frozen=True)
class DeviceSector:
    """One device sector: function, inclusive device-angle span (ticks) and point count."""

    function: int
    start_ticks: int
    stop_ticks: int
    n_points: int


@dataclasses.dataclass(frozen=True)
class DriverConfig:
    """Typed driver settings with the defaults of a real robot (see config/ld_oem_driver.yaml)."""

    host: str = '192.168.1.10'
    port: int = 49152
    frame_id: str = 'laser'
    sensor_id: int = 1
    motor_hz: int = 10
    angle_step_deg: float = 0.5
    sectors_deg: tuple = ()
    inverted: bool = False
    range_min_m: float = 0.5
    range_max_m: float = 250.0
    echo: bool = False
    connect_timeout_s: float = 2.0
    reply_timeout_s: float = 2.0
    stream_timeout_s: float = 1.0
    reconnect_backoff_s: float = 0.1
    reconnect_backoff_max_s: float = 1.0

    def __post_init__(self):
        _check_int(self, 'port', 1, 65535)
        _check_int(self, 'sensor_id', 1, 254)
        _check_int(self, 'motor_hz', MIN_MOTOR_HZ, MAX_MOTOR_HZ)
        if not str(self.host).strip():
            raise ConfigError('host', 'must not be empty')
        if not str(self.frame_id).strip():
            raise ConfigError('frame_id', 'must not be empty')
        for name in ('connect_timeout_s', 'reply_timeout_s', 'stream_timeout_s',
                     'reconnect_backoff_s', 'reconnect_backoff_max_s'):
            value = getattr(self, name)
            if not math.isfinite(value) or value <= 0:
                raise ConfigError(name, f'{value} must be a positive number of seconds')
        if self.reconnect_backoff_max_s < self.reconnect_backoff_s:
            raise ConfigError('reconnect_backoff_max_s',
                              f'{self.reconnect_backoff_max_s} is below reconnect_backoff_s')
        if not (0.0 <= self.range_min_m < self.range_max_m):
            raise ConfigError('range_min_m', f'need 0 <= range_min_m ({self.range_min_m}) '
                              f'< range_max_m ({self.range_max_m})')
        if not self.range_max_m <= RANGE_CEILING_M:
            raise ConfigError('range_max_m', f'{self.range_max_m} m exceeds the encoding '
                              f'ceiling {RANGE_CEILING_M:.3f} m')
        self.step_ticks  # noqa: B018 - validates angle_step_deg
        self._check_pulse_rates(self.device_sectors())

    @property
    def step_ticks(self):
        """Return the angle step in device ticks (1/16 deg), validating angle_step_deg."""
        ticks = self.angle_step_deg * TICKS_PER_DEG
        if not math.isfinite(ticks) or abs(ticks - round(ticks)) > 1e-6:
            raise ConfigError('angle_step_deg', f'{self.angle_step_deg} is not a multiple '
                              'of 0.125 deg')
        ticks = int(round(ticks))
        if (ticks < STEP_QUANTUM_TICKS or ticks > MAX_STEP_TICKS or ticks % STEP_QUANTUM_TICKS
                or TICKS_PER_REV % ticks):
            raise ConfigError('angle_step_deg', f'{self.angle_step_deg} must be a multiple of '
                              '0.125 deg up to 1.0 deg that divides 360 deg '
                              '(0.125, 0.25, 0.375, 0.5, 0.625, 0.75, 1.0)')
        return ticks

    @property
    def profile_format(self):
        """Return the PROFILEFORMAT the driver requests (range, or range + echo)."""
        return RANGE_ECHO_FORMAT if self.echo else RANGE_FORMAT

    @property
    def mean_pulse_hz(self):
        """Return the mean pulse rate: motor speed times measured points per revolution."""
        return self.motor_hz * sum(s.n_points for s in self.device_sectors())

    @property
    def max_pulse_hz(self):
        """Return the peak pulse rate while the beam is inside a measuring sector."""
        return self.motor_hz * TICKS_PER_REV / self.step_ticks

    def device_sectors(self):
        """Return the full device sector list (measuring + filler), ordered by stop angle."""
        step = self.step_ticks
        spans = self._measuring_spans(step)
        segments = []
        for i, (start, stop) in enumerate(spans):
            n = (stop - start) // step + 1
            segments.append(DeviceSector(SectorFunction.NORMAL_MEASUREMENT, start % TICKS_PER_REV,
                                         stop % TICKS_PER_REV, n))
            next_start = spans[i + 1][0] if i + 1 < len(spans) else spans[0][0] + TICKS_PER_REV
            if next_start - stop > step:
                segments.append(DeviceSector(SectorFunction.NO_MEASUREMENT,
                                             (stop + step) % TICKS_PER_REV,
                                             (next_start - step) % TICKS_PER_REV, 0))
        if len(segments) > MAX_SECTORS:
            raise ConfigError('sectors_deg', f'needs {len(segments)} device sectors '
                              f'(measuring + gaps), the device has {MAX_SECTORS}')
        return sorted(segments, key=lambda s: s.stop_ticks)

    def _measuring_spans(self, step):
        """Return measuring spans as (start, stop) device ticks, start in [0, 5760)."""
        # Default: the full circle [-180, 180 - step] deg, swept so that no ray of the scan
        # is out of time order (the seam lies between ray 0 and the last ray).
        values = [float(v) for v in self.sectors_deg] or [-180.0, 180.0 - step / TICKS_PER_DEG]
        if len(values) % 2:
            raise ConfigError('sectors_deg', 'needs pairs [min_deg, max_deg, ...] '
                              f'in the laser frame, got {len(values)} numbers')
        if len(values) // 2 > MAX_MEASURING_SECTORS:
            raise ConfigError('sectors_deg', f'{len(values) // 2} measuring sectors, the '
                              f'device allows {MAX_MEASURING_SECTORS}')
        spans = []
        for lo_deg, hi_deg in zip(values[0::2], values[1::2]):
            lo, hi = (_sector_ticks(v, step) for v in (lo_deg, hi_deg))
            if not lo < hi or hi - lo > TICKS_PER_REV - step:
                raise ConfigError('sectors_deg', f'[{lo_deg}, {hi_deg}] must have min < max '
                                  f'and span at most {360 - step / TICKS_PER_DEG} deg')
            # Laser angles run counter-clockwise, device angles clockwise (unless inverted).
            edge = int(laser_to_device_ticks(lo if self.inverted else hi, self.inverted))
            spans.append((edge, edge + hi - lo))
        spans.sort()
        for (_, e0), (s1, _) in zip(spans, spans[1:] + [(spans[0][0] + TICKS_PER_REV, 0)]):
            if s1 <= e0:
                raise ConfigError('sectors_deg', 'measuring sectors overlap')
        return spans

    def _check_pulse_rates(self, sectors):
        if self.max_pulse_hz > MAX_PULSE_HZ:
            raise ConfigError('angle_step_deg', f'max pulse rate {self.max_pulse_hz:.0f} Hz '
                              f'(motor_hz {self.motor_hz} x 360 deg / {self.angle_step_deg} deg)'
                              f' exceeds {MAX_PULSE_HZ:.0f} Hz: raise angle_step_deg or lower '
                              'motor_hz')
        mean = self.motor_hz * sum(s.n_points for s in sectors)
        if mean > MAX_MEAN_PULSE_HZ:
            name = 'sectors_deg' if self.sectors_deg else 'angle_step_deg'
            raise ConfigError(name, f'mean pulse rate {mean:.0f} Hz exceeds '
                              f'{MAX_MEAN_PULSE_HZ:.0f} Hz: narrow the measuring sectors, '
                              'raise angle_step_deg or lower motor_hz')


def _check_int(config, name, lo, hi):
    value = getattr(config, name)
    if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
        raise ConfigError(name, f'{value!r} must be an integer in [{lo}, {hi}]')


def _sector_ticks(value_deg, step):
    ticks = value_deg * TICKS_PER_DEG
    if not math.isfinite(ticks) or abs(ticks - round(ticks)) > 1e-6 or round(ticks) % step:
        raise ConfigError('sectors_deg', f'{value_deg} deg is not a multiple of the angle '
                          f'step {step / TICKS_PER_DEG} deg')
    return int(round(ticks))
