"""Ray-casting time per scan: naive loop vs numpy (every crossing, skipping) vs compiled.

Four implementations cast the same 720-beam, 30 m scans (explore_batch's LiDAR: the sim's
scan_range_max_m) from the same random poses in the built-in worlds, a generated office and
a real map: ``cast_rays_naive`` (a per-beam Python loop, no glass), ``cast_rays(...,
skip_empty=False, compiled=False)`` (numpy: every x / y line crossing enumerated),
``cast_rays(..., compiled=False)`` (numpy, empty space skipped on the distance transform
first) and ``cast_rays`` (the default: the same traversal compiled with numba,
raycast_kernel). Times are CPU time per scan (robust on a shared machine), compile time
excluded (one warm-up scan). The table checks the results beam for beam against the numpy
full enumeration with glass on (same hits, max |range difference|, same glass draws: the
generators end in the same state) and the default against naive (no glass: naive is the
reference traversal).

    python bench/bench_raycast.py [--scans 200] [--naive-scans 5]
"""

import argparse
import math
import pathlib
import time

import numpy as np
from results import write as write_results

from aslam_sim.raycast import cast_rays, cast_rays_naive
from aslam_sim.world import World

ROOT = pathlib.Path(__file__).resolve().parent.parent
N_BEAMS = 720
RANGE_M = 30.0
GLASS_P = 0.5


def random_poses(world, n, seed):
    rng = np.random.default_rng(seed)
    cells = np.argwhere(world.reachable_mask(world.start_pose[:2], 0.25))
    picks = cells[rng.integers(len(cells), size=n)]
    xs, ys = world.cell_center(picks[:, 1], picks[:, 0])
    jitter = rng.uniform(-0.02, 0.02, size=(2, n))
    return list(zip(xs + jitter[0], ys + jitter[1], rng.uniform(-math.pi, math.pi, n)))


def timed(cast, poses, angles):
    """Return (CPU ms per scan, [ranges], end states of the per-pose generators)."""
    out, states = [], []
    t0 = time.process_time()
    for i, (x, y, yaw) in enumerate(poses):
        rng = np.random.default_rng(i)
        out.append(cast(x, y, angles + yaw, rng))
        states.append(rng.random())
    return (time.process_time() - t0) * 1e3 / len(poses), out, states


def agreement(a_list, b_list):
    """Return (share of beams with the same hit / no-hit, max |difference| of hits in m)."""
    same, total, worst = 0, 0, 0.0
    for a, b in zip(a_list, b_list):
        fa, fb = np.isfinite(a), np.isfinite(b)
        same += int((fa == fb).sum())
        total += a.size
        both = fa & fb
        if both.any():
            worst = max(worst, float(np.abs(a[both] - b[both]).max()))
    return same / total, worst


def worlds():
    out = [World.load('paper_corridor'), World.load('small_rooms')]
    try:
        from aslam_eval.worldgen import generate
    except ImportError:
        pass
    else:
        out.append(generate('office', 0))
    warehouse = ROOT.parent / 'shared' / 'data' / 'maps' / 'warehouse.yaml'
    if warehouse.is_file():
        out.append(World.load(warehouse))
    return out


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--scans', type=int, default=200, help='scans per world')
    parser.add_argument('--naive-scans', type=int, default=5, help='naive scans per world')
    args = parser.parse_args()
    angles = -math.pi + np.arange(N_BEAMS) * (2 * math.pi / N_BEAMS)
    rows = []
    for world in worlds():
        poses = random_poses(world, args.scans, seed=1)
        cast_rays(world, *poses[0][:2], angles, RANGE_M)           # the cached maps

        def new(x, y, a, rng, glass=GLASS_P, world=world):
            return cast_rays(world, x, y, a, RANGE_M, glass, rng)

        def skipping(x, y, a, rng, world=world):
            return cast_rays(world, x, y, a, RANGE_M, GLASS_P, rng, compiled=False)

        def previous(x, y, a, rng, world=world):
            return cast_rays(world, x, y, a, RANGE_M, GLASS_P, rng, skip_empty=False,
                             compiled=False)

        def naive_cast(x, y, a, rng, world=world):
            return cast_rays_naive(world, x, y, a, RANGE_M)

        naive_ms, naive, _ = timed(naive_cast, poses[:args.naive_scans], angles)
        prev_ms, prev, prev_states = timed(previous, poses, angles)
        skip_ms, skipped, skip_states = timed(skipping, poses, angles)
        new_ms, fast, new_states = timed(new, poses, angles)
        same_s, worst_s = agreement(skipped, prev)
        same, worst = agreement(fast, prev)
        _, no_glass, _ = timed(lambda x, y, a, rng: new(x, y, a, rng, 0.0),
                               poses[:args.naive_scans], angles)
        same_n, worst_n = agreement(no_glass, naive)
        draws = 'same' if new_states == prev_states else 'DIFFERENT'
        draws_s = 'same' if skip_states == prev_states else 'DIFFERENT'
        name = world.name
        rows.append({'world': name, 'method': 'naive per-beam loop', 'ms/scan': round(naive_ms, 2),
                     'speed-up': '', 'agree': ''})
        rows.append({'world': name, 'method': 'numpy: every crossing',
                     'ms/scan': round(prev_ms, 2), 'speed-up': f'{naive_ms / prev_ms:.0f}x',
                     'agree': ''})
        rows.append({'world': name, 'method': 'numpy: skip empty space',
                     'ms/scan': round(skip_ms, 2),
                     'speed-up': f'{prev_ms / skip_ms:.2f}x vs every crossing',
                     'agree': f'vs every crossing {same_s:.4%} / {worst_s:.1e} m, '
                              f'draws {draws_s}'})
        rows.append({'world': name, 'method': 'compiled (default)',
                     'ms/scan': round(new_ms, 2),
                     'speed-up': f'{skip_ms / new_ms:.1f}x vs numpy skip, '
                                 f'{naive_ms / new_ms:.0f}x vs naive',
                     'agree': f'vs every crossing {same:.4%} / {worst:.1e} m, draws {draws}; '
                              f'vs naive {same_n:.4%} / {worst_n:.1e} m'})
    print(f'ray casting: {N_BEAMS} beams/scan, {RANGE_M:g} m range, glass p {GLASS_P}, one '
          'core, CPU ms per scan')
    keys = list(rows[0])
    widths = {k: max(len(k), *(len(str(r[k])) for r in rows)) for k in keys}
    print('  '.join(k.ljust(widths[k]) for k in keys))
    for r in rows:
        print('  '.join(str(r[k]).ljust(widths[k]) for k in keys))
    write_results('bench_raycast', rows,
                  baseline={'every crossing': 'cast_rays(skip_empty=False, compiled=False), '
                                            'same poses, same run',
                            'naive': 'cast_rays_naive, first poses, same run'},
                  notes=f'{N_BEAMS} beams per scan, {RANGE_M:g} m range, glass transmission '
                        f'{GLASS_P}, CPU time on one core; agree = share of beams with the '
                        'same hit / no-hit, max |range difference| of hits. The compiled '
                        'kernel is timed after a warm-up scan (its one-off compile, cached '
                        'on disk, is not in the figure).')


if __name__ == '__main__':
    main()
