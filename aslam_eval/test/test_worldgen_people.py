"""Walking people in generated buildings: through 0.8-1.2 m doors, never into a wall."""

import numpy as np
import pytest

from aslam_eval import worldgen
from aslam_sim.people import People


@pytest.mark.parametrize('kind, seed', [('office', 3), ('warehouse', 1), ('hall', 2),
                                        ('mixed', 4)])
def test_people_walk_generated_buildings_without_touching_walls(kind, seed):
    world = worldgen.generate(kind, seed, (24, 18))
    people = People(world, 4, seed=seed)
    start = people.discs()
    cells = set()
    for k in range(4000):                          # 40 s at 100 Hz
        people.step(0.01)
        if k % 10 == 0:
            for x, y, r in people.discs():
                assert world.is_free_disc(x, y, r), (k, x, y)
                cells.add((int(x // 2.0), int(y // 2.0)))
    moved = np.hypot(*(people.discs()[:, :2] - start[:, :2]).T)
    assert moved.max() > 2.0
    assert len(cells) > 10                         # they get around, not pace one spot
