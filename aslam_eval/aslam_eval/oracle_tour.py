"""oracle_tour CLI: the oracle tour of one world, printed and written as oracle.json + oracle.png.

    oracle_tour --world paper_corridor [--start X Y YAW] [--out DIR] [--no-cache]

W is a built-in world or a nav2 map YAML. Bad input (unknown world, unreadable map, a start
on a wall or off the map) exits with code 2 and one line naming it.
"""

import argparse
from dataclasses import asdict
import json
import pathlib
import sys
import time

import numpy as np

from aslam_eval import oracle
from aslam_sim.world import World, WorldError


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        print(f'oracle_tour: {message}', file=sys.stderr)
        raise SystemExit(2)


def parse_args(argv):
    p = _Parser(prog='oracle_tour', description=__doc__.splitlines()[0])
    p.add_argument('--world', required=True, help='built-in world name or nav2 map YAML')
    p.add_argument('--start', nargs=3, type=float, metavar=('X', 'Y', 'YAW'),
                   help="start pose [m, m, rad] (default: the world's own)")
    p.add_argument('--out', default='.', help='directory for oracle.json and oracle.png')
    p.add_argument('--no-cache', action='store_true', help='compute even if cached')
    return p.parse_args(argv)


def plot_tour(png_path, world, start, tour):
    """Draw the true map, the tour's path, the viewpoints in visiting order and the start."""
    import matplotlib
    matplotlib.use('Agg')
    from matplotlib import pyplot as plt

    x0, x1, y0, y1 = world.bounds()
    aspect = (y1 - y0) / max(x1 - x0, 1e-9)
    fig, ax = plt.subplots(figsize=(10, max(3.0, min(10.0, 10 * aspect)) + 0.8))
    img = np.where(world.occupied, 0.0, 1.0)
    img[world.glass] = 0.6
    ax.imshow(img, cmap='gray', vmin=0, vmax=1, origin='lower', interpolation='nearest',
              extent=(x0, x1, y0, y1))
    if tour.path_xy:
        xy = np.asarray(tour.path_xy)
        ax.plot(xy[:, 0], xy[:, 1], color='tab:blue', lw=1.3, label='tour')
    for rank, i in enumerate(tour.order, 1):
        vx, vy = tour.viewpoints[i]
        ax.plot(vx, vy, 'o', ms=6, color='tab:red')
        ax.annotate(str(rank), (vx, vy), textcoords='offset points', xytext=(3, 3),
                    fontsize=7, color='tab:red')
    ax.plot(start[0], start[1], '*', ms=13, color='gold', mec='k', label='start')
    ax.set_aspect('equal')
    ax.set_xlabel('x [m]')
    ax.set_ylabel('y [m]')
    ax.legend(loc='best', fontsize=7)
    ax.set_title(f'{world.name}: oracle tour {tour.length_m:.1f} m, {len(tour.viewpoints)} '
                 f'viewpoints, {tour.seen_pct:.2f} % of the reachable free space seen',
                 fontsize=9)
    fig.tight_layout()
    fig.savefig(png_path, dpi=110)
    plt.close(fig)


def main(argv=None):
    args = parse_args(sys.argv[1:] if argv is None else argv)
    try:
        world = World.load(args.world)
    except (WorldError, OSError) as exc:
        print(f'oracle_tour: --world {args.world}: {exc}', file=sys.stderr)
        return 2
    start = tuple(args.start) if args.start else tuple(world.start_pose)
    if bool(world.is_occupied_at(start[0], start[1])):
        print(f'oracle_tour: --start {start[0]:g} {start[1]:g}: on a wall or off the map of '
              f'{world.name}', file=sys.stderr)
        return 2
    out = pathlib.Path(args.out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        print(f'oracle_tour: --out {out}: {exc}', file=sys.stderr)
        return 2
    t0 = time.perf_counter()
    tour = oracle.oracle_tour(world, start, use_cache=not args.no_cache,
                              progress=lambda line: print(f'oracle_tour: {line}', flush=True))
    wall_s = time.perf_counter() - t0
    print(f'oracle_tour: {world.name}: {tour.length_m:.2f} m over {len(tour.viewpoints)} '
          f'viewpoints (nearest-neighbour order {tour.nn_length_m:.2f} m), '
          f'{tour.seen_pct:.2f} % of the reachable free space seen, computed in '
          f'{tour.compute_s:.2f} s' + (' (cached)' if wall_s < 0.5 * tour.compute_s else ''))
    for rank, i in enumerate(tour.order, 1):
        vx, vy = tour.viewpoints[i]
        print(f'  {rank:3d}  ({vx:8.3f}, {vy:8.3f})')
    record = {'world': world.name, 'world_arg': args.world, 'start_pose': list(start),
              'sensor': asdict(oracle.SensorModel()),
              'cache_key': oracle.cache_key(world, start), **asdict(tour)}
    (out / 'oracle.json').write_text(json.dumps(record, indent=1) + '\n')
    plot_tour(out / 'oracle.png', world, start, tour)
    print(f'oracle_tour: wrote {out / "oracle.json"} and {out / "oracle.png"}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
