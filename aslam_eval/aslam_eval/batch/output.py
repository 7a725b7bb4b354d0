"""What the demo's RunMonitor records, and the run directory the demo writes, for a batch run.

The Recorder is the demo's RunRecord (aslam_bringup.run_record), fed what RunMonitor gets
from its subscriptions (ground truth at the sim's rate, SLAM poses, exploration status every
explorer tick, the goal selections, each published map for coverage against ground truth),
and ``write_outputs`` writes run.json with
the demo's fields, map.yaml/pgm, trajectory.tum and ground_truth.tum, then report.json and
report.png through aslam_tools.run_report, plus the batch's own report fields.
"""

import json

from aslam_bringup.run_record import RunRecord
from aslam_explorer.core.types import State


class Recorder(RunRecord):
    """The demo's RunRecord, fed from the lockstep loop instead of subscriptions."""

    def __init__(self, world, scenario, job):
        super().__init__()
        self.world, self.scenario, self.job = world, scenario, job
        self.people_collisions = 0   # collisions the robot's motion made into a person
        self.people_contacts = 0     # persons who walked into the robot

    def on_truth(self, t, pose):
        self.add_truth(t, *pose)

    def on_slam_pose(self, t, pose):
        self.add_slam_pose(t, *pose)

    def on_select(self, goal_xy, weight, go_home):
        if not go_home:
            self.add_selection(goal_xy[0], goal_xy[1], weight)

    def on_status(self, t, explorer):
        core = explorer.core
        state = core.phase.state
        self.add_status(t, explorer.coverage.pct, core.progress.iteration,
                        core.progress.goal_xy, moving=state == State.MOVING,
                        returning_home=state == State.RETURNING_HOME)

    def on_map(self, msg):
        from aslam_sim import metrics
        s = self.scenario
        h, w = msg.data.shape
        cov = metrics.coverage(self.world, msg.data.ravel(), w, h, msg.resolution,
                               msg.origin_xy, aoi=s.aoi, start_xy=s.start_pose[:2])
        self.add_coverage(cov, msg.stamp)


def write_outputs(run, status, message, sim_s, wall_s, cpu_s=None):
    """Write the run directory of a finished BatchRun; return the report dict.

    wall_s and cpu_s: the exploration loop's wall and process CPU time (CPU time is what a
    busy machine does not inflate; cpu_real_time_factor = sim_s / cpu_s).
    """
    from aslam_bringup.demo import REACH_TOLERANCE_M
    from aslam_slam import evaluation
    from aslam_tools import run_report

    out, rec, s, j = run.out, run.rec, run.scenario, run.job
    ex = run.explorer
    map_yaml = ex.finished.map_yaml_path if ex.finished is not None else ''
    if not map_yaml or not (out / 'map.yaml').is_file():
        run.slam.save_map(str(out / 'map'), *ex.p.save_thresholds)
    evaluation.write_tum(str(out / 'trajectory.tum'), rec.trajectory)
    evaluation.write_tum(str(out / 'ground_truth.tum'), rec.ground_truth)
    core = ex.core
    meta = {
        'world': s.name, 'world_path': s.world_arg if s.world_arg != s.name else None,
        'strategy': j['strategy'], 'seed': j['seed'], 'status': status, 'message': message,
        'iterations': int(core.progress.iteration),
        'scans_integrated': int(ex.scans_integrated),
        'sim_duration_s': sim_s, 'wall_duration_s': wall_s,
        'collisions': rec.collisions,
        'aoi': list(s.aoi), 'start_pose': list(s.start_pose),
        'robot_radius_m': s.robot_radius_m, 'speed': None,
        'explorer_coverage_pct': float(ex.coverage.pct),
        'odometry_distance_m': float(core.progress.distance_m),
        'exploration_path_m': rec.exploration_path_m,
        'goals': rec.goals(REACH_TOLERANCE_M),
        'coverage_timeline': rec.coverage_timeline,
        'truth_coverage_timeline': rec.truth_coverage_timeline,
        'total_wall_s': wall_s,
    }
    (out / 'run.json').write_text(json.dumps(meta, indent=2) + '\n')
    data = run_report.load_run_dir(out)
    report = run_report.build_report(data, world=run.world)
    report.update(
        wall_duration_s=wall_s, sim_duration_s=sim_s,
        real_time_factor=round(sim_s / wall_s, 3) if wall_s > 0 else None,
        cpu_duration_s=cpu_s,
        cpu_real_time_factor=round(sim_s / cpu_s, 3) if cpu_s else None,
        pose_source='ground_truth' if j['ground_truth_pose'] else 'slam',
        people=j['people'], people_collisions=rec.people_collisions,
        people_contacts=rec.people_contacts)
    report.update(oracle_fields(run.world, s.start_pose, report.get('exploration_path_m')))
    return run_report.write_report(out, data, report=report)


def oracle_fields(world, start_pose, exploration_path_m):
    """Return the report's oracle_tour_m and path_over_oracle (exploration path / oracle tour).

    The oracle tour is computed once per world and start (cached on disk, aslam_eval.oracle);
    path_over_oracle is None when the run has no exploration path or the tour is empty.
    """
    from aslam_eval import oracle

    tour = oracle.oracle_tour(world, start_pose)
    ratio = None
    if exploration_path_m is not None and tour.length_m > 0:
        ratio = round(float(exploration_path_m) / tour.length_m, 4)
    return {'oracle_tour_m': round(tour.length_m, 3), 'oracle_seen_pct': tour.seen_pct,
            'path_over_oracle': ratio}
