"""Device angle convention of the LD-OEM 1000 and its mapping to the REP-103 laser frame.

The device measures clockwise (seen from above) in encoder ticks of 1/16 degree, with 0 degrees
toward the housing (base) side, 90 to the left and 180 opposite the base (SICK telegram listing,
reference/ld_oem_angle_convention.png). The `laser` frame puts +x at device 180 degrees (away
from the housing) and +y at device 90 degrees, so laser angle = 180 deg - device angle,
counter-clockwise (REP 103). A scanner mounted upside down mirrors this: `inverted` flips the
sign. Everything the emulator and the driver share about angles lives here.
"""

import numpy as np

TICKS_PER_DEG = 16
TICKS_PER_REV = 360 * TICKS_PER_DEG
HALF_REV_TICKS = TICKS_PER_REV // 2


def device_to_laser_ticks(device_ticks, inverted=False):
    """Map device ticks (clockwise, 0 at the base) to laser-frame ticks in [-2880, 2880)."""
    device_ticks = np.asarray(device_ticks, dtype=np.int64)
    if inverted:
        ticks = np.mod(device_ticks - HALF_REV_TICKS, TICKS_PER_REV)
    else:
        ticks = np.mod(HALF_REV_TICKS - device_ticks, TICKS_PER_REV)
    return np.where(ticks >= HALF_REV_TICKS, ticks - TICKS_PER_REV, ticks)


def laser_to_device_ticks(laser_ticks, inverted=False):
    """Map laser-frame ticks (CCW from +x) to device ticks in [0, 5760)."""
    laser_ticks = np.asarray(laser_ticks, dtype=np.int64)
    if inverted:
        return np.mod(laser_ticks + HALF_REV_TICKS, TICKS_PER_REV)
    return np.mod(HALF_REV_TICKS - laser_ticks, TICKS_PER_REV)


def device_to_laser_rad(device_ticks, inverted=False):
    """Map device ticks to REP-103 laser-frame angles in radians, in [-pi, pi)."""
    return np.deg2rad(device_to_laser_ticks(device_ticks, inverted) / TICKS_PER_DEG)


def ticks_to_rad(ticks):
    """Convert a tick count (1/16 degree) to radians."""
    return np.deg2rad(np.asarray(ticks, dtype=float) / TICKS_PER_DEG)
