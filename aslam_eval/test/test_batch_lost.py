"""explore_batch with a scripted sensor failure: SLAM goes LOST, the explorer re-localises."""

import numpy as np

from aslam_eval.batch.run import BatchRun, check_job
from aslam_explorer.core.types import RelocaliseMove

BROKEN_S = (20.0, 26.0)       # sim time the LiDAR sends garbage lines


def test_garbage_scans_pause_the_exploration_which_relocalises_and_finishes(tmp_path):
    br = BatchRun(check_job({'world': 'small_rooms', 'start': None, 'strategy': 'paper',
                             'seed': 0, 'max_iterations': 50, 'out': str(tmp_path)}))
    rng = np.random.default_rng(1)
    true_scan = br.ws.scan

    def scan():
        ranges, angles = true_scan()
        if BROKEN_S[0] <= br.now < BROKEN_S[1]:      # a broken sensor: nothing like the room
            ranges = rng.uniform(0.3, 2.5, len(ranges)).astype(ranges.dtype)
        return ranges, angles
    br.ws.scan = scan
    moves, messages = [], []
    follow, tick = br.explorer.do_FollowPath, br.explorer.tick

    def do_follow(cmd, now):
        if isinstance(cmd.path, RelocaliseMove):
            moves.append((now, cmd.path))
        follow(cmd, now)

    def on_tick(now):
        tick(now)
        messages.append((now, br.explorer.core.message))
    br.explorer.do_FollowPath, br.explorer.tick = do_follow, on_tick
    report = br.run()

    health = br.slam.slam.health
    assert health.lost_events >= 1 and health.lost_scans > 0
    assert health.state == 'OK'
    paused = [t for t, m in messages if 'SLAM LOST' in m and 're-localising' in m]
    assert paused and BROKEN_S[0] < paused[0] < BROKEN_S[1]
    # the explorer stopped, turned in place once the wait was over (a move of its own, sent
    # to the base as points), and resumed once the SLAM was OK again
    assert moves and moves[0][0] >= paused[0] + br.explorer.core.config.relocalise_wait_s
    assert any('SLAM re-localised' in m for t, m in messages if t > paused[0])
    assert report['status'] == 'DONE', report['message']
    assert report['coverage_pct'] >= 97.0 and report['collisions'] == 0

