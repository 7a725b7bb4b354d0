"""Job expansion: world specs, labels, run directories, generated worlds written once."""

import pathlib

import pytest

from aslam_eval.sweeps import jobs

BUILTIN = {'paper_corridor', 'small_rooms'}


def test_parse_world_kinds(tmp_path):
    yaml = tmp_path / 'm.yaml'
    yaml.write_text('image: m.pgm\n')
    assert jobs.parse_world('small_rooms', BUILTIN).kind == 'builtin'
    y = jobs.parse_world(str(yaml), BUILTIN)
    assert (y.kind, y.name, y.label) == ('yaml', str(yaml.resolve()), 'm')
    g = jobs.parse_world('gen:office:7', BUILTIN)
    assert (g.kind, g.name, g.seed, g.size_m, g.people, g.label) == \
        ('gen', 'office', 7, None, None, 'office-7')
    g = jobs.parse_world('gen:hall:3:20x15.5@people=2', BUILTIN)
    assert (g.size_m, g.people, g.label) == ((20.0, 15.5), 2, 'hall-3-20x15.5')
    assert jobs.parse_world('small_rooms@people=4', BUILTIN).people == 4


@pytest.mark.parametrize('text, words', [
    ('nowhere', 'not a built-in world'), ('gen:castle:1', 'kind must be one of'),
    ('gen:office', 'expected gen:KIND:SEED'), ('gen:office:x', 'expected gen:KIND:SEED'),
    ('/no/such/map.yaml', 'no such map YAML')])
def test_parse_world_refuses_with_one_line(text, words):
    with pytest.raises(ValueError, match=words) as info:
        jobs.parse_world(text, BUILTIN)
    assert '\n' not in str(info.value) and text in str(info.value)


def test_expand_is_worlds_by_strategies_by_seeds(tmp_path):
    specs = [jobs.parse_world(t, BUILTIN) for t in ('small_rooms', 'gen:office:7@people=2')]
    worlds = {'small_rooms': 'small_rooms', 'gen:office:7@people=2': '/w/office-7.yaml'}
    out = jobs.expand(specs, ['paper', 'nearest'], [0, 1], tmp_path, worlds=worlds,
                      max_iterations=9, people=1, ground_truth_pose=True, max_sim_s=300)
    assert [j.id for j in out] == [
        'small_rooms/paper-s0', 'small_rooms/paper-s1', 'small_rooms/nearest-s0',
        'small_rooms/nearest-s1', 'office-7/paper-s0', 'office-7/paper-s1',
        'office-7/nearest-s0', 'office-7/nearest-s1']
    first, last = out[0].job, out[-1].job
    assert first == {'world': 'small_rooms', 'start': None, 'strategy': 'paper', 'seed': 0,
                     'max_iterations': 9, 'out': str(tmp_path / 'runs/small_rooms/paper-s0'),
                     'people': 1, 'ground_truth_pose': True, 'max_sim_s': 300.0}
    assert last['world'] == '/w/office-7.yaml' and last['people'] == 2   # the world's own
    assert len({j.job['out'] for j in out}) == len(out)
    assert 'max_sim_s' not in jobs.expand(specs[:1], ['paper'], [0], tmp_path, worlds=worlds,
                                          max_iterations=1)[0].job


def test_same_stem_gets_distinct_run_dirs(tmp_path):
    for d in ('a', 'b'):
        (tmp_path / d).mkdir()
        (tmp_path / d / 'map.yaml').write_text('image: x.pgm\n')
    specs = [jobs.parse_world(str(tmp_path / d / 'map.yaml'), BUILTIN) for d in 'ab']
    out = jobs.expand(specs, ['nearest'], [0], tmp_path, worlds={s.text: s.name for s in specs},
                      max_iterations=1)
    assert [j.world_label for j in out] == ['map', 'map-2']


def test_generated_worlds_written_once_and_reused(tmp_path):
    calls = []

    def generate(kind, seed, size=None):
        calls.append((kind, seed, size))
        return f'{kind}{seed}'

    def write(world, out_dir, name):
        path = pathlib.Path(out_dir) / f'{name}.yaml'
        path.write_text(f'image: {world}.pgm\n')
        return str(path)

    specs = [jobs.parse_world(t, BUILTIN)
             for t in ('small_rooms', 'gen:office:7', 'gen:hall:2:10x12')]
    first = jobs.prepare_worlds(specs, tmp_path, generate, write)
    assert calls == [('office', 7, None), ('hall', 2, (10.0, 12.0))]
    assert first == {'small_rooms': 'small_rooms',
                     'gen:office:7': str(tmp_path / 'worlds' / 'office-7.yaml'),
                     'gen:hall:2:10x12': str(tmp_path / 'worlds' / 'hall-2-10x12.yaml')}
    assert jobs.prepare_worlds(specs, tmp_path, generate, write) == first   # resumed sweep
    assert len(calls) == 2


def test_done_means_report_json_exists(tmp_path):
    spec = jobs.parse_world('small_rooms', BUILTIN)
    job = jobs.expand([spec], ['nearest'], [0], tmp_path, worlds={'small_rooms': 'small_rooms'},
                      max_iterations=1)[0]
    assert not job.done()
    job.run_dir.mkdir(parents=True)
    (job.run_dir / 'report.json').write_text('{}')
    assert job.done()


def test_area_budget_grows_with_the_world_and_never_shrinks(tmp_path):
    from aslam_eval import worldgen
    small = jobs.reachable_area_m2('small_rooms')
    big_yaml = worldgen.write(worldgen.generate('office', 3, (40.0, 30.0)), tmp_path, 'big')
    big = jobs.reachable_area_m2(str(big_yaml))
    assert 10.0 < small < 200.0 and big > 5 * small
    # the small world keeps the fixed limits; the big one gets more of both
    assert jobs.area_budget(small, 60, 1800.0) == (60, 1800.0)
    iterations, sim_s = jobs.area_budget(big, 60, 1800.0)
    assert iterations == max(60, -(-big // jobs.M2_PER_ITERATION))
    assert sim_s == max(1800.0, round(jobs.SIM_S_PER_M2 * big, 1)) and sim_s > 1800.0
    specs = [jobs.parse_world(t, BUILTIN) for t in ('small_rooms', str(big_yaml))]
    worlds = {'small_rooms': 'small_rooms', str(big_yaml): str(big_yaml)}
    out = jobs.expand(specs, ['paper'], [0], tmp_path, worlds=worlds, max_iterations=60,
                      budget='area')
    assert [(j.job['max_iterations'], j.job['max_sim_s']) for j in out] == \
        [jobs.area_budget(small, 60), jobs.area_budget(big, 60)]
    with pytest.raises(ValueError, match='budget'):
        jobs.expand(specs, ['paper'], [0], tmp_path, worlds=worlds, max_iterations=1,
                    budget='huge')


def test_area_budget_of_a_world_that_cannot_run_keeps_the_fixed_limits(tmp_path):
    # the standard suite's maze_small has no room for the robot; a broken map is no map:
    # both must become rows that say why, not a traceback before the first run
    from aslam_testing import SHARED
    garbage = tmp_path / 'garbage.yaml'
    garbage.write_text('image: nothing.pgm\nresolution: 0.05\norigin: [0, 0, 0]\n')
    texts = [str(SHARED / 'data' / 'maps' / 'maze_small.yaml'), str(garbage), 'small_rooms']
    specs = [jobs.parse_world(t, BUILTIN) for t in texts]
    out = jobs.expand(specs, ['paper'], [0], tmp_path, worlds={t: t for t in texts},
                      max_iterations=60, max_sim_s=1800.0, budget='area')
    assert [(j.job['max_iterations'], j.job['max_sim_s']) for j in out] == [
        (60, 1800.0), (60, 1800.0), jobs.area_budget(jobs.reachable_area_m2('small_rooms'),
                                                     60, 1800.0)]
