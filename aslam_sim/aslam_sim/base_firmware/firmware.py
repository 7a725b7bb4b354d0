"""Base firmware logic: protocol endpoint, path reassembly and following, deadman, telemetry.

Sans-IO like the host link: ``feed(data, now)`` with bytes the radio received, ``step(now)``
runs the control loop and returns the frames to put on air. The robot is reached only through
``io`` (``read_encoders()``, ``set_velocity(vx, vy, wz)``, ``bumper_count()``; optionally
``read_encoders_stamped()`` -> (angles, time read)), so the same code
would sit on a microcontroller behind real motor drivers. Behaviour is specified in
aslam_lora_protocol/docs/lora_protocol.md section 6.
"""

from dataclasses import dataclass
import math

from aslam_lora_protocol import messages as m
from aslam_lora_protocol.airtime import time_on_air
from aslam_lora_protocol.frames import OVERHEAD
from aslam_lora_protocol.nonces import random_nonce
from aslam_lora_protocol.odometry import WheelOdometry
from aslam_lora_protocol.path_chunks import PathAssembler
from aslam_lora_protocol.session import HelloLimiter, SecureEndpoint

from .tracker import PathTracker, TrackerConfig

ODOM_FRAME_LEN = OVERHEAD + 25
HELLO_ACK_FRAME_LEN = OVERHEAD + 28
# Reply priority: lower first. ODOM is periodic and is dropped rather than delayed.
_PRIORITY = {m.HELLO_ACK: 0, m.ACK: 1, m.PATH_ACK: 2, m.PROGRESS: 3, m.ODOM: 4}


@dataclass
class FirmwareConfig:
    """On-board settings; HELLO may ask for other telemetry / timeout values within limits."""

    telemetry_period_s: float = 1.0
    min_telemetry_period_s: float = 0.2
    telemetry_share: float = 0.7        # share of the duty-cycle budget ODOM may use
    command_timeout_s: float = 1.0
    min_command_timeout_s: float = 0.2
    max_command_timeout_s: float = 10.0
    link_lost_abort_s: float = 20.0     # silence after which a paused path is abandoned
    control_period_s: float = 0.05
    turnaround_s: float = 0.02          # processing time before a reply goes on air
    stall_timeout_s: float = 4.0
    stall_progress_m: float = 0.05
    progress_min_interval_s: float = 1.0
    max_waypoints: int = 2000
    max_speed_mps: float = 0.5
    max_wz_radps: float = 1.5
    battery_full_v: float = 12.6
    battery_drain_v_per_s: float = 2e-4
    battery_low_v: float = 11.0
    wheel_every: int = 0
    hello_ack_burst: int = 2            # HELLO_ACKs answered back to back at most
    hello_ack_share: float = 0.2        # share of the duty-cycle budget HELLO_ACKs may use
    min_hello_ack_interval_s: float = 2.0


class BaseFirmware:
    """The base's side of the link and its on-board motion control."""

    def __init__(self, key, io, radio, budget, geometry, config=None, tracker_config=None,
                 nonce_source=random_nonce):
        """Boot the firmware; nonce_source(n) must never repeat under the key (section 4)."""
        self.cfg = config or FirmwareConfig()
        self.tcfg = tracker_config or TrackerConfig(max_speed_mps=self.cfg.max_speed_mps,
                                                    max_wz_radps=self.cfg.max_wz_radps)
        self.io = io
        self.radio = radio
        self.budget = budget
        self.endpoint = SecureEndpoint('base', key, nonce_source)
        self.hello_limiter = HelloLimiter(self._hello_ack_interval(), self.cfg.hello_ack_burst)
        self.odometry = WheelOdometry(geometry)
        self.assembler = PathAssembler(self.cfg.max_waypoints)
        self.telemetry_period_s = self._telemetry_period(self.cfg.telemetry_period_s)
        self.command_timeout_s = self.cfg.command_timeout_s
        self.wheel_every = self.cfg.wheel_every
        self.t0_s = None
        self.tracker = None
        self.path_id = 0
        self.path_state = m.PATH_NONE
        self.path_reason = m.REASON_NONE
        self.velocity = None                # (vx, vy, wz, until_s)
        self.last_host_rx_s = None
        self.deadman = False
        self.blocked = False
        self._cancelled_path = None
        self._epoch = 0
        self._outbox = {}                   # (type, key) -> (ready_s, message)
        self.radio_free_s = -math.inf
        self._burst_until_s = -math.inf
        self._delayed_ack = False
        self._lossy = False
        self._next_control_s = -math.inf
        self._next_telemetry_s = math.inf
        self._telemetry_count = 0
        self._bumper = None
        self._stall_best = (math.inf, 0.0)
        self._last_progress_s = -math.inf
        self._reported_index = 0
        self.telemetry_dropped = 0
        self.commanded = (0.0, 0.0, 0.0)

    def next_wakeup_s(self, now_s):
        """Earliest sim time at which step() has something to do."""
        times = [self._next_control_s, self._next_telemetry_s]
        if self._delayed_ack:
            times.append(self._burst_until_s)
        if self._outbox:
            times.append(max(self.radio_free_s, self._burst_until_s,
                             min(r for r, _ in self._outbox.values())))
        return min(times)

    # -- helpers -----------------------------------------------------------------------------
    def _read_encoders(self, now_s):
        """Return (wheel angles, base time of the reading).

        An io with read_encoders_stamped() gives the time the angles were sampled at (a
        simulator whose physics runs on while this loop waits for the CPU); else the reading
        is taken as made at now_s, as on a microcontroller that reads its timer with them.
        """
        stamped = getattr(self.io, 'read_encoders_stamped', None)
        if stamped is None:
            return self.io.read_encoders(), self.base_time_s(now_s)
        angles, t_s = stamped()
        return angles, self.base_time_s(max(t_s, now_s))

    def _telemetry_period(self, requested_s):
        toa = time_on_air(ODOM_FRAME_LEN, self.radio)
        floor = toa / (self.cfg.telemetry_share * self.budget.band.duty_limit)
        return max(requested_s, self.cfg.min_telemetry_period_s, floor)

    def _hello_ack_interval(self):
        toa = time_on_air(HELLO_ACK_FRAME_LEN, self.radio)
        floor = toa / (self.cfg.hello_ack_share * self.budget.band.duty_limit)
        return max(self.cfg.min_hello_ack_interval_s, floor)

    def base_time_s(self, now_s):
        return now_s - (self.t0_s if self.t0_s is not None else now_s)

    def _queue(self, msg, now_s, key=0):
        self._outbox[(msg.TYPE, key)] = (now_s + self.cfg.turnaround_s, msg)

    def _set_path_state(self, state, reason, now_s):
        self.path_state, self.path_reason = state, reason
        self.tracker = None if state != m.PATH_FOLLOWING else self.tracker
        if state != m.PATH_FOLLOWING:
            self._command(0.0, 0.0, 0.0)
        count = len(self.assembler.waypoints_m()) if self.assembler.complete else 0
        self._queue(m.Progress(self.path_id, state, self._reported_index, count, reason), now_s)
        self._last_progress_s = now_s

    def _command(self, vx, vy, wz):
        self.commanded = (vx, vy, wz)
        self.io.set_velocity(vx, vy, wz)

    @property
    def following(self):
        return self.tracker is not None and self.path_state == m.PATH_FOLLOWING

    # -- receiving ----------------------------------------------------------------------------
    def feed(self, data, now_s):
        for rx in self.endpoint.feed(data):
            self._on_message(rx.msg, now_s)

    def _on_message(self, msg, now_s):
        if isinstance(msg, m.Hello):
            self._on_hello(msg, now_s)
            return
        self.last_host_rx_s = now_s
        if self.endpoint.session_epoch != self._epoch:
            self._epoch = self.endpoint.session_epoch
            self._apply_session(self.endpoint.session_offer)
            self.assembler = PathAssembler(self.cfg.max_waypoints)
            self._next_telemetry_s = now_s      # tell the host at once that the session works
        if isinstance(msg, m.PathChunk):
            self._on_chunk(msg, now_s)
        elif isinstance(msg, m.Cancel):
            if msg.path_id in (self.path_id, 0xFFFF) or msg.path_id == self.assembler.path_id:
                self._cancelled_path = msg.path_id
                if self.path_state in (m.PATH_FOLLOWING, m.PATH_SENDING):
                    self._set_path_state(m.PATH_CANCELLED, m.REASON_CANCELLED, now_s)
                self.assembler = PathAssembler(self.cfg.max_waypoints)
            self._queue(m.Ack(m.CANCEL, msg.command_id, m.REASON_CANCELLED), now_s, msg.command_id)
        elif isinstance(msg, m.Stop):
            self.velocity = None
            if self.path_state in (m.PATH_FOLLOWING, m.PATH_SENDING):
                self._set_path_state(m.PATH_CANCELLED, m.REASON_STOPPED, now_s)
            self._command(0.0, 0.0, 0.0)
            self._queue(m.Ack(m.STOP, msg.command_id, m.REASON_STOPPED), now_s, msg.command_id)
        elif isinstance(msg, m.Velocity):
            if self.following:
                self._set_path_state(m.PATH_CANCELLED, m.REASON_PREEMPTED, now_s)
            self.velocity = (msg.vx_mm_s / 1000.0, msg.vy_mm_s / 1000.0,
                             msg.wz_mrad_s / 1000.0, now_s + msg.duration_ms / 1000.0)

    def _on_hello(self, hello, now_s):
        """Answer a HELLO with what the base would grant; nothing changes until it is confirmed.

        The grant is computed from the firmware limits alone and kept with the pending offer;
        _apply_session puts it into effect when the host's first frame under the new key
        arrives. A replayed HELLO therefore changes nothing (section 4).
        """
        if hello.version != m.PROTOCOL_VERSION:
            return
        telemetry_s = self._telemetry_period(hello.telemetry_period_ms / 1000.0)
        timeout_s = min(max(hello.command_timeout_ms / 1000.0, self.cfg.min_command_timeout_s),
                        self.cfg.max_command_timeout_s)
        speed_mm_s = min(round(self.cfg.max_speed_mps * 1000), hello.max_speed_mm_s)
        wz_mrad_s = min(round(self.cfg.max_wz_radps * 1000), hello.max_wz_mrad_s)
        ack = self.endpoint.accept_hello(
            hello, now_s, self.hello_limiter, telemetry_period_ms=int(telemetry_s * 1000),
            command_timeout_ms=round(timeout_s * 1000), max_speed_mm_s=speed_mm_s,
            max_wz_mrad_s=wz_mrad_s, max_waypoints=self.cfg.max_waypoints)
        if ack is not None:
            self._queue(ack, now_s, ack.host_nonce)     # one outbox entry per answered HELLO

    def _apply_session(self, offer):
        """Put the confirmed session's granted timing and limits into effect."""
        hello, ack = offer.hello, offer.ack
        self.telemetry_period_s = ack.telemetry_period_ms / 1000.0
        self.command_timeout_s = ack.command_timeout_ms / 1000.0
        self.tcfg.max_speed_mps = ack.max_speed_mm_s / 1000.0
        self.tcfg.max_wz_radps = ack.max_wz_mrad_s / 1000.0
        self.tcfg.goal_tolerance_m = max(0.01, hello.goal_tolerance_mm / 1000.0)
        self.wheel_every = hello.wheel_every

    def _on_chunk(self, chunk, now_s):
        if chunk.path_id == self._cancelled_path:
            self._queue(m.PathAck(chunk.path_id, chunk.chunk_count, frozenset(),
                                  m.PathAck.REJECTED), now_s)
            return
        if chunk.path_id == self.path_id and self.path_state != m.PATH_NONE \
                and self.assembler.path_id == chunk.path_id and self.assembler.complete:
            if chunk.flags & m.PATH_FLAG_ACK_REQUEST or not chunk.flags & m.PATH_FLAG_LOSSY:
                self._queue(self.assembler.ack(m.PathAck.COMPLETE), now_s)     # ack was lost
            else:
                self._burst_until_s, self._delayed_ack = now_s + m.BURST_GAP_S, True
            return
        status = self.assembler.add(chunk)
        if status == m.PathAck.REJECTED:
            self._queue(m.PathAck(chunk.path_id, chunk.chunk_count, frozenset(),
                                  m.PathAck.REJECTED), now_s)
            return
        if status == m.PathAck.COMPLETE:
            self._start_path(now_s)
        if chunk.flags & m.PATH_FLAG_ACK_REQUEST:
            self._ack_burst(status, chunk.flags & m.PATH_FLAG_LOSSY, now_s)
        else:
            # more chunks follow: keep the channel free, acknowledge if the burst just stops
            self._burst_until_s, self._delayed_ack = now_s + m.BURST_GAP_S, True
            self._lossy = bool(chunk.flags & m.PATH_FLAG_LOSSY)

    def _ack_burst(self, status, lossy, now_s):
        """Acknowledge the end of a PATH burst (twice, 0.1 s apart, on a lossy link)."""
        ack = self.assembler.ack(status)
        self._queue(ack, now_s)
        if lossy:
            self._outbox[(ack.TYPE, 1)] = (now_s + self.cfg.turnaround_s + 0.1, ack)
        self._burst_until_s, self._delayed_ack = -math.inf, False

    def _start_path(self, now_s):
        self.velocity = None
        self.path_id = self.assembler.path_id
        pts = self.assembler.waypoints_m()
        self.tracker = PathTracker(pts, self.assembler.speed_cm_s / 100.0, self.tcfg,
                                   self.odometry.pose)
        self._reported_index = 0
        self._stall_best = (self.tracker.remaining_m(self.odometry.pose), now_s)
        self.blocked = False
        self._set_path_state(m.PATH_FOLLOWING, m.REASON_NONE, now_s)

    # -- control loop -------------------------------------------------------------------------
    def step(self, now_s):
        """Run the control loop if due; return the frames to transmit now."""
        if self.t0_s is None:
            self.t0_s = now_s
        if now_s >= self._next_control_s:
            self._next_control_s = now_s + self.cfg.control_period_s
            self._control(now_s)
        if self._delayed_ack and now_s >= self._burst_until_s:
            if self.assembler.path_id is not None:
                status = m.PathAck.COMPLETE if self.assembler.complete else m.PathAck.RECEIVING
                self._ack_burst(status, self._lossy, now_s)
        if now_s >= self._next_telemetry_s and self.endpoint.has_session:
            self._next_telemetry_s = now_s + self.telemetry_period_s
            self._queue(self._odom_message(now_s), now_s)
        return self._transmit(now_s)

    def _control(self, now_s):
        pose = self.odometry.update(*self._read_encoders(now_s))
        bumper = self.io.bumper_count()
        hit = self._bumper is not None and bumper > self._bumper
        self._bumper = bumper
        active = self.following or self.velocity is not None
        silent = self.last_host_rx_s is None or \
            now_s - self.last_host_rx_s > self.command_timeout_s
        self.deadman = active and silent
        if active and silent and now_s - (self.last_host_rx_s or now_s) > \
                self.cfg.link_lost_abort_s:
            self.velocity = None
            if self.following:
                self._set_path_state(m.PATH_CANCELLED, m.REASON_LINK_LOST, now_s)
            self.deadman = False
        if self.deadman:
            self._command(0.0, 0.0, 0.0)
            self._stall_best = (self._stall_best[0], now_s)    # pausing is not stalling
            return
        if self.velocity is not None:
            vx, vy, wz, until = self.velocity
            if now_s >= until or hit:
                self.velocity = None
                self._command(0.0, 0.0, 0.0)
            else:
                self._command(vx, vy, wz)
            return
        if not self.following:
            return
        if hit:
            self.blocked = True
            self._set_path_state(m.PATH_BLOCKED, m.REASON_COLLISION, now_s)
            return
        cmd = self.tracker.command(pose)
        if self.tracker.index != self._reported_index:
            self._reported_index = self.tracker.index
            if now_s - self._last_progress_s >= self.cfg.progress_min_interval_s:
                self._queue(m.Progress(self.path_id, m.PATH_FOLLOWING, self._reported_index,
                                       len(self.tracker.points)), now_s)
                self._last_progress_s = now_s
        if self.tracker.done:
            self._reported_index = len(self.tracker.points) - 1
            self._set_path_state(m.PATH_DONE, m.REASON_NONE, now_s)
            return
        remaining = self.tracker.remaining_m(pose)
        best, since = self._stall_best
        if remaining < best - self.cfg.stall_progress_m:
            self._stall_best = (remaining, now_s)
        elif now_s - since > self.cfg.stall_timeout_s:
            self.blocked = True
            self._set_path_state(m.PATH_BLOCKED, m.REASON_STALL, now_s)
            return
        self._command(*cmd)

    def battery_v(self, now_s):
        return self.cfg.battery_full_v - self.cfg.battery_drain_v_per_s * self.base_time_s(now_s)

    def status_bits(self, now_s):
        moving = any(abs(v) > 1e-3 for v in self.odometry.twist)
        bits = m.STATUS_MOVING if moving else 0
        bits |= m.STATUS_DEADMAN if self.deadman else 0
        bits |= m.STATUS_BLOCKED if self.blocked else 0
        bits |= m.STATUS_LOW_BATTERY if self.battery_v(now_s) < self.cfg.battery_low_v else 0
        bits |= m.STATUS_VELOCITY_MODE if self.velocity is not None else 0
        return bits

    def _odom_message(self, now_s):
        self._telemetry_count += 1
        wheels = None
        if self.wheel_every and self._telemetry_count % self.wheel_every == 0:
            wheels = self.odometry.wheel_radps
        t_meas = self.odometry.last_update_s or 0.0
        return m.Odom.from_state(t_meas, self.odometry.pose, self.odometry.twist,
                                 self.status_bits(now_s), self.path_state, self.path_id,
                                 self._reported_index, self.battery_v(now_s), wheels,
                                 self.path_reason)

    def _transmit(self, now_s):
        if now_s < self.radio_free_s or now_s < self._burst_until_s or not self._outbox:
            return []
        busy = getattr(self.io, 'channel_busy', None)
        if busy is not None and busy(now_s):
            return []       # listen before talk: a host packet is on air (radio CAD)
        ready = [(_PRIORITY[k[0]], r, k) for k, (r, _) in self._outbox.items() if r <= now_s]
        if not ready:
            return []
        _, _, key = min(ready)
        msg = self._outbox[key][1]
        toa = time_on_air(OVERHEAD + len(msg.encode()), self.radio)
        if not self.budget.can_send(now_s, toa):
            if msg.TYPE == m.ODOM:
                del self._outbox[key]
                self.telemetry_dropped += 1
            return []
        del self._outbox[key]
        frame = self.endpoint.seal(msg)
        self.budget.record(now_s, toa)
        self.radio_free_s = now_s + toa
        return [frame]
