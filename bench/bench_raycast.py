"""Ray-casting throughput: vectorised grid traversal vs a naive per-beam Python loop.

Both cast the same 720-beam, 12 m scans from the same random poses in paper_corridor (and a
real map), measured in this run; the table also checks that they agree beam for beam.
Target: >= 200 scans/s on one core (10x a 20 Hz device). Run: python bench/bench_raycast.py
"""

import argparse
import math
import pathlib
import time

import numpy as np
from results import write as write_results

from aslam_sim.raycast import Scanner, cast_rays, cast_rays_naive
from aslam_sim.world import World

ROOT = pathlib.Path(__file__).resolve().parent.parent
N_BEAMS = 720
RANGE_M = 12.0


def random_poses(world, n, seed):
    rng = np.random.default_rng(seed)
    cells = np.argwhere(world.reachable_mask(world.start_pose[:2], 0.25))
    picks = cells[rng.integers(len(cells), size=n)]
    xs, ys = world.cell_center(picks[:, 1], picks[:, 0])
    jitter = rng.uniform(-0.02, 0.02, size=(2, n))
    return list(zip(xs + jitter[0], ys + jitter[1], rng.uniform(-math.pi, math.pi, n)))


def scans_per_s(cast, world, poses, angles):
    t0 = time.perf_counter()
    out = [cast(world, x, y, angles + yaw, RANGE_M) for x, y, yaw in poses]
    return len(poses) / (time.perf_counter() - t0), out


def agreement(fast, slow):
    """Return (share of beams with the same hit / no-hit, max |difference| of hits in m)."""
    same, total, worst = 0, 0, 0.0
    for a, b in zip(fast, slow):
        fa, fb = np.isfinite(a), np.isfinite(b)
        same += int((fa == fb).sum())
        total += a.size
        both = fa & fb
        if both.any():
            worst = max(worst, float(np.abs(a[both] - b[both]).max()))
    return same / total, worst


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--scans', type=int, default=200, help='vectorised scans per world')
    parser.add_argument('--naive-scans', type=int, default=5, help='naive scans per world')
    args = parser.parse_args()
    angles = -math.pi + np.arange(N_BEAMS) * (2 * math.pi / N_BEAMS)
    worlds = [World.builtin('paper_corridor')]
    warehouse = ROOT.parent / 'shared' / 'data' / 'maps' / 'warehouse.yaml'
    if warehouse.is_file():
        worlds.append(World.load(warehouse))
    rows = []
    for world in worlds:
        poses = random_poses(world, args.scans, seed=1)
        cast_rays(world, *poses[0][:2], angles, RANGE_M)           # warm the code cache
        fast_rate, fast = scans_per_s(cast_rays, world, poses, angles)
        slow_rate, slow = scans_per_s(cast_rays_naive, world, poses[:args.naive_scans], angles)
        same, worst = agreement(fast[:args.naive_scans], slow)
        rows.append((world.name, 'naive per-beam loop (baseline)', slow_rate, '', ''))
        rows.append((world.name, 'vectorised traversal', fast_rate,
                     f'{fast_rate / slow_rate:.0f}x', f'{same:.4%} / {worst:.1e} m'))
        scanner = Scanner(world, n_beams=N_BEAMS, range_max_m=RANGE_M, noise_std_m=0.01,
                          dropout_prob=0.01, glass_transmit_prob=0.5, seed=2)
        t0 = time.perf_counter()
        for x, y, yaw in poses:
            scanner.scan(x, y, yaw)
        rows.append((world.name, 'Scanner.scan (noise, dropout, glass)',
                     len(poses) / (time.perf_counter() - t0), '', ''))
    print(f'ray casting: {N_BEAMS} beams/scan, {RANGE_M:g} m range, one core '
          f'(target >= 200 scans/s)')
    header = ('world', 'method', 'scans/s', 'speed-up', 'agree (hit/no-hit, max diff)')
    widths = (16, 38, 10, 9, 28)
    print('  '.join(h.ljust(w) for h, w in zip(header, widths)))
    print('  '.join('-' * w for w in widths))
    for name, method, rate, speedup, agree in rows:
        print('  '.join([name.ljust(widths[0]), method.ljust(widths[1]),
                         f'{rate:10.1f}', speedup.rjust(widths[3]), agree]))
    write_results('bench_raycast', [dict(zip(header, (n, m, round(r, 1), s, a)))
                                    for n, m, r, s, a in rows],
                  baseline={'naive per-beam loop': 'cast_rays_naive, same poses, same run'},
                  notes=f'{N_BEAMS} beams per scan, {RANGE_M:g} m range, one core; '
                        'target >= 200 scans/s.')


if __name__ == '__main__':
    main()
