"""Host side of the base link: session, reliable commands, path delivery, airtime pacing (no IO).

``HostLink`` is sans-IO: the caller feeds received UART bytes with ``feed(data, now)`` and
writes whatever ``poll(now)`` returns; every decision uses the caller's clock ``now`` [s]
(ROS time in the node, so sim time in simulation). Transmissions are paced by the radio
(one packet on air at a time) and by the regional duty-cycle budget. See
docs/lora_protocol.md section 5 for the state machines.
"""

from collections import deque
import math
import os
import random

from . import messages as m
from .airtime import time_on_air
from .duty_cycle import DutyCycleBudget
from .frames import OVERHEAD
from .link_state import TERMINAL_STATES, LinkConfig, PathTransfer, PendingCommand
from .path_chunks import path_chunks
from .session import SecureEndpoint
from .timesync import BaseClockMapper

QUIET_GUARD_S = 0.04
HELLO_BACKOFF_CAP = 4.0


class HostLink:
    """Reliable delivery of HELLO, PATH, CANCEL, STOP; paced VELOCITY and KEEPALIVE."""

    def __init__(self, key, radio, budget, config=None, seed=None, nonce_source=os.urandom):
        self.cfg = config or LinkConfig()
        self.radio = radio
        self.budget = budget
        self.endpoint = SecureEndpoint('host', key, nonce_source)
        self.clock = BaseClockMapper()
        self.events = deque()
        self._rng = random.Random(seed)
        self.state = 'down'                 # down -> confirming -> up
        self.radio_free_s = -math.inf
        self.last_tx_s = -math.inf
        self.last_rx_s = None
        self.base_limits = None
        self.last_odom = None
        self.path = None
        self._next_path_id = self._rng.randrange(1, 0xFFFF)
        self._next_cmd_id = self._rng.randrange(0, 0xFFFF)
        self._commands = {}
        self._hello_due_s, self._hello_tries = -math.inf, 0
        self._confirm_due_s = math.inf
        self._velocity = None               # (Velocity, fresh)
        self._vel_next_s = -math.inf
        self._vel_until_s = -math.inf
        self._blocked_item = None
        self._odom_next_s = None            # predicted start of the next ODOM on air
        self._last_now_s = -math.inf
        self._odom_toa_s = 0.0
        self.frames_retried = 0
        self.frames_deferred = 0
        self.velocity_throttled = 0
        self.telemetry_period_s = self.cfg.telemetry_period_s
        self.command_timeout_s = self.cfg.command_timeout_s
        self._ack_timeout_s = self.cfg.ack_timeout_s or self._auto_ack_timeout()

    # -- timing ------------------------------------------------------------------------------
    def frame_toa(self, payload_len):
        return time_on_air(OVERHEAD + payload_len, self.radio)

    def _auto_ack_timeout(self):
        # Reply time on air, plus a telemetry frame the base may be sending, plus turnaround;
        # at least the base's delayed-ack gap when the chunk asking for an ack was lost.
        reply = time_on_air(OVERHEAD + 4 + 32, self.radio)
        telemetry = time_on_air(OVERHEAD + 33, self.radio)
        return max(reply + telemetry + self.cfg.turnaround_s,
                   m.BURST_GAP_S + reply) + 0.05

    def _wait(self, tries):
        factor = min(self.cfg.backoff ** tries, self.cfg.backoff_cap)
        return self._ack_timeout_s * factor * (1.0 + self.cfg.jitter * self._rng.random())

    @property
    def velocity_interval_s(self):
        """Minimum spacing of VELOCITY frames the budget share allows [s]."""
        toa = self.frame_toa(8)
        return max(0.1, toa / (self.cfg.velocity_share * self.budget.band.duty_limit))

    @property
    def loss_estimate(self):
        """Share of the base's recent frames that never arrived (counter gaps)."""
        return self.endpoint.rx.recent_loss()

    @property
    def link_up(self):
        return self.state == 'up'

    def rx_age_s(self, now_s):
        return math.inf if self.last_rx_s is None else now_s - self.last_rx_s

    # -- commands from the node ---------------------------------------------------------------
    def send_path(self, waypoints_xy_m, speed_mps, now_s):
        """Start delivering a path (odom frame); return its PathTransfer (replaces any other)."""
        speed = min(speed_mps or self.cfg.max_speed_mps, self.cfg.max_speed_mps)
        chunks = path_chunks(self._next_path_id, waypoints_xy_m, speed, self.cfg.max_packet)
        self._next_path_id = self._next_path_id % 0xFFFE + 1
        self.path = PathTransfer(chunks[0].path_id, chunks, speed, started_s=now_s)
        self._fill_burst(self.path)
        self._velocity, self._vel_until_s = None, -math.inf
        return self.path

    def cancel_path(self, now_s):
        """Ask the base to abandon the current path (acknowledged CANCEL)."""
        if self.path is None or self.path.state in TERMINAL_STATES:
            return
        self.path.burst.clear()
        self.path.deadline_s = None
        self._queue_command(m.Cancel(self._cmd_id(), self.path.path_id), now_s)

    def stop(self, now_s):
        """Stop the base now (acknowledged STOP); drops the path and any velocity."""
        self._velocity, self._vel_until_s = None, -math.inf
        if self.path is not None and self.path.state not in TERMINAL_STATES:
            self._finish_path(m.PATH_CANCELLED, m.REASON_STOPPED)
        self._queue_command(m.Stop(self._cmd_id()), now_s)

    def set_velocity(self, vx_mps, vy_mps, wz_radps, now_s):
        """Manual body twist; sent at the budget's pace (returns False when throttled)."""
        if vx_mps == 0.0 and vy_mps == 0.0 and wz_radps == 0.0:
            if now_s < self._vel_until_s:
                self.stop(now_s)
            self._velocity = None
            return True
        if self.path is not None and self.path.state not in TERMINAL_STATES:
            self._finish_path(m.PATH_CANCELLED, m.REASON_PREEMPTED)
        hold = self.velocity_interval_s + self.cfg.velocity_hold_s
        msg = m.Velocity(int(round(vx_mps * 1000)), int(round(vy_mps * 1000)),
                         int(round(wz_radps * 1000)), min(0xFFFF, int(hold * 1000)))
        throttled = self._velocity is not None and self._velocity[1]
        self._velocity = (msg, True)
        if throttled or now_s < self._vel_next_s:
            self.velocity_throttled += 1
            return False
        return True

    def _cmd_id(self):
        self._next_cmd_id = (self._next_cmd_id + 1) & 0xFFFF
        return self._next_cmd_id

    def _queue_command(self, msg, now_s):
        self._commands[(msg.TYPE, msg.command_id)] = PendingCommand(msg, now_s)

    # -- receiving ----------------------------------------------------------------------------
    def feed(self, data, now_s):
        """Handle received UART bytes; results land in ``events``."""
        for rx in self.endpoint.feed(data):
            self._on_message(rx, now_s)

    def _on_message(self, rx, now_s):
        msg = rx.msg
        self.last_rx_s = now_s

        if isinstance(msg, m.HelloAck):
            self.base_limits = msg
            self.telemetry_period_s = msg.telemetry_period_ms / 1000.0
            self.command_timeout_s = msg.command_timeout_ms / 1000.0
            self.clock.reset()
            self.state = 'confirming'
            self._confirm_due_s = now_s
            self._hello_tries = 0
            self.events.append(('session', msg))
            return
        if self.state == 'confirming':
            self.state = 'up'
            self._confirm_due_s = math.inf
            self.events.append(('link_up',))
        if isinstance(msg, m.Odom):
            toa = time_on_air(rx.frame_len, self.radio)
            stamp = self.clock.observe(msg.t_ms, now_s, toa)
            self._odom_toa_s = toa
            self._odom_next_s = now_s - toa + self.telemetry_period_s
            self.last_odom = msg
            self._path_report(msg.path_id, msg.path_state, msg.waypoint_index,
                              msg.path_reason, now_s)
            self.events.append(('odom', msg, stamp))
        elif isinstance(msg, m.Progress):
            self._path_report(msg.path_id, msg.path_state, msg.waypoint_index, msg.reason, now_s)
            self.events.append(('progress', msg))
        elif isinstance(msg, m.PathAck):
            self._on_path_ack(msg, now_s)
        elif isinstance(msg, m.Ack):
            cmd = self._commands.pop((msg.acked_type, msg.command_id), None)
            if cmd is not None:
                if msg.acked_type == m.CANCEL and self.path is not None \
                        and self.path.path_id == cmd.msg.path_id:
                    self._finish_path(m.PATH_CANCELLED, m.REASON_CANCELLED)
                self.events.append(('command', msg.acked_type, msg.command_id, True))

    def _on_path_ack(self, ack, now_s):
        p = self.path
        if p is None or ack.path_id != p.path_id or p.state != m.PATH_SENDING:
            return
        p.acked |= set(ack.received)
        if ack.status == m.PathAck.REJECTED:
            self._finish_path(m.PATH_FAILED, m.REASON_REJECTED)
        elif ack.status == m.PathAck.COMPLETE or not p.missing:
            self._delivered(now_s)
        elif not p.burst:
            p.tries += 1
            p.deadline_s = None
            self._fill_burst(p)
        else:
            p.burst = deque(i for i in p.burst if i not in p.acked)

    def _fill_burst(self, p):
        """Queue the missing chunks, each sent 1-3 times depending on the measured loss.

        Redundant copies cost airtime but save an ack round trip (timeout included) per loss,
        which dominates delivery time once losses are frequent.
        """
        loss = self.loss_estimate
        copies = 1 + (loss > 0.15) + (loss > 0.5) + (p.tries > 0)
        p.copies = min(3, copies)
        missing = p.missing
        p.burst.extend(missing * p.copies)
        if p.tries:
            self.frames_retried += len(missing) * p.copies

    def _delivered(self, now_s):
        p = self.path
        p.state, p.deadline_s, p.delivered_s = m.PATH_FOLLOWING, None, now_s
        p.acked = set(range(len(p.chunks)))
        p.burst.clear()
        self.events.append(('path', p))

    def _path_report(self, path_id, state, waypoint_index, reason, now_s):
        p = self.path
        if p is None or path_id != p.path_id or p.state in TERMINAL_STATES:
            return
        if p.state == m.PATH_SENDING and state >= m.PATH_FOLLOWING:
            self._delivered(now_s)
        p.waypoint_index = waypoint_index
        if state in TERMINAL_STATES:
            self._finish_path(state, reason if reason is not None else m.REASON_NONE)

    def _finish_path(self, state, reason):
        p = self.path
        p.state, p.reason, p.deadline_s = state, reason, None
        p.burst.clear()
        self.events.append(('path', p))

    # -- sending ------------------------------------------------------------------------------
    def _moving(self, now_s):
        p = self.path
        if p is not None and p.state == m.PATH_FOLLOWING:
            return True
        odom_moving = self.last_odom is not None and self.last_odom.status & m.STATUS_MOVING
        return now_s < self._vel_until_s or bool(odom_moving)

    def poll(self, now_s):
        """Run timers; return the frames (bytes) to write to the UART now.

        Frames may be handed over up to ``tx_queue_s`` before the radio is free: the module
        buffers them and sends them back to back, so a coarse caller clock (sim time that
        advances in /clock steps) does not leave air time unused. Each frame's air time is
        accounted from the moment the radio will actually start it.
        """
        self._timers(now_s)
        out = []
        while len(out) < 16 and max(now_s, self.radio_free_s) - now_s <= self.cfg.tx_queue_s:
            frame = self._send_one(now_s, max(now_s, self.radio_free_s))
            if frame is None:
                break
            out.append(frame)
        return out

    def _send_one(self, now_s, start_s):
        pick = self._next_message(now_s)
        if pick is None:
            return None
        msg, on_sent = pick
        toa = self.frame_toa(len(msg.encode()))
        if msg.TYPE in (m.KEEPALIVE, m.VELOCITY) and self._in_quiet_window(start_s, toa):
            return None
        if not self.budget.can_send(start_s, toa):
            if self._blocked_item is None:      # count each held-back frame once
                self.frames_deferred += 1
                self._blocked_item = msg.TYPE
            return None
        self._blocked_item = None
        frame = self.endpoint.seal(msg)
        self.budget.record(start_s, toa)
        self.radio_free_s = start_s + toa
        self.last_tx_s = start_s
        on_sent(start_s + toa)
        return frame

    def _in_quiet_window(self, now_s, toa_s):
        """Whether a packet sent now would overlap the base's next expected ODOM.

        The radio is half duplex and the host's module cannot listen before talking, so the
        host keeps clear of the telemetry it can predict (the base listens before it talks).
        """
        expected = self._odom_next_s
        if expected is None:
            return False
        end = expected + self._odom_toa_s + QUIET_GUARD_S
        while now_s > end:
            expected += self.telemetry_period_s
            end += self.telemetry_period_s
        self._odom_next_s = expected
        return now_s + toa_s + QUIET_GUARD_S > expected

    def _clock_jumped_back(self, now_s):
        """Re-arm every timer after the caller's clock went backwards (a restarted sim)."""
        self.radio_free_s = self.last_tx_s = -math.inf
        self.budget = DutyCycleBudget(self.budget.band, self.budget.window_s)
        self.last_rx_s = now_s if self.last_rx_s is not None else None
        self._hello_due_s = min(self._hello_due_s, now_s)
        self._confirm_due_s = min(self._confirm_due_s, now_s)
        self._vel_next_s, self._vel_until_s, self._odom_next_s = now_s, -math.inf, None
        for cmd in self._commands.values():
            cmd.due_s = now_s
        if self.path is not None and self.path.deadline_s is not None:
            self.path.deadline_s = now_s
        self.clock.reset()

    def _timers(self, now_s):
        if now_s < self._last_now_s - 1.0:
            self._clock_jumped_back(now_s)
        self._last_now_s = now_s
        if self.state != 'down' and self.rx_age_s(now_s) > self._link_timeout():
            self.state = 'down'
            self._hello_due_s = now_s
            self.events.append(('link_lost',))
        p = self.path
        if p is not None and p.state == m.PATH_SENDING and p.deadline_s is not None \
                and now_s >= p.deadline_s:
            p.tries += 1
            p.deadline_s = None
            if p.tries > self.cfg.max_retries:
                self._finish_path(m.PATH_FAILED, m.REASON_NONE)
            else:
                self._fill_burst(p)
        for key, cmd in list(self._commands.items()):
            if cmd.waiting and now_s >= cmd.due_s:
                cmd.waiting = False
                cmd.tries += 1
                if cmd.tries > self.cfg.max_retries:
                    del self._commands[key]
                    self.events.append(('command', key[0], key[1], False))
                else:
                    self.frames_retried += 1

    def _link_timeout(self):
        return max(self.cfg.link_timeout_s, 3.0 * self.telemetry_period_s)

    def _next_message(self, now_s):
        """Pick the most urgent message and the callback that arms its timers once sent."""
        if self.state == 'down' and now_s >= self._hello_due_s:
            hello = self.endpoint.new_hello(
                telemetry_period_ms=int(self.cfg.telemetry_period_s * 1000),
                command_timeout_ms=int(self.cfg.command_timeout_s * 1000),
                max_speed_mm_s=int(self.cfg.max_speed_mps * 1000),
                max_wz_mrad_s=int(self.cfg.max_wz_radps * 1000),
                goal_tolerance_mm=int(self.cfg.goal_tolerance_m * 1000),
                wheel_every=int(self.cfg.wheel_every))

            def hello_sent(end_s):
                wait = max(self.cfg.hello_retry_s, self._wait(0)) * min(
                    self.cfg.backoff ** self._hello_tries, HELLO_BACKOFF_CAP)
                self._hello_tries += 1
                self._hello_due_s = end_s + wait
            return hello, hello_sent
        if not self.endpoint.has_session:
            return None
        # A session outlives silence: if the base only lost frames it still understands us,
        # so traffic goes on while HELLOs probe for a rebooted base.
        for cmd in self._commands.values():
            if not cmd.waiting:
                def cmd_sent(end_s, cmd=cmd):
                    cmd.waiting = True
                    cmd.due_s = end_s + self._wait(cmd.tries)
                return cmd.msg, cmd_sent
        p = self.path
        if p is not None and p.state == m.PATH_SENDING and p.burst:
            index = p.burst[0]
            chunk = p.chunks[index]
            last = len(p.burst) == 1
            flags = (m.PATH_FLAG_ACK_REQUEST if last else 0) | (
                m.PATH_FLAG_LOSSY if p.copies > 1 else 0)
            if flags:
                chunk = m.PathChunk(chunk.path_id, chunk.total_waypoints, chunk.chunk_index,
                                    chunk.chunk_count, chunk.speed_cm_s, flags,
                                    chunk.waypoints_cm)

            def chunk_sent(end_s, last=last):
                if p.burst:
                    p.burst.popleft()
                if last and not p.burst:
                    p.deadline_s = end_s + self._wait(p.tries)
            return chunk, chunk_sent
        if self._velocity is not None and self._velocity[1] and now_s >= self._vel_next_s:
            msg = self._velocity[0]

            def vel_sent(end_s, msg=msg):
                self._velocity = (msg, False)
                self._vel_next_s = now_s + self.velocity_interval_s
                self._vel_until_s = now_s + msg.duration_ms / 1000.0
            return msg, vel_sent
        confirm = self.state == 'confirming' and now_s >= self._confirm_due_s
        if confirm or (self.state != 'confirming' and self._moving(now_s)
                       and now_s - self.last_tx_s >= self.cfg.keepalive_period_s):
            def keepalive_sent(end_s):
                if self.state == 'confirming':
                    self._confirm_due_s = end_s + self._wait(0)
            return m.Keepalive(), keepalive_sent
        return None

    # -- reporting ----------------------------------------------------------------------------
    def counters(self):
        """Frame counters for /base/status."""
        st = self.endpoint.stats
        return {'sent': st.sent, 'received': st.received, 'lost': self.endpoint.lost,
                'rejected': st.rejected_total, 'retried': self.frames_retried,
                'deferred': self.frames_deferred, 'throttled': self.velocity_throttled}
