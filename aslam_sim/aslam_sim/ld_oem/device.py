"""The LD-OEM 1000 device model behind the emulator: modes, configuration, profiles.

Pure state machine, no sockets or threads: `handle(payload, now_s)` answers one request the
way the device does (reply code | 0x80, mode rules IDLE <-> ROTATE <-> MEASURE, TRANS_MEASURE
result codes), and `build_profile(rev_start_s, ranges_fn)` produces the profile of one
revolution. Unknown or malformed requests get no reply (no NAK format is known), like the
device as far as public drivers tell. Commands not allowed in the current mode leave the mode
unchanged and say so in the reply's status block.
"""

import dataclasses
import math

import numpy as np

from aslam_usp import services as svc
from aslam_usp.angles import TICKS_PER_REV, device_to_laser_rad
from aslam_usp.codec import UspError
from aslam_usp.limits import MAX_MEAN_PULSE_HZ, MAX_PULSE_HZ
from aslam_usp.profile import KNOWN_BITS, Profile, Sector, build_profile
from aslam_usp.services import MotorMode, SectorFunction, SensorMode, Service

IDENTITY = {
    0x0000: '1018066', 0x0001: 'LD-OEM1000', 0x0002: 'EMU-1.0', 0x0003: 'EMU00001',
    0x0004: 'EDM00001', 0x0010: '2029256', 0x0011: 'LD-OEM FW', 0x0012: '1.10',
    0x0020: '2029300', 0x0021: 'aslam emulator', 0x0022: '1.0',
}
ETHERNET = (192, 168, 1, 10, 255, 255, 255, 0, 0, 0, 0, 0, 1, 49152)


@dataclasses.dataclass
class DeviceState:
    """Everything a power cycle resets (flash values survive in `flash_*`)."""

    mode: int = SensorMode.IDLE
    motor_hz: int = 10
    rotate_since_s: float = 0.0
    clock_offset_ms: int = 0
    streaming: bool = False
    profiles_left: int = 0
    profile_format: int = 0
    profile_sent: int = 0
    profile_count: int = 0
    next_rev_s: float = math.inf


class LdOemDevice:
    """State and protocol logic of one emulated LD-OEM 1000."""

    def __init__(self, spinup_s=0.0, clock_start_ms=0, identity=None):
        self.spinup_s = float(spinup_s)
        self.identity = dict(IDENTITY, **(identity or {}))
        self.flash_sensor_id = 1
        self.flash_motor_hz = 10
        self.flash_step_ticks = 8
        self.flash_sectors = [(SectorFunction.NORMAL_MEASUREMENT, 0)]  # 0.5 .. 360 deg
        self.clock_start_ms = int(clock_start_ms)
        self.unanswered = 0
        self.power_cycle(0.0)

    def power_cycle(self, now_s):
        """Restart: IDLE, flash configuration, temporary sectors lost, clock restarted."""
        self.state = DeviceState(motor_hz=self.flash_motor_hz)
        self.sectors = list(self.flash_sectors) + [(0, 0)] * (8 - len(self.flash_sectors))
        self.state.clock_offset_ms = self.clock_start_ms - int(round(now_s * 1000.0))

    # Geometry.

    def sector_list(self):
        """Return the initialised sectors [(function, stop_ticks)] up to the first unused."""
        out = []
        for function, stop in self.sectors:
            if function == SectorFunction.NOT_INITIALIZED:
                break
            out.append((function, stop))
        return out

    def sector_spans(self):
        """Return [(function, start_ticks, stop_ticks, n_points)] in sector order."""
        step = self.flash_step_ticks
        sectors = self.sector_list()
        spans = []
        for i, (function, stop) in enumerate(sectors):
            start = (sectors[i - 1][1] + step) % TICKS_PER_REV
            n = ((stop - start) % TICKS_PER_REV) // step + 1
            measuring = function in (SectorFunction.NORMAL_MEASUREMENT,
                                     SectorFunction.REFERENCE_MEASUREMENT)
            spans.append((function, start, stop, n if measuring else 0))
        return spans

    def measure_result(self):
        """Return the TRANS_MEASURE result code for the current configuration (0 = OK)."""
        step = self.flash_step_ticks
        sectors = self.sector_list()
        stops = [stop for _, stop in sectors]
        measuring = [s for s in sectors if s[0] == SectorFunction.NORMAL_MEASUREMENT]
        if (not measuring or len(measuring) > 4 or any(b <= a for a, b in zip(stops, stops[1:]))
                or any(stop >= TICKS_PER_REV for stop in stops)):
            return 3
        if any(stop % step for stop in stops):
            return 4
        max_pulse = self.state.motor_hz * TICKS_PER_REV / step
        if max_pulse > MAX_PULSE_HZ:
            return 1
        points = sum(n for _, _, _, n in self.sector_spans())
        if self.state.motor_hz * points > MAX_MEAN_PULSE_HZ:
            return 2
        return 0

    # Clock and status.

    def clock_ms(self, now_s):
        return (int(round(now_s * 1000.0)) + self.state.clock_offset_ms) & 0xFFFF

    def motor_mode(self, now_s):
        st = self.state
        if st.mode == SensorMode.IDLE or now_s - st.rotate_since_s >= self.spinup_s:
            return MotorMode.OK
        return MotorMode.SPIN_TOO_LOW

    def status(self, now_s):
        return svc.status_block(self.state.mode, self.motor_mode(now_s))

    # Requests.

    def handle(self, payload, now_s):
        """Return the reply payload to a request, or None when the device stays silent."""
        try:
            service = svc.service_of(payload)
            handler = _HANDLERS.get(service)
            if handler is None:
                self.unanswered += 1
                return None
            args = svc.words(payload)
            return handler(self, now_s, *args)
        except (UspError, TypeError):
            self.unanswered += 1
            return None

    def _reply(self, service, *words, tail=b''):
        return svc.pack(svc.reply_service(service), *words) + tail

    def _get_identification(self, now_s, item):
        text = self.identity.get(item, '')
        return self._reply(Service.GET_IDENTIFICATION, tail=text.encode('ascii'))

    def _get_status(self, now_s):
        return self._reply(Service.GET_STATUS, tail=self.status(now_s))

    def _get_signal(self, now_s):
        return self._reply(Service.GET_SIGNAL, 0)

    def _set_signal(self, now_s, portval):
        return self._reply(Service.SET_SIGNAL, 0)

    def _set_config(self, now_s, key, sensor_id, motor_hz, step):
        ok = (key == svc.CONFIG_KEY_GLOBAL and self.state.mode == SensorMode.IDLE
              and 1 <= sensor_id <= 254 and 5 <= motor_hz <= 20 and 2 <= step <= 16
              and TICKS_PER_REV % step == 0)
        if ok:
            self.flash_sensor_id, self.flash_motor_hz, self.flash_step_ticks = (
                sensor_id, motor_hz, step)
            self.flash_sectors = self.sector_list()
            self.state.motor_hz = motor_hz
        return self._reply(Service.SET_CONFIG, 0 if ok else 1)

    def _get_config(self, now_s, key):
        if self.state.mode != SensorMode.IDLE:
            return self._reply(Service.GET_CONFIG, 0xFFFF)
        if key == svc.CONFIG_KEY_GLOBAL:
            return self._reply(Service.GET_CONFIG, key, self.flash_sensor_id,
                               self.flash_motor_hz, self.flash_step_ticks)
        if key == svc.CONFIG_KEY_ETHERNET:
            return self._reply(Service.GET_CONFIG, key, *ETHERNET)
        return self._reply(Service.GET_CONFIG, 0xFFFF)

    def _set_time_abs(self, now_s, value_ms):
        if self.state.mode != SensorMode.MEASURE:
            self.state.clock_offset_ms = value_ms - int(round(now_s * 1000.0))
        return self._reply(Service.SET_TIME_ABS, self.clock_ms(now_s))

    def _set_time_rel(self, now_s, offset):
        if self.state.mode != SensorMode.MEASURE:
            self.state.clock_offset_ms += offset - 0x10000 if offset & 0x8000 else offset
        return self._reply(Service.SET_TIME_REL, self.clock_ms(now_s))

    def _get_sync_clock(self, now_s):
        return self._reply(Service.GET_SYNC_CLOCK, self.clock_ms(now_s))

    def _set_filter(self, now_s, item, value):
        return self._reply(Service.SET_FILTER, item)

    def _set_function(self, now_s, sector, function, stop, flash_flag):
        ok = (self.state.mode != SensorMode.MEASURE and sector < 8 and function <= 4
              and stop < TICKS_PER_REV)
        if not ok:
            return self._reply(Service.SET_FUNCTION, 0xFFFF)
        self.sectors[sector] = (function, stop)
        if flash_flag == 1:
            self.flash_sectors = self.sector_list()
        return self._reply(Service.SET_FUNCTION, sector)

    def _get_function(self, now_s, sector):
        if sector >= 8:
            return self._reply(Service.GET_FUNCTION, 0xFFFF, 0, 0)
        function, stop = self.sectors[sector]
        return self._reply(Service.GET_FUNCTION, sector, function, stop)

    def _get_profile(self, now_s, count, profile_format):
        st = self.state
        if st.mode != SensorMode.MEASURE or profile_format & ~KNOWN_BITS:
            return self._reply(Service.GET_PROFILE, profile_format)
        st.streaming, st.profiles_left, st.profile_format = True, count, profile_format
        # the laser delivers from the next full revolution on
        period = 1.0 / st.motor_hz
        revs = math.floor((now_s - st.rotate_since_s) / period) + 1
        st.next_rev_s = st.rotate_since_s + revs * period
        return None  # the first profile is the reply

    def _cancel_profile(self, now_s):
        self.state.streaming = False
        return self._reply(Service.CANCEL_PROFILE, tail=self.status(now_s))

    def _do_reset(self, now_s, level):
        if level in (0, 1):
            offset = self.state.clock_offset_ms
            self.power_cycle(now_s)
            if level == 1:
                self.state.clock_offset_ms = offset
        elif level == 2:
            self.state.mode, self.state.streaming = SensorMode.IDLE, False
        return self._reply(Service.DO_RESET, level)

    def _trans_idle(self, now_s, *_):
        if self.state.mode in (SensorMode.ROTATE, SensorMode.IDLE):
            self.state.mode, self.state.streaming = SensorMode.IDLE, False
        return self._reply(Service.TRANS_IDLE, tail=self.status(now_s))

    def _trans_rotate(self, now_s, motor_hz=0):
        st = self.state
        if motor_hz == 0 or 5 <= motor_hz <= 20:
            hz = motor_hz or self.flash_motor_hz
            if st.mode == SensorMode.IDLE or hz != st.motor_hz:
                st.rotate_since_s = now_s
            st.mode, st.motor_hz, st.streaming = SensorMode.ROTATE, hz, False
        return self._reply(Service.TRANS_ROTATE, tail=self.status(now_s))

    def _trans_measure(self, now_s, *_):
        st = self.state
        result = 0
        if st.mode == SensorMode.ROTATE and self.motor_mode(now_s) == MotorMode.OK:
            result = self.measure_result()
            if result == 0:
                st.mode = SensorMode.MEASURE
        return self._reply(Service.TRANS_MEASURE, tail=self.status(now_s)
                           + result.to_bytes(2, 'big'))

    # Profiles.

    def build_profile(self, rev_start_s, ranges_fn):
        """Return the GET_PROFILE payload of the revolution starting at rev_start_s.

        `ranges_fn(laser_angles_rad)` gives ranges in metres (inf = no return) in the laser
        frame; point times follow the beam sweep from sector 0's start angle.
        """
        st = self.state
        fmt = st.profile_format
        period = 1.0 / st.motor_hz
        step = self.flash_step_ticks
        spans = self.sector_spans()
        first_start = spans[0][1]
        st.profile_sent = (st.profile_sent + 1) & 0xFFFF
        st.profile_count = (st.profile_count + 1) & 0xFFFF
        sectors = []
        all_ticks = [np.mod(start + step * np.arange(n), TICKS_PER_REV)
                     for _, start, _, n in spans]
        flat = np.concatenate(all_ticks) if all_ticks else np.zeros(0, np.int64)
        ranges = np.asarray(ranges_fn(device_to_laser_rad(flat)), dtype=float) if flat.size \
            else np.zeros(0)
        used = 0
        for number, ((_, start, stop, n), ticks) in enumerate(zip(spans, all_ticks)):
            r = ranges[used:used + n]
            used += n
            t0 = rev_start_s + ((start - first_start) % TICKS_PER_REV) / TICKS_PER_REV * period
            t1 = rev_start_s + ((stop - first_start) % TICKS_PER_REV) / TICKS_PER_REV * period
            finite = np.isfinite(r) & (r > 0)
            distance = np.where(finite, np.clip(np.rint(np.where(finite, r, 0) * 256), 1, 65535),
                                0).astype(np.uint16)
            echo = np.where(finite, np.clip(np.rint(4000.0 / (1.0 + np.where(finite, r, 0))),
                                            1, 65535), 0).astype(np.uint16)
            sectors.append(Sector(
                sector_num=number, step_ticks=step, n_points=n,
                t_start_ms=self.clock_ms(t0), start_dir_ticks=start,
                distance_raw=distance, direction_raw=ticks.astype(np.uint16), echo_raw=echo,
                t_end_ms=self.clock_ms(t1), end_dir_ticks=stop))
        profile = Profile(fmt, sectors, st.profile_sent, st.profile_count, 0,
                          self.status(rev_start_s + period))
        if st.profiles_left:
            st.profiles_left -= 1
            if st.profiles_left == 0:
                st.streaming = False
        return build_profile(profile)


_HANDLERS = {
    Service.GET_IDENTIFICATION: LdOemDevice._get_identification,
    Service.GET_STATUS: LdOemDevice._get_status,
    Service.GET_SIGNAL: LdOemDevice._get_signal,
    Service.SET_SIGNAL: LdOemDevice._set_signal,
    Service.SET_CONFIG: LdOemDevice._set_config,
    Service.GET_CONFIG: LdOemDevice._get_config,
    Service.SET_TIME_ABS: LdOemDevice._set_time_abs,
    Service.SET_TIME_REL: LdOemDevice._set_time_rel,
    Service.GET_SYNC_CLOCK: LdOemDevice._get_sync_clock,
    Service.SET_FILTER: LdOemDevice._set_filter,
    Service.SET_FUNCTION: LdOemDevice._set_function,
    Service.GET_FUNCTION: LdOemDevice._get_function,
    Service.GET_PROFILE: LdOemDevice._get_profile,
    Service.CANCEL_PROFILE: LdOemDevice._cancel_profile,
    Service.DO_RESET: LdOemDevice._do_reset,
    Service.TRANS_IDLE: LdOemDevice._trans_idle,
    Service.TRANS_ROTATE: LdOemDevice._trans_rotate,
    Service.TRANS_MEASURE: LdOemDevice._trans_measure,
}
