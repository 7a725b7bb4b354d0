"""Turn world specs × strategies × seeds into run_job job dicts, one run directory each.

A world spec is a built-in world name (``paper_corridor``), a nav2 map YAML path, or a
generated world ``gen:KIND:SEED[:WxH]`` (kind office, warehouse, hall or mixed; optional size
in metres). Any spec may end with ``@people=N`` to give that world its own number of walking
people. Generated worlds are written once, by the parent, into ``OUT/worlds/`` before any job
runs, so every job on that world reads the same files.
"""

from dataclasses import dataclass
import math
import pathlib
import re
import time

GEN_KINDS = ('office', 'warehouse', 'hall', 'mixed')
BUDGETS = ('fixed', 'area')
# --budget area: a world's run limits grow with its reachable free area A (m²):
# max_iterations = max(the sweep's, A / M2_PER_ITERATION), max_sim_s = max(the sweep's or
# run_job's default, SIM_S_PER_M2 * A). About twice what exploration took on the suite's
# finished runs (16-46 m² per iteration and 1.3-1.8 sim s per m² on buildings over 150 m²),
# so a big floor ends by exploring, not by a limit sized for the paper's corridor.
M2_PER_ITERATION = 10.0
SIM_S_PER_M2 = 3.0
_GEN = re.compile(r'^gen:([a-z]+):(\d+)(?::(\d+(?:\.\d+)?)x(\d+(?:\.\d+)?))?$')
_PEOPLE = re.compile(r'^(.*)@people=(\d+)$')


@dataclass(frozen=True)
class WorldSpec:
    """One parsed world spec: what to build or load, and its per-world options."""

    text: str                 # the spec as given (the key rows are grouped by)
    kind: str                 # 'builtin', 'yaml' or 'gen'
    name: str                 # built-in name, YAML path, or generator kind
    seed: int | None = None   # generator seed
    size_m: tuple | None = None   # generator (width, height) in metres
    people: int | None = None     # None: the sweep's --people

    @property
    def label(self):
        """Return a short file-name-safe label: the built-in name, YAML stem or gen-kind-seed."""
        if self.kind == 'yaml':
            return pathlib.Path(self.name).stem
        if self.kind == 'gen':
            size = f'-{self.size_m[0]:g}x{self.size_m[1]:g}' if self.size_m else ''
            return f'{self.name}-{self.seed}{size}'
        return self.name


def parse_world(text, builtin_names):
    """Parse one world spec; raise ValueError with a one-line reason when it is not one."""
    spec = text.strip()
    people = None
    m = _PEOPLE.match(spec)
    if m:
        spec, people = m.group(1), int(m.group(2))
    if spec.startswith('gen:'):
        g = _GEN.match(spec)
        if not g:
            raise ValueError(f'world {text!r}: expected gen:KIND:SEED or gen:KIND:SEED:WxH')
        kind = g.group(1)
        if kind not in GEN_KINDS:
            raise ValueError(f'world {text!r}: kind must be one of {", ".join(GEN_KINDS)}')
        size = (float(g.group(3)), float(g.group(4))) if g.group(3) else None
        return WorldSpec(text, 'gen', kind, int(g.group(2)), size, people)
    if spec.endswith(('.yaml', '.yml')):
        path = pathlib.Path(spec).expanduser()
        if not path.is_file():
            raise ValueError(f'world {text!r}: no such map YAML')
        return WorldSpec(text, 'yaml', str(path.resolve()), people=people)
    if spec in builtin_names:
        return WorldSpec(text, 'builtin', spec, people=people)
    raise ValueError(f'world {text!r}: not a built-in world ({", ".join(sorted(builtin_names))}),'
                     f' a map YAML or gen:KIND:SEED')


def unique_labels(specs):
    """Return {spec.text: label}, adding -2, -3 … where two specs would share a label."""
    labels, seen = {}, {}
    for spec in specs:
        base = spec.label
        seen[base] = seen.get(base, 0) + 1
        labels[spec.text] = base if seen[base] == 1 else f'{base}-{seen[base]}'
    return labels


def prepare_worlds(specs, out_dir, generate, write, progress=None):
    """Generate the gen: worlds into out_dir/worlds once; return {spec.text: run_job world}.

    generate(kind, seed, size) and write(world, out_dir, name) are worldgen's functions; a
    world already written there (a resumed sweep) is reused, not generated again.
    progress(text) is called once per world generated.
    """
    worlds_dir = pathlib.Path(out_dir) / 'worlds'
    resolved = {}
    for spec in specs:
        if spec.kind != 'gen':
            resolved[spec.text] = spec.name
            continue
        name = spec.label
        existing = worlds_dir / f'{name}.yaml'
        if existing.is_file():
            resolved[spec.text] = str(existing)
            continue
        worlds_dir.mkdir(parents=True, exist_ok=True)
        t0 = time.monotonic()
        world = generate(spec.name, spec.seed, size=spec.size_m)
        resolved[spec.text] = str(write(world, str(worlds_dir), name))
        if progress:
            progress(f'{spec.text} -> {resolved[spec.text]} ({time.monotonic() - t0:.1f} s)')
    return resolved


@dataclass(frozen=True)
class Job:
    """One run of the sweep: its id, the spec it came from, and the dict run_job takes."""

    id: str
    world_spec: str
    world_label: str
    job: dict

    @property
    def run_dir(self):
        return pathlib.Path(self.job['out'])

    def done(self):
        """Return True when this run's report.json exists (what --resume skips)."""
        return (self.run_dir / 'report.json').is_file()


def reachable_area_m2(world_arg, start=None):
    """Return the reachable free area (m²) of run_job's world argument from its start."""
    from aslam_bringup import scenario as scenarios
    from aslam_sim.metrics import reachable_free_mask
    sc, world = scenarios.resolve(world_arg, start)
    return float(reachable_free_mask(world, sc.start_pose[:2]).sum()) * world.resolution ** 2


def area_budget(area_m2, max_iterations, max_sim_s=None):
    """Return (max_iterations, max_sim_s) of --budget area for a world of area_m2 (above)."""
    from aslam_bringup import demo
    if max_sim_s is None:
        d = demo.parse_args([])
        max_sim_s = d.timeout * d.speed           # run_job's default
    return (max(int(max_iterations), math.ceil(area_m2 / M2_PER_ITERATION)),
            max(float(max_sim_s), round(SIM_S_PER_M2 * area_m2, 1)))


def expand(specs, strategies, seeds, out_dir, *, worlds, max_iterations, people=0,
           ground_truth_pose=False, max_sim_s=None, start=None, budget='fixed'):
    """Return every Job of specs × strategies × seeds, in that order.

    worlds: {spec.text: what run_job's ``world`` gets} (from prepare_worlds); runs go to
    out_dir/runs/<world label>/<strategy>-s<seed>. budget 'area' raises each world's
    max_iterations and max_sim_s with its reachable area (area_budget); a world that cannot
    be run keeps the fixed ones, and its runs end as rows that say why.
    """
    if budget not in BUDGETS:
        raise ValueError(f'budget {budget!r}: not one of {", ".join(BUDGETS)}')
    labels = unique_labels(specs)
    runs = pathlib.Path(out_dir) / 'runs'
    jobs = []
    base_iterations, base_sim_s = max_iterations, max_sim_s
    for spec in specs:
        max_iterations, max_sim_s = base_iterations, base_sim_s
        if budget == 'area':
            try:
                area_m2 = reachable_area_m2(worlds[spec.text], start)
            except (ValueError, OSError):
                pass    # a bad world (no room for the robot, a broken map): its run says so
            else:
                max_iterations, max_sim_s = area_budget(area_m2, base_iterations, base_sim_s)
        for strategy in strategies:
            for seed in seeds:
                label = labels[spec.text]
                run_dir = runs / label / f'{strategy}-s{seed}'
                job = {'world': worlds[spec.text], 'start': start, 'strategy': strategy,
                       'seed': int(seed), 'max_iterations': int(max_iterations),
                       'out': str(run_dir),
                       'people': int(people if spec.people is None else spec.people),
                       'ground_truth_pose': bool(ground_truth_pose)}
                if max_sim_s is not None:
                    job['max_sim_s'] = float(max_sim_s)
                jobs.append(Job(f'{label}/{strategy}-s{seed}', spec.text, label, job))
    return jobs
