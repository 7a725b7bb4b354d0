"""LoRa link bench: codec throughput, what the airtime budget allows, path delivery under loss.

Run: `python bench/bench_lora.py` (about 30 s). Three tables:
1. frames/s sealed and verified, precomputed HMAC key context (our codec) vs a fresh
   hmac.new() per frame (baseline), both measured here;
2. per region / sub-band / SF: sustained ODOM telemetry rate, 40-waypoint paths per minute,
   keepalive share while moving, VELOCITY rate — from the time on air and the duty limit;
3. sim-time delivery of a 40-waypoint path, loss-free (baseline) vs 30 % loss + 1e-4 BER,
   E22 (240 B) and E32 (58 B) packets, over several seeds (the target is <= 3x).
"""

import hashlib
import hmac
import math
import os
import statistics
import sys
import time

from aslam_lora_protocol import messages as m
from aslam_lora_protocol.airtime import RadioConfig, time_on_air
from aslam_lora_protocol.duty_cycle import SUB_BANDS, DutyCycleBudget
from aslam_lora_protocol.frames import MAC_LEN, OVERHEAD, MacKey, encode_frame
from aslam_lora_protocol.path_chunks import path_chunks
from aslam_lora_protocol.session import SecureEndpoint

KEY = os.urandom(32)
N_FRAMES = 20000
SEEDS = 40
SETTLE_S = 20.0      # link running before the path is sent (loss estimate settles)
RESULT_ROWS = []     # every printed line, for bench/results/bench_lora.json


def _baseline_encode(key, msg_type, counter, payload):
    tag = hmac.new(key, bytes((msg_type,)) + counter.to_bytes(4, 'big') + payload,
                   hashlib.sha256).digest()[:MAC_LEN]
    head = bytes((0xA5, 3 + len(payload) + MAC_LEN, msg_type)) + (counter & 0xFFFF).to_bytes(2,
                                                                                           'big')
    return head + payload + tag


def _rate(fn, n, repeats=3):
    """Best-of-repeats frames/s of fn() doing n frames (the machine is shared)."""
    best = math.inf
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t)
    return n / best


def codec_table():
    payload = m.Odom.from_state(1.0, (1, 2, 0.3), (0.2, 0, 0), 1, 2, 3, 4, 12.0).encode()
    rows = []
    rows.append(('seal: hmac.new per frame (baseline)', _rate(
        lambda: [_baseline_encode(KEY, m.ODOM, i + 1, payload) for i in range(N_FRAMES)],
        N_FRAMES)))
    mk = MacKey(KEY)
    msg = bytes((m.ODOM,)) + (1).to_bytes(4, 'big') + payload
    rows.insert(0, ('MAC only: hmac.new per frame (baseline)', _rate(
        lambda: [hmac.new(KEY, msg, hashlib.sha256).digest() for _ in range(N_FRAMES)],
        N_FRAMES)))
    rows.insert(1, ('MAC only: precomputed key context', _rate(
        lambda: [mk.tag(m.ODOM, 1, payload) for _ in range(N_FRAMES)], N_FRAMES)))
    rows.append(('seal: precomputed key context', _rate(
        lambda: [encode_frame(mk, m.ODOM, i + 1, payload) for i in range(N_FRAMES)],
        N_FRAMES)))
    host, base = SecureEndpoint('host', KEY), SecureEndpoint('base', KEY)
    (rx,) = base.feed(host.seal(host.new_hello()))
    host.feed(base.seal(base.accept_hello(rx.msg, telemetry_period_ms=1000,
                                          command_timeout_ms=1000, max_speed_mm_s=500,
                                          max_wz_mrad_s=1000, max_waypoints=100)))
    base.feed(host.seal(m.Keepalive()))           # confirms the base's offer
    frames = [base.seal(m.Odom.decode(payload)) for _ in range(N_FRAMES)]
    stream = b''.join(frames)
    t = time.perf_counter()
    got = 0
    for i in range(0, len(stream), 512):          # UART-sized reads
        got += len(host.feed(stream[i:i + 512]))
    rows.append(('verify+decode stream (reader, MAC, replay)',
                 N_FRAMES / (time.perf_counter() - t)))
    assert got == N_FRAMES
    forged = [f[:-1] + bytes([f[-1] ^ 1]) for f in frames[:5000]]
    t = time.perf_counter()
    for f in forged:
        host.feed(f)
    rows.append(('reject forged frames', len(forged) / (time.perf_counter() - t)))
    print('\n1. Codec (ODOM frames, %d B)' % (OVERHEAD + len(payload)))
    print(f'{"operation":46} {"frames/s":>12}')
    for name, rate in rows:
        print(f'{name:46} {rate:12,.0f}')
        RESULT_ROWS.append({'table': '1. codec, ODOM frames', 'case': name,
                            'frames/s': round(rate)})
    print(f'{"MAC speed-up of the key context":46} {rows[1][1] / rows[0][1]:11.2f}x')
    print(f'{"seal speed-up of the key context":46} {rows[3][1] / rows[2][1]:11.2f}x')


def budget_table():
    odom = OVERHEAD + 25
    keepalive = OVERHEAD
    velocity = OVERHEAD + 8
    print('\n2. What the airtime budget allows (CR 4/5; 240 B = E22, 58 B = E32 packets)')
    print(f'{"region":6} {"sub-band":32} {"SF/BW":>7} {"ODOM Hz":>8} {"paths/min":>10} '
          f'{"paths/min":>10} {"keepalive":>9} {"VELOCITY":>9}')
    print(f'{"":6} {"":32} {"":>7} {"(70 %)":>8} {"240 B":>10} {"58 B":>10} '
          f'{"% budget":>9} {"Hz (50%)":>9}')
    pts = [(0.1 * i, 0.0) for i in range(40)]
    for (region, _name), band in SUB_BANDS.items():
        for sf, bw in ((7, 125e3), (7, 250e3), (9, 125e3), (12, 125e3)):
            radio = RadioConfig(sf=sf, bw_hz=bw)
            b = DutyCycleBudget(band)
            toa_odom = time_on_air(odom, radio)
            per_path = {}
            for size in (240, 58):
                chunks = path_chunks(1, pts, 0.3, size)
                air = sum(time_on_air(OVERHEAD + len(c.encode()), radio) for c in chunks)
                ok = all(b.fits(time_on_air(OVERHEAD + len(c.encode()), radio))
                         for c in chunks)
                per_path[size] = 60.0 * band.duty_limit / air if ok else 0.0
            ka = time_on_air(keepalive, radio) / 0.45 / band.duty_limit * 100
            vel = b.sustained_rate_hz(time_on_air(velocity, radio)) * 0.5
            odom_hz = 0.7 * b.sustained_rate_hz(toa_odom)
            sfbw = f'{sf}/{bw / 1000:g}'
            print(f'{region:6} {band.label:32} {sfbw:>7} {odom_hz:8.3f} {per_path[240]:10.1f} '
                  f'{per_path[58]:10.1f} {ka:8.0f}% {vel:9.3f}')
            RESULT_ROWS.append({
                'table': '2. what the airtime budget allows', 'region': region,
                'sub-band': band.label, 'SF/BW': sfbw, 'ODOM Hz (70 %)': round(odom_hz, 3),
                'paths/min 240 B': round(per_path[240], 1),
                'paths/min 58 B': round(per_path[58], 1),
                'keepalive % budget': round(ka), 'VELOCITY Hz (50 %)': round(vel, 3)})
    print('  keepalive: one 11 B frame per 0.45 s while moving (deadman 1 s); > 100 % means')
    print('  the deadman cannot be fed continuously on that band/SF.')


def delivery_table():
    from aslam_sim.base_firmware.loopback import LinkLoopback
    print('\n3. Path delivery, 40 waypoints, sim time (mean / median / p90 over %d seeds)'
          % SEEDS)
    print(f'{"packet":7} {"link":24} {"mean s":>7} {"median":>7} {"p90":>7} {"ratio":>6} '
          f'{"retries":>8}')
    pts = [(0.2 * (i + 1), 0.75 + 0.2 * math.sin(i * 0.5)) for i in range(40)]
    for size in (240, 58):
        base_mean = None
        for label, loss, ber in (('loss-free (baseline)', 0.0, 0.0),
                                 ('30 % loss + BER 1e-4', 0.3, 1e-4)):
            times, retries = [], 0
            for seed in range(SEEDS):
                lb = LinkLoopback(KEY, loss=loss, ber=ber, max_packet=size, seed=seed)
                lb.run_until(lambda lb=lb: lb.host.link_up, 30)
                lb.run_until(lambda: False, SETTLE_S)
                path = lb.host.send_path(pts, 0.4, lb.now)
                lb.run_until(lambda p=path: p.state != m.PATH_SENDING, 60)
                if path.delivered_s is None:
                    times.append(math.inf)
                    continue
                times.append(path.delivered_s - path.started_s)
                retries += path.tries
            mean = statistics.mean(times)
            base_mean = base_mean or mean
            p90 = sorted(times)[int(0.9 * len(times))]
            print(f'{size:5d} B {label:24} {mean:7.2f} {statistics.median(times):7.2f} '
                  f'{p90:7.2f} {mean / base_mean:5.2f}x {retries / SEEDS:8.2f}')
            RESULT_ROWS.append({
                'table': f'3. path delivery, 40 waypoints, sim time ({SEEDS} seeds)',
                'packet': f'{size} B', 'link': label, 'mean s': round(mean, 2),
                'median s': round(statistics.median(times), 2), 'p90 s': round(p90, 2),
                'ratio': f'{mean / base_mean:.2f}x', 'retries': round(retries / SEEDS, 2)})


def main():
    t0 = time.monotonic()
    codec_table()
    budget_table()
    delivery_table()
    print(f'\n(bench took {time.monotonic() - t0:.1f} s)')
    from results import write as write_results
    write_results('bench_lora', RESULT_ROWS,
                  baseline={'codec': 'hmac.new() per frame, same run',
                            'path delivery': 'the loss-free link, same seeds (ratio 1.00x)'},
                  notes='Budget: CR 4/5, 240 B = E22 and 58 B = E32 packets; keepalive one '
                        '11 B frame per 0.45 s while moving (over 100 % = a 1 s deadman '
                        'cannot be fed on that band/SF). Delivery target: <= 3x loss-free.')
    return 0


if __name__ == '__main__':
    sys.exit(main())
