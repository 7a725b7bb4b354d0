"""A PNG picture of a world: walls black, glass blue, free white, the start pose in red."""

import math

import numpy as np

FREE_RGB = (255, 255, 255)
WALL_RGB = (30, 30, 30)
GLASS_RGB = (70, 140, 230)
START_RGB = (220, 30, 30)


def render(world, scale=2):
    """Return an (H*scale, W*scale, 3) uint8 image, top row = highest y (as a map is seen)."""
    img = np.empty(world.occupied.shape + (3,), dtype=np.uint8)
    img[:] = FREE_RGB
    img[world.occupied] = WALL_RGB
    img[world.glass] = GLASS_RGB
    x, y, yaw = world.start_pose
    ix, iy = (int(v) for v in world.world_to_cell(x, y))
    r = max(2, int(round(0.25 / world.resolution)))
    yy, xx = np.mgrid[-r:r + 1, -r:r + 1]
    disc = xx ** 2 + yy ** 2 <= r * r
    h, w = world.occupied.shape
    for dx, dy in zip(xx[disc], yy[disc]):
        if 0 <= iy + dy < h and 0 <= ix + dx < w:
            img[iy + dy, ix + dx] = START_RGB
    for k in range(2 * r + 1):     # the heading, twice the radius long
        px = ix + int(round(k * math.cos(yaw)))
        py = iy + int(round(k * math.sin(yaw)))
        if 0 <= py < h and 0 <= px < w:
            img[py, px] = START_RGB
    img = img[::-1]
    return np.repeat(np.repeat(img, scale, axis=0), scale, axis=1)


def write_png(world, path, scale=2):
    """Write render(world) as a PNG file; return its path."""
    from matplotlib import image as mpimage  # imported here: only previews need it
    mpimage.imsave(str(path), render(world, scale))
    return str(path)
