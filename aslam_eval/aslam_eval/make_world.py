"""make_world: write a generated building (office, warehouse, hall, mixed) as a nav2 map.

    make_world --kind office --seed 7 --out worlds/ [--size 30 20] [--name NAME] [--png]

Prints the YAML path, then one summary line. Bad options exit with code 2 and one line.
"""

import argparse
import pathlib
import sys
import time

from aslam_eval import worldgen
from aslam_eval.worldgen import preview


class _OneLineParser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line on stderr and exit code 2."""

    def error(self, message):
        self.exit(2, f'{self.prog}: error: {message}\n')


def parse_args(argv):
    p = _OneLineParser(prog='make_world', description=__doc__.split('\n')[0])
    p.add_argument('--kind', required=True, choices=sorted(worldgen.KINDS),
                   help='what to build')
    p.add_argument('--seed', required=True, type=int, help='random seed (>= 0)')
    p.add_argument('--out', required=True, type=pathlib.Path, help='output directory')
    p.add_argument('--size', nargs=2, type=float, metavar=('W', 'H'),
                   help='width and height in m (10 x 10 .. 80 x 60; default: drawn by seed)')
    p.add_argument('--name', help='file name without suffix (default: <kind>_<seed>)')
    p.add_argument('--png', action='store_true', help='also write a PNG preview beside it')
    options = p.parse_args(argv)
    if options.seed < 0:
        p.error(f'argument --seed: must be >= 0, got {options.seed}')
    if options.name is not None and (not options.name or '/' in options.name):
        p.error(f'argument --name: must be a plain file name, got {options.name!r}')
    return options


def summary(world, yaml_path, elapsed_s):
    """Return the one-line description printed after the YAML path."""
    m = world.meta
    x, y, yaw = world.start_pose
    return (f'{m["kind"]} seed {m["seed"]}: {m["size_m"][0]:g} x {m["size_m"][1]:g} m, '
            f'free {m["free_m2"]:g} m2, {m["rooms"]} rooms, {m["corridors"]} corridors, '
            f'{m["halls"]} halls, {m["doors"]} doors, glass {m["glass_cells"]} cells, '
            f'start ({x:.2f}, {y:.2f}, {yaw:.2f}), {elapsed_s:.2f} s')


def main(args=None):
    options = parse_args(sys.argv[1:] if args is None else args)
    t0 = time.monotonic()
    try:
        world = worldgen.generate(options.kind, options.seed, options.size)
    except worldgen.WorldGenError as exc:
        print(f'make_world: error: {exc}', file=sys.stderr)
        return 2
    name = options.name or f'{options.kind}_{options.seed}'
    try:
        yaml_path = worldgen.write(world, options.out, name)
        if options.png:
            preview.write_png(world, pathlib.Path(yaml_path).with_suffix('.png'))
    except OSError as exc:
        print(f'make_world: error: --out {options.out}: {exc.strerror or exc}', file=sys.stderr)
        return 2
    print(yaml_path)
    print(summary(world, yaml_path, time.monotonic() - t0))
    return 0


if __name__ == '__main__':
    sys.exit(main())
