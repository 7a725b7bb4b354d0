"""The standard suite and the smoke suite: which worlds, strategies and seeds a sweep runs.

standard: every map YAML in <shared>/data/maps (the real building maps of SOURCES.md) and 100
generated worlds (seeds 1001–1100, the kinds office, warehouse, hall, mixed in turn, every
tenth with 3 walking people) × the strategies paper, nearest, explore_lite, info_gain and
aslam, seed 0, with full SLAM (a sweep uses the ground-truth pose only with
--ground-truth-pose, and every row's pose_source says which was used).
smoke: 10 small generated worlds (12 × 10 m, one of them with a walking person) × paper and
nearest, for the tests and ``bench_explore --smoke``.

<shared> is --shared, else $ASLAM_SHARED, else the ``shared`` folder beside the repository.

    python -m aslam_eval.suite [--suite standard|smoke] [--shared DIR]    # list it
"""

import argparse
from dataclasses import dataclass
import os
import pathlib
import sys

from aslam_eval.sweeps.jobs import GEN_KINDS

STRATEGIES = ('paper', 'nearest', 'explore_lite', 'info_gain', 'aslam')
GENERATED = 100
GENERATED_SEED0 = 1001
PEOPLE_EVERY = 10          # every tenth generated world has walking people
PEOPLE = 3
MAX_ITERATIONS = 60
SMOKE_WORLDS = 10
SMOKE_SIZE_M = (12, 10)
SMOKE_STRATEGIES = ('paper', 'nearest')
SMOKE_MAX_ITERATIONS = 4


@dataclass(frozen=True)
class Suite:
    """A named set of world specs × strategies × seeds, with the iteration limit it uses."""

    name: str
    worlds: tuple
    strategies: tuple
    seeds: tuple
    max_iterations: int


def repository_root():
    """Return the source checkout: the first folder up from here or cwd with aslam_msgs/."""
    for start in (pathlib.Path(__file__).resolve(), pathlib.Path.cwd().resolve()):
        for folder in start.parents if start.is_file() else (start, *start.parents):
            if (folder / 'aslam_msgs' / 'package.xml').is_file():
                return folder
    return pathlib.Path.cwd()


def shared_dir(explicit=None):
    """Return the shared folder: explicit, else $ASLAM_SHARED, else <repo>/../shared."""
    if explicit:
        return pathlib.Path(explicit)
    if os.environ.get('ASLAM_SHARED'):
        return pathlib.Path(os.environ['ASLAM_SHARED'])
    return repository_root().parent / 'shared'


def shared_maps(shared):
    """Return the map YAML paths in <shared>/data/maps, sorted; ValueError if there are none."""
    maps = sorted((pathlib.Path(shared) / 'data' / 'maps').glob('*.yaml'))
    if not maps:
        raise ValueError(f'{pathlib.Path(shared) / "data" / "maps"}: no map YAML files '
                         f'(give --shared DIR or set ASLAM_SHARED)')
    return [str(p) for p in maps]


def generated_worlds(count=GENERATED, seed0=GENERATED_SEED0, size_m=None, people_every=None,
                     people=PEOPLE):
    """Return gen: specs: kinds in turn, seeds seed0…, people on every people_every-th."""
    size = f':{size_m[0]:g}x{size_m[1]:g}' if size_m else ''
    specs = []
    for i in range(count):
        spec = f'gen:{GEN_KINDS[i % len(GEN_KINDS)]}:{seed0 + i}{size}'
        if people_every and i % people_every == people_every - 1:
            spec += f'@people={people}'
        specs.append(spec)
    return specs


def standard(shared=None):
    """Return the standard suite (shared maps + 100 generated worlds × 4 strategies)."""
    worlds = shared_maps(shared_dir(shared)) + generated_worlds(people_every=PEOPLE_EVERY)
    return Suite('standard', tuple(worlds), STRATEGIES, (0,), MAX_ITERATIONS)


def smoke(shared=None):
    """Return the smoke suite (10 small generated worlds × paper, nearest)."""
    worlds = generated_worlds(SMOKE_WORLDS, seed0=1, size_m=SMOKE_SIZE_M,
                              people_every=SMOKE_WORLDS, people=1)
    return Suite('smoke', tuple(worlds), SMOKE_STRATEGIES, (0,), SMOKE_MAX_ITERATIONS)


SUITES = {'standard': standard, 'smoke': smoke}


def get(name, shared=None):
    """Return the suite called name; ValueError for an unknown name or missing maps."""
    if name not in SUITES:
        raise ValueError(f'--suite {name!r}: one of {", ".join(SUITES)}')
    return SUITES[name](shared)


def main(argv=None):
    p = argparse.ArgumentParser(description='List a sweep suite: its worlds, strategies, '
                                            'seeds.')
    p.add_argument('--suite', default='standard', choices=sorted(SUITES))
    p.add_argument('--shared', help='the shared folder (default $ASLAM_SHARED or ../shared)')
    args = p.parse_args(argv)
    try:
        suite = get(args.suite, args.shared)
    except ValueError as exc:
        print(f'suite: {exc}', file=sys.stderr)
        return 2
    print(f'{suite.name}: {len(suite.worlds)} worlds × {len(suite.strategies)} strategies '
          f'({" ".join(suite.strategies)}) × seeds {" ".join(map(str, suite.seeds))}, '
          f'max_iterations {suite.max_iterations}')
    for world in suite.worlds:
        print(world)
    return 0


if __name__ == '__main__':
    sys.exit(main())
