"""explore_batch with walking people: they walk, the LiDAR sees them, a seed repeats the run."""

import math

import numpy as np

from aslam_eval.batch import run_job
from aslam_eval.batch.run import BatchRun, check_job

WALL_FIELDS = ('wall_duration_s', 'real_time_factor', 'total_wall_s', 'cpu_duration_s',
               'cpu_real_time_factor')


def job(out, **extra):
    return {'world': 'small_rooms', 'start': None, 'strategy': 'paper', 'seed': 1,
            'max_iterations': 50, 'out': str(out), 'max_sim_s': 12.0, 'people': 3, **extra}


def test_people_walk_and_the_scans_see_them(tmp_path):
    run = BatchRun(check_job(job(tmp_path)))
    people = run.ws.people
    assert people is not None and people.count == 3
    start = people.discs().copy()
    for _ in range(500):                       # 5 s of people and body stepping
        run.ws.step_body()
    assert np.hypot(*(people.discs()[:, :2] - start[:, :2]).T).max() > 0.5
    # put a person 1 m ahead of the laser: the beam that way returns from the person
    x, y, th = run.ws.body.true_pose
    mx, my, myaw = run.ws.lidar.mount
    lx, ly = x + math.cos(th) * mx - math.sin(th) * my, y + math.sin(th) * mx + math.cos(th) * my
    yaw = th + myaw
    without, angles = run.ws.lidar.scan(run.ws.body.true_pose)
    people.xy[0] = [lx + math.cos(yaw), ly + math.sin(yaw)]
    seen, _ = run.ws.scan()
    ahead = int(np.argmin(np.abs(np.angle(np.exp(1j * angles)))))
    assert abs(seen[ahead] - (1.0 - people.radius_m)) < 0.03
    assert not abs(without[ahead] - (1.0 - people.radius_m)) < 0.03
    assert (np.abs(seen - without) > 0.05).sum() >= 5     # the disc covers several beams


def test_same_seed_same_run_with_people(tmp_path):
    a = run_job(job(tmp_path / 'a'))
    b = run_job(job(tmp_path / 'b'))
    assert a['people'] == 3 and a['iterations'] >= 1
    for key in ('collisions', 'people_collisions', 'people_contacts'):
        assert isinstance(a[key], int) and a[key] >= 0
    assert a['people_collisions'] <= a['collisions']
    assert {k: v for k, v in a.items() if k not in WALL_FIELDS} == \
        {k: v for k, v in b.items() if k not in WALL_FIELDS}
    assert (tmp_path / 'a' / 'trajectory.tum').read_bytes() == \
        (tmp_path / 'b' / 'trajectory.tum').read_bytes()
    c = run_job(job(tmp_path / 'c', people=0))
    assert c['people'] == 0 and c['people_collisions'] == 0 and c['people_contacts'] == 0
    # people in the scans change what the SLAM sees, so the map differs from a run without
    assert (tmp_path / 'a' / 'map.pgm').read_bytes() != (tmp_path / 'c' / 'map.pgm').read_bytes()
