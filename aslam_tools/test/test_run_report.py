"""Run report from a run directory: coverage against ground truth, path length, ATE, files."""

import json

import numpy as np
from PIL import Image
import pytest

from aslam_common import map_io
from aslam_sim.metrics import reachable_free_mask
from aslam_sim.world import World
from aslam_slam import evaluation
from aslam_tools.run_report import (
    REPORT_KEYS,
    build_report,
    load_run_dir,
    report_run_dir,
    trajectory_error,
)


def _run_dir(tmp_path, world, unknown_box=None, offset_m=0.0, **meta):
    """Write a run directory whose map is the ground truth with an unknown box cut out."""
    grid = np.where(world.occupied, 100, 0).astype(np.int8)
    if unknown_box is not None:
        x0, x1, y0, y1 = unknown_box
        xs, ys = world.cell_center(np.arange(grid.shape[1]), np.arange(grid.shape[0]))
        grid[np.ix_((ys >= y0) & (ys <= y1), (xs >= x0) & (xs <= x1))] = -1
    map_io.save_map(str(tmp_path / 'map'), grid, world.resolution, world.origin_xy)
    t = np.linspace(0.0, 40.0, 401)
    gt = np.column_stack([t, 0.6 + 0.1 * t, np.full_like(t, 0.6), np.zeros_like(t)])
    evaluation.write_tum(str(tmp_path / 'ground_truth.tum'), gt)
    est = gt[::5].copy()
    est[:, 2] += offset_m
    evaluation.write_tum(str(tmp_path / 'trajectory.tum'), est)
    run = {'world': world.name, 'strategy': 'paper', 'seed': 3, 'status': 'DONE',
           'iterations': 4, 'scans_integrated': 17, 'sim_duration_s': 40.0,
           'wall_duration_s': 15.5, 'collisions': 0,
           'goals': [{'iteration': 1, 'x': 2.0, 'y': 1.0, 'weight': 4.2, 'reached': True},
                     {'iteration': 2, 'x': 6.0, 'y': 4.0, 'weight': 1.1, 'reached': False}],
           'coverage_timeline': [[0.0, 10.0], [20.0, 60.0], [40.0, 97.0]],
           'truth_coverage_timeline': [[0.0, 12.0, 0.0, 10.0], [20.0, 95.5, 2.0, 96.0],
                                       [40.0, 99.0, 4.0, 99.2]],
           **meta}
    (tmp_path / 'run.json').write_text(json.dumps(run))
    return tmp_path


def test_a_complete_map_covers_the_aoi_and_the_report_has_every_field(tmp_path):
    world = World.load('small_rooms')
    report = report_run_dir(_run_dir(tmp_path, world, offset_m=0.1))
    assert list(report)[:len(REPORT_KEYS)] == list(REPORT_KEYS)
    assert report['coverage_pct'] == 100.0 and report['unknown_cells'] == 0
    assert report['aoi_cells'] == int((world.aoi_mask() & world.free_mask()).sum())
    assert report['reachable_coverage_pct'] == 100.0
    assert report['path_length_m'] == pytest.approx(4.0, abs=1e-6)
    assert report['ate_rmse_m'] == pytest.approx(0.1, abs=1e-3)
    assert report['status'] == 'DONE' and report['goals'][1]['reached'] is False
    assert report['finished_at_home'] is False        # the fake run ends 4 m from its start
    assert report['path_length_to_95pct_m'] == 2.0 and report['path_length_to_99pct_m'] == 4.0
    assert report['reachable_cells'] == int(reachable_free_mask(world).sum())
    assert report['map_accuracy']['true_walls_found_pct'] == 100.0
    assert report['map_accuracy']['built_walls_true_pct'] == 100.0
    # no exploration_path_m in run.json: the path until the last goal's closest approach
    assert report['exploration_path_m'] == pytest.approx(4.0, abs=1e-6)
    saved = json.loads((tmp_path / 'report.json').read_text())
    assert saved == json.loads(json.dumps(report))
    png = Image.open(tmp_path / 'report.png')
    assert png.size[0] > 1000 and len(set(png.convert('L').getdata())) > 20


def test_an_unknown_box_is_counted_against_ground_truth_free_cells(tmp_path):
    world = World.load('small_rooms')
    box = (5.0, 7.0, 4.0, 5.5)                 # inside the upper right room: all floor
    report = build_report(load_run_dir(_run_dir(tmp_path, world, unknown_box=box)))
    xs, ys = world.cell_center(np.arange(world.occupied.shape[1]),
                               np.arange(world.occupied.shape[0]))
    in_box = np.zeros(world.occupied.shape, bool)
    in_box[np.ix_((ys >= box[2]) & (ys <= box[3]), (xs >= box[0]) & (xs <= box[1]))] = True
    expected_unknown = int((in_box & world.free_mask() & world.aoi_mask()).sum())
    assert expected_unknown > 500
    assert report['unknown_cells'] == expected_unknown
    assert report['coverage_pct'] == pytest.approx(
        100.0 * (1 - expected_unknown / report['aoi_cells']), abs=1e-3)
    assert report['reachable_coverage_pct'] < 100.0


def test_reachable_coverage_counts_every_free_cell_connected_to_the_start(tmp_path):
    world = World.load('small_rooms')
    box = (5.0, 7.0, 4.0, 5.5)
    run = _run_dir(tmp_path, world, unknown_box=box, exploration_path_m=3.25,
                   truth_coverage_timeline=[[0.0, 99.0, 1.0]])
    report = build_report(load_run_dir(run))
    reach = reachable_free_mask(world)
    xs, ys = world.cell_center(np.arange(world.shape[1]), np.arange(world.shape[0]))
    in_box = np.zeros(world.shape, bool)
    in_box[np.ix_((ys >= box[2]) & (ys <= box[3]), (xs >= box[0]) & (xs <= box[1]))] = True
    expected = 100.0 * (1 - (reach & in_box).sum() / reach.sum())
    assert report['reachable_coverage_pct'] == pytest.approx(expected, abs=1e-3)
    assert report['exploration_path_m'] == 3.25            # the run's own figure wins
    assert report['path_length_to_95pct_m'] is None        # old rows carry no reachable %
    assert report['map_accuracy']['built_walls_true_pct'] == 100.0


def test_aoi_and_start_from_the_run_override_the_world(tmp_path):
    world = World.load('small_rooms')
    run = _run_dir(tmp_path, world, unknown_box=(5.0, 7.0, 4.0, 5.5), aoi=[0.0, 3.9, 0.0, 6.0],
                   start_pose=[4.6, 0.6, 0.0])
    report = build_report(load_run_dir(run))
    assert report['coverage_pct'] == 100.0        # the unknown box is outside this AOI
    assert report['aoi'] == [0.0, 3.9, 0.0, 6.0] and report['start_pose'][0] == 4.6
    assert report['finished_at_home'] is True     # ends at (4.6, 0.6)


def test_a_run_without_map_or_trajectories_still_reports(tmp_path):
    (tmp_path / 'run.json').write_text(json.dumps(
        {'world': 'small_rooms', 'strategy': 'paper', 'seed': 0, 'status': 'FAILED'}))
    report = report_run_dir(tmp_path)
    assert report['coverage_pct'] == 0.0 and report['ate_rmse_m'] is None
    assert report['path_length_m'] == 0.0 and (tmp_path / 'report.png').is_file()
    assert report['map_accuracy'] is None and report['reachable_cells'] > 1000


def test_trajectory_error_interpolates_the_reference():
    ref = np.array([[0.0, 0.0, 0.0, 0.0], [10.0, 10.0, 0.0, 0.0]])
    est = np.array([[2.5, 2.5, 0.3, 0.0], [7.5, 7.5, -0.3, 0.0], [50.0, 0.0, 0.0, 0.0]])
    assert trajectory_error(est, ref) == pytest.approx(0.3)
    assert trajectory_error(est[2:], ref) is None
