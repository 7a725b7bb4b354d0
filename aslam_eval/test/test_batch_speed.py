"""explore_batch's speed work gives the same answers: the cropped path check."""

import numpy as np
import pytest

from aslam_explorer.core.blocked import first_blocked_point


def random_map(rng, h, w):
    data = np.full((h, w), -1, np.int8)
    data[rng.random((h, w)) < 0.7] = 0
    for _ in range(12):                               # walls and blobs
        y, x = rng.integers(0, h), rng.integers(0, w)
        data[y:y + rng.integers(1, 20), x:x + rng.integers(1, 4)] = 100
        data[y:y + rng.integers(1, 4), x:x + rng.integers(1, 20)] = 100
    data[rng.random((h, w)) < 0.005] = 100
    data[rng.random((h, w)) < 0.01] = 50              # between the thresholds: unknown
    return data


@pytest.mark.parametrize('seed', range(4))
def test_cropped_path_check_equals_the_whole_map(seed):
    rng = np.random.default_rng(seed)
    answers = set()
    for trial in range(150):
        h, w = rng.integers(20, 120, 2)
        res = float(rng.choice([0.05, 0.1]))
        origin = tuple(rng.uniform(-3, 3, 2))
        data = random_map(rng, h, w)
        span = np.array([w, h]) * res
        # paths partly outside the map too; the robot near the path, sometimes off the map
        path = origin + rng.uniform(-0.1, 1.1, (rng.integers(2, 8), 2)) * span
        robot = path[0] + rng.normal(0, 0.3, 2) if trial % 7 else None
        radius = float(rng.uniform(0.1, 0.5))
        full = first_blocked_point(path, robot, data, res, origin, radius, crop=False)
        crop = first_blocked_point(path, robot, data, res, origin, radius)
        assert full == crop
        answers.add(full is None)
    assert answers == {True, False}                  # both clear and blocked paths were seen
