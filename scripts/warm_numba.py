"""Compile the numba kernels into their on-disk cache: one short explore_batch run.

scripts/setup.sh runs this after colcon build, so no test, demo or node pays the 10-20 s
of first compilation (numba caches beside the built modules; a later build that leaves a
module unchanged keeps its cache). Exit code 0 even if the run does not finish: only the
compilation matters here.
"""

import sys
import tempfile
import time


def main():
    t0 = time.monotonic()
    from aslam_eval.batch import run_job
    with tempfile.TemporaryDirectory(prefix='aslam-warm-') as out:
        run_job({'world': 'small_rooms', 'strategy': 'paper', 'seed': 0,
                 'max_iterations': 2, 'out': out, 'max_sim_s': 40.0})
    # what that run (with odometry) does not reach: the coarse search's bound levels
    import numpy as np

    from aslam_slam.core.block_search import bound_levels
    bound_levels(np.eye(8, dtype=np.float32), 2, 1, 0.0)
    print(f'[setup] numba kernels compiled and cached ({time.monotonic() - t0:.0f} s)')
    return 0


if __name__ == '__main__':
    sys.exit(main())
