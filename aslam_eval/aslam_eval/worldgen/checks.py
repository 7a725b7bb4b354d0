"""Validity checks of a generated building, and the figures that describe it.

The robot is a 0.25 m disc and the planner keeps its centre 0.04 m further from walls
(aslam_bringup/config/robot.yaml: robot_radius_m, inflation_margin_m), so passages are judged
for a 0.29 m disc. A building passes when the start has that clearance, every space holds a
cell the inflated robot reaches from the start, the outermost two rings of cells are wall (a
closed building), and most free space is 8-connected to the start (what coverage counts).
"""

import numpy as np

ROBOT_RADIUS_M = 0.25
INFLATION_MARGIN_M = 0.04
INFLATED_RADIUS_M = ROBOT_RADIUS_M + INFLATION_MARGIN_M
MIN_CONNECTED_SHARE = 0.95      # free cells 8-connected to the start / all free cells
MIN_ROBOT_SHARE = 0.85          # of those, cells the inflated robot's disc sweeps
BORDER_CELLS = 2


def free_connected_mask(world):
    """Return the free cells 8-connected through free cells to the start (the metric's set).

    Every free cell has a positive clearance bound (its centre is >= 1 cell from any wall
    centre), so a vanishing disc radius makes World.reachable_mask exactly this component.
    """
    return world.reachable_mask(world.start_pose[:2], robot_radius_m=1e-9)


def check(world, spaces=()):
    """Return (problems, stats): problems is a list of sentences, empty when the world passes.

    spaces: (Rect, kind) pairs in cells (the generator's rooms, corridors and halls).
    """
    problems = []
    x, y, _ = world.start_pose
    ix, iy = (int(v) for v in world.world_to_cell(x, y))
    if not world.is_free_disc(x, y, INFLATED_RADIUS_M) or \
            world.clearance_m()[iy, ix] < INFLATED_RADIUS_M:
        problems.append(f'start ({x:.2f}, {y:.2f}) lacks {INFLATED_RADIUS_M} m clearance')
    occ = world.occupied
    b = BORDER_CELLS
    ring = np.ones_like(occ)
    ring[b:-b, b:-b] = False
    if not occ[ring].all():
        problems.append('free cells touch the map border')
    robot = world.reachable_mask((x, y), INFLATED_RADIUS_M)
    unreached = [k for k, (rect, _) in enumerate(spaces) if not robot[rect.slices].any()]
    if unreached:
        kinds = ', '.join(f'{spaces[k][1]} {k}' for k in unreached[:5])
        problems.append(f'{len(unreached)} spaces not reachable by the inflated robot: {kinds}')
    free = ~occ
    connected = free_connected_mask(world)
    share = connected.sum() / max(int(free.sum()), 1)
    if share < MIN_CONNECTED_SHARE:
        problems.append(f'only {share:.1%} of the free space is connected to the start')
    floor = world.reachable_floor_mask((x, y), INFLATED_RADIUS_M)
    robot_share = floor.sum() / max(int(connected.sum()), 1)
    if robot_share < MIN_ROBOT_SHARE:
        problems.append(f'the inflated robot sweeps only {robot_share:.1%} of the free space')
    cell_m2 = world.resolution ** 2
    h, w = occ.shape
    stats = {'size_m': [round(w * world.resolution, 2), round(h * world.resolution, 2)],
             'free_m2': round(float(free.sum()) * cell_m2, 1),
             'reachable_free_m2': round(float(connected.sum()) * cell_m2, 1),
             'connected_share': round(float(share), 4),
             'robot_share': round(float(robot_share), 4),
             'glass_cells': int(world.glass.sum())}
    for kind in ('room', 'corridor', 'hall'):
        stats[kind + 's'] = sum(1 for _, k in spaces if k == kind)
    return problems, stats
