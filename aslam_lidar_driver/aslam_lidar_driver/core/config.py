"""The driver's device configuration: parameters, sector layout and the pulse-rate check.

Everything the device would refuse (TRANS_MEASURE result codes 1-4) is rejected here first,
with the name of the parameter at fault, so a bad launch file fails at start-up instead of
in a reconnect loop. Build a checked config with ``aslam_common.params.from_values``.
"""

import dataclasses
import math

from aslam_common.params import ParameterError, param, require
from aslam_usp.angles import TICKS_PER_DEG, TICKS_PER_REV, laser_to_device_ticks
from aslam_usp.limits import (
    MAX_MEAN_PULSE_HZ,
    MAX_MEASURING_SECTORS,
    MAX_MOTOR_HZ,
    MAX_PULSE_HZ,
    MAX_SECTORS,
    MAX_SENSOR_ID,
    MAX_STEP_TICKS,
    MIN_MOTOR_HZ,
    MIN_SENSOR_ID,
    RANGE_CEILING_M,
    STEP_QUANTUM_TICKS,
)
from aslam_usp.profile import RANGE_ECHO_FORMAT, RANGE_FORMAT
from aslam_usp.services import SectorFunction


@dataclasses.dataclass(frozen=True)
class DeviceSector:
    """One device sector: function, inclusive device-angle span (ticks) and point count."""

    function: int
    start_ticks: int
    stop_ticks: int
    n_points: int


@dataclasses.dataclass(frozen=True)
class DriverConfig:
    """What the driver asks of the device and of the link; defaults fit a real robot."""

    host: str = param('192.168.1.10', 'device IP address (factory default 192.168.1.10)')
    port: int = param(49152, 'device TCP port', low=1, high=65535)
    frame_id: str = param('laser', 'frame of the published scans')
    sensor_id: int = param(1, 'sensor ID written with the global configuration',
                           low=MIN_SENSOR_ID, high=MAX_SENSOR_ID)
    motor_hz: int = param(10, 'scan frequency; pulse limits 14.4 kHz peak, 10.8 kHz mean',
                          unit='Hz', low=MIN_MOTOR_HZ, high=MAX_MOTOR_HZ)
    angle_step_deg: float = param(
        0.5, 'angle step: 0.125, 0.25, 0.375, 0.5, 0.625, 0.75 or 1.0', unit='deg',
        low=STEP_QUANTUM_TICKS / TICKS_PER_DEG, high=MAX_STEP_TICKS / TICKS_PER_DEG)
    sectors_deg: tuple = param(
        (), 'measuring sectors [min, max, ...] in the laser frame, CCW from +x; '
        '[] = full circle', unit='deg', type='floats')
    inverted: bool = param(False, 'scanner mounted upside down (mirrors the angles)')
    range_min_m: float = param(0.5, 'LaserScan range_min; closer returns become -inf (REP 117)',
                               unit='m', low=0.0)
    range_max_m: float = param(250.0, 'LaserScan range_max; farther points become +inf',
                               unit='m', high=RANGE_CEILING_M)
    echo: bool = param(False, 'request echo amplitudes and publish them as intensities')
    connect_timeout_s: float = param(2.0, 'TCP connect timeout', unit='s', gt=0.0)
    reply_timeout_s: float = param(2.0, 'timeout of each command reply, also the motor '
                                   'spin-up limit', unit='s', gt=0.0)
    stream_timeout_s: float = param(1.0, 'no profile for this long = link lost, reconnect,'
                                    '', unit='s', gt=0.0)
    reconnect_backoff_s: float = param(0.1, 'first wait before a reconnect, doubled per '
                                       'failure', unit='s', gt=0.0)
    reconnect_backoff_max_s: float = param(1.0, 'longest wait between reconnects', unit='s',
                                           gt=0.0)
    connect_deadline_s: float = param(0.0, 'exit (code 1) after this long without a link, '
                                      'from start or from a loss; 0 = keep retrying',
                                      unit='s', low=0.0)

    def validate(self):
        """Check the cross-field rules and everything the device would refuse."""
        require(str(self.host).strip(), 'host', 'must not be empty')
        require(str(self.frame_id).strip(), 'frame_id', 'must not be empty')
        require(self.reconnect_backoff_max_s >= self.reconnect_backoff_s,
                'reconnect_backoff_max_s',
                f'{self.reconnect_backoff_max_s} is below reconnect_backoff_s')
        require(0.0 <= self.range_min_m < self.range_max_m, 'range_min_m',
                f'need 0 <= range_min_m ({self.range_min_m}) < range_max_m '
                f'({self.range_max_m})')
        require(self.range_max_m <= RANGE_CEILING_M, 'range_max_m',
                f'{self.range_max_m} m exceeds the encoding ceiling {RANGE_CEILING_M:.3f} m')
        self.step_ticks  # noqa: B018 - validates angle_step_deg
        self._check_pulse_rates(self.device_sectors())

    @property
    def step_ticks(self):
        """Return the angle step in device ticks (1/16 deg), validating angle_step_deg."""
        ticks = self.angle_step_deg * TICKS_PER_DEG
        require(math.isfinite(ticks) and abs(ticks - round(ticks)) <= 1e-6, 'angle_step_deg',
                f'{self.angle_step_deg} is not a multiple of 0.125 deg')
        ticks = int(round(ticks))
        require(STEP_QUANTUM_TICKS <= ticks <= MAX_STEP_TICKS and not ticks % STEP_QUANTUM_TICKS
                and not TICKS_PER_REV % ticks, 'angle_step_deg',
                f'{self.angle_step_deg} must be a multiple of 0.125 deg up to 1.0 deg that '
                'divides 360 deg (0.125, 0.25, 0.375, 0.5, 0.625, 0.75, 1.0)')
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
            raise ParameterError('sectors_deg', f'needs {len(segments)} device sectors '
                                 f'(measuring + gaps), the device has {MAX_SECTORS}')
        return sorted(segments, key=lambda s: s.stop_ticks)

    def _measuring_spans(self, step):
        """Return measuring spans as (start, stop) device ticks, start in [0, 5760)."""
        # Default: the full circle [-180, 180 - step] deg, swept so that no ray of the scan
        # is out of time order (the seam lies between ray 0 and the last ray).
        values = [float(v) for v in self.sectors_deg] or [-180.0, 180.0 - step / TICKS_PER_DEG]
        if len(values) % 2:
            raise ParameterError('sectors_deg', 'needs pairs [min_deg, max_deg, ...] '
                                 f'in the laser frame, got {len(values)} numbers')
        if len(values) // 2 > MAX_MEASURING_SECTORS:
            raise ParameterError('sectors_deg', f'{len(values) // 2} measuring sectors, the '
                                 f'device allows {MAX_MEASURING_SECTORS}')
        spans = []
        for lo_deg, hi_deg in zip(values[0::2], values[1::2]):
            lo, hi = (_sector_ticks(v, step) for v in (lo_deg, hi_deg))
            if not lo < hi or hi - lo > TICKS_PER_REV - step:
                raise ParameterError('sectors_deg', f'[{lo_deg}, {hi_deg}] must have min < max '
                                     f'and span at most {360 - step / TICKS_PER_DEG} deg')
            # Laser angles run counter-clockwise, device angles clockwise (unless inverted).
            edge = int(laser_to_device_ticks(lo if self.inverted else hi, self.inverted))
            spans.append((edge, edge + hi - lo))
        spans.sort()
        for (_, e0), (s1, _) in zip(spans, spans[1:] + [(spans[0][0] + TICKS_PER_REV, 0)]):
            if s1 <= e0:
                raise ParameterError('sectors_deg', 'measuring sectors overlap')
        return spans

    def _check_pulse_rates(self, sectors):
        if self.max_pulse_hz > MAX_PULSE_HZ:
            raise ParameterError(
                'angle_step_deg', f'max pulse rate {self.max_pulse_hz:.0f} Hz (motor_hz '
                f'{self.motor_hz} x 360 deg / {self.angle_step_deg} deg) exceeds '
                f'{MAX_PULSE_HZ:.0f} Hz: raise angle_step_deg or lower motor_hz')
        mean = self.motor_hz * sum(s.n_points for s in sectors)
        if mean > MAX_MEAN_PULSE_HZ:
            name = 'sectors_deg' if self.sectors_deg else 'angle_step_deg'
            raise ParameterError(name, f'mean pulse rate {mean:.0f} Hz exceeds '
                                 f'{MAX_MEAN_PULSE_HZ:.0f} Hz: narrow the measuring sectors, '
                                 'raise angle_step_deg or lower motor_hz')


def _sector_ticks(value_deg, step):
    ticks = value_deg * TICKS_PER_DEG
    if not math.isfinite(ticks) or abs(ticks - round(ticks)) > 1e-6 or round(ticks) % step:
        raise ParameterError('sectors_deg', f'{value_deg} deg is not a multiple of the angle '
                             f'step {step / TICKS_PER_DEG} deg')
    return int(round(ticks))
