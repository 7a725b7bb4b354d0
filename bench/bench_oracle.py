"""Oracle tour on every built-in world, every shared map and an 80 m x 60 m office.

Run: ``python bench/bench_oracle.py [--worlds NAME_OR_YAML ...] [--no-big]``. One row per
world: size, reachable free cells, the oracle's viewpoints, tour length, share of the
reachable free space seen, wall and CPU time, and the grids it worked on. The baseline is in
the same run: the tour over the same viewpoints in nearest-neighbour order, before 2-opt and
Or-opt and the viewpoint moves ("NN tour m"). Caching is off: every figure is computed here.
"""

import argparse
import pathlib
import sys
import time

from results import write as write_results

ROOT = pathlib.Path(__file__).resolve().parent.parent
MAPS = ROOT.parent / 'shared' / 'data' / 'maps'


def office_80x60():
    """Return a synthetic 80 m x 60 m office: 6 x 5 blocks of 4 rooms off a corridor grid."""
    from aslam_sim.world import World
    from aslam_sim.worlds import Canvas

    c = Canvas(-0.2, 80.2, -0.2, 60.2)
    c.free(0.0, 80.0, 0.0, 60.0)
    wall, door = 0.15, 1.0
    for bx in range(6):                 # blocks 11.3 m x 9 m between 2 m corridors
        for by in range(5):
            x0, y0 = 2.0 + bx * 13.0, 2.0 + by * 11.6
            x1, y1 = x0 + 11.0, y0 + 9.6
            c.wall(x0, x1, y0, y0 + wall)
            c.wall(x0, x1, y1 - wall, y1)
            c.wall(x0, x0 + wall, y0, y1)
            c.wall(x1 - wall, x1, y0, y1)
            xm, ym = (x0 + x1) / 2, (y0 + y1) / 2
            c.wall(xm - wall / 2, xm + wall / 2, y0, y1)
            c.wall(x0, x1, ym - wall / 2, ym + wall / 2)
            for rx in (x0 + 1.5, xm + 1.5):       # one door per room to the corridor
                c.free(rx, rx + door, y0 - 0.1, y0 + wall + 0.1)
                c.free(rx, rx + door, y1 - wall - 0.1, y1 + 0.1)
            if (bx + by) % 3 == 0:                # a glass partition in some blocks
                c.wall(xm + 1.0, x1 - 1.0, ym - wall / 2, ym + wall / 2, glass=True)
    spec = c.spec(start_pose=(1.0, 1.0, 0.0), aoi=(0.0, 80.0, 0.0, 60.0))
    return World(spec.occupied, spec.resolution, spec.origin_xy, spec.start_pose, spec.aoi,
                 spec.glass, 'office_80x60')


def worlds(names, big):
    from aslam_sim.world import World
    from aslam_sim.worlds import BUILTIN

    for name in names or (sorted(BUILTIN) + sorted(str(p) for p in MAPS.glob('*.yaml'))):
        yield World.load(name)
    if big and not names:
        yield office_80x60()


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--worlds', nargs='+', help='built-in names or map YAML paths')
    p.add_argument('--no-big', action='store_true', help='skip the 80 m x 60 m office')
    args = p.parse_args(sys.argv[1:] if argv is None else argv)
    from aslam_eval import oracle

    rows = []
    header = (f"{'world':<18} {'size m':>11} {'reach cells':>11} {'views':>5} {'tour m':>8} "
              f"{'NN tour m':>9} {'gain':>6} {'seen %':>7} {'vis. %':>7} {'wall s':>7} "
              f"{'CPU s':>6} {'grids (cover/path/cand m)':>26}")
    print(header)
    print('-' * len(header))
    for world in worlds(args.worlds, not args.no_big):
        x0, x1, y0, y1 = world.bounds()
        t0 = time.perf_counter()
        name = world.name
        tour = oracle.compute_oracle_tour(
            world, progress=lambda line, name=name: print(f'  [{name}] {line}',
                                                          file=sys.stderr, flush=True))
        wall_s = time.perf_counter() - t0
        s = tour.stats
        gain = 100.0 * (1.0 - tour.length_m / tour.nn_length_m) if tour.nn_length_m else 0.0
        row = {'world': world.name, 'size m': f'{x1 - x0:.1f} x {y1 - y0:.1f}',
               'resolution m': world.resolution, 'reachable cells': s.get('reachable_cells'),
               'viewpoints': len(tour.viewpoints), 'tour m': tour.length_m,
               'NN tour m': tour.nn_length_m, 'gain over NN %': round(gain, 1),
               'seen %': tour.seen_pct, 'visible %': s.get('visible_pct'),
               'wall s': round(wall_s, 2),
               'CPU s': s.get('cpu_s'), 'candidates': s.get('candidates'),
               'grids m (cover/path/candidates)':
                   f"{s.get('coverage_cell_m', 0):.2f}/{s.get('path_cell_m', 0):.2f}/"
                   f"{s.get('candidate_spacing_m', 0):.2f}"}
        rows.append(row)
        print(f"{row['world']:<18} {row['size m']:>11} {row['reachable cells']:>11} "
              f"{row['viewpoints']:>5} {row['tour m']:>8.1f} {row['NN tour m']:>9.1f} "
              f"{row['gain over NN %']:>5.1f}% {row['seen %']:>7.2f} {row['visible %']:>7.2f} "
              f"{row['wall s']:>7.2f} "
              f"{row['CPU s']:>6.2f} {row['grids m (cover/path/candidates)']:>26}", flush=True)
    notes = ("Oracle tour from each world's start pose, LD-OEM model (30 m, 360°, glass "
             'opaque, no-return beams see 4 m), robot radius 0.25 m + 0.04 m margin, '
             '99 % of the reachable free space, or of the share any standable place sees '
             '("visible %") when doors too narrow for the robot hide some. "NN tour m" is the '
             'baseline: the greedy viewpoints in nearest-neighbour order, before 2-opt, '
             'Or-opt and viewpoint moves ("gain"). Wall time '
             "depends on the machine's load; CPU s is this process's CPU time.")
    write_results('bench_oracle', rows, {'NN tour m': 'nearest-neighbour order, same run'},
                  notes)
    return 0


if __name__ == '__main__':
    sys.exit(main())
