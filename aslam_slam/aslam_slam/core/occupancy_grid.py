"""Log-odds occupancy grid that grows as the robot explores; vectorised ray updates.

Cells are indexed ``[iy, ix]`` with ``iy = 0`` at the lowest y, and ``origin_xy`` is the
map-frame position of the lower-left corner of cell (0, 0), as in nav_msgs/OccupancyGrid.
A scan update marks every cell a beam crosses as free once and every hit cell as occupied
once (a hit overrides free in the same scan), so dense beams do not count a cell many times.
A hit marks the cell ``hit_depth_m`` behind the measured point, and (``hit_vote``) only if more
of the scan's beams end in that cell than go on through it: a wall on a cell border does not
also make the free cell in front of it occupied.
"""

from dataclasses import dataclass
import math

import numpy as np

from aslam_common.params import check_fields, param, require


def probability_to_logodds(p):
    """Return log(p / (1 − p))."""
    return math.log(p / (1.0 - p))


@dataclass(frozen=True)
class GridConfig:
    """Occupancy grid settings; the defaults make one observation decide a cell's state."""

    resolution_m: float = param(0.05, 'occupancy grid cell size', unit='m', gt=0.0)
    hit_logodds: float = 2.0        # p = 0.88 after one hit (occupied at the 0.65 threshold)
    miss_logodds: float = -1.1      # p = 0.25 after one pass (free at the 0.25 threshold)
    min_logodds: float = -2.5
    max_logodds: float = 4.0
    hit_free_margin_m: float = param(
        0.05, 'a beam that hits clears cells only up to this far short of the hit (pose noise '
        'along the beam must not erode walls)', unit='m', low=0.0)
    hit_depth_m: float = param(
        0.02, 'a hit marks the cell this far behind the measured point, below the resolution: '
        'a surface on a cell border then marks one cell, not also the free one in front',
        unit='m', low=0.0)
    hit_vote: bool = param(
        True, 'a cell is hit in a scan only if more of its beams end in it than pass through '
        'it (within hit_free_margin_m of their ends): a few short returns do not thicken a wall')
    grow_margin_m: float = 4.0      # extra room added on each growth, so growth is rare
    max_side_m: float = param(400.0, 'hard bound of the grid side: memory stays bounded',
                              unit='m', gt=0.0)
    ray_step_fraction: float = 0.5  # ray sampling step as a fraction of the resolution

    def validate(self):
        """Raise ValueError (ParameterError for a parameter) naming the bad setting."""
        check_fields(self)
        require(self.hit_depth_m < self.resolution_m, 'hit_depth_m',
                f'must be below the resolution {self.resolution_m}, got {self.hit_depth_m}')
        if not (self.hit_logodds > 0.0 > self.miss_logodds):
            raise ValueError('hit_logodds must be > 0 and miss_logodds < 0')
        if not self.min_logodds < 0.0 < self.max_logodds:
            raise ValueError('min_logodds must be < 0 < max_logodds')
        if not 0.0 < self.ray_step_fraction <= 1.0:
            raise ValueError('ray_step_fraction must be in (0, 1]')


class OccupancyGrid:
    """Log-odds grid (float32) plus an observed mask; starts empty and grows on demand."""

    def __init__(self, config=GridConfig()):
        config.validate()
        self.config = config
        self.resolution = config.resolution_m
        self.logodds = np.zeros((0, 0), np.float32)
        self.observed = np.zeros((0, 0), bool)
        self.origin_xy = (0.0, 0.0)
        self.scans_integrated = 0
        self.clipped_rays = 0       # rays cut at the max_side_m bound

    @property
    def shape(self):
        return self.logodds.shape

    @property
    def width(self):
        return self.logodds.shape[1]

    @property
    def height(self):
        return self.logodds.shape[0]

    def clear(self):
        """Forget everything (the grid keeps its extent)."""
        self.logodds[:] = 0.0
        self.observed[:] = False
        self.scans_integrated = 0

    def world_to_cell(self, x, y):
        """Return integer cell indices (ix, iy) of map-frame positions (vectorised)."""
        ix = np.floor((np.asarray(x) - self.origin_xy[0]) / self.resolution).astype(np.int64)
        iy = np.floor((np.asarray(y) - self.origin_xy[1]) / self.resolution).astype(np.int64)
        return ix, iy

    def _ensure_extent(self, x_min, y_min, x_max, y_max):
        """Grow the arrays so the box is inside; return False if it exceeds max_side_m."""
        res, m = self.resolution, self.config.grow_margin_m
        if self.logodds.size == 0:
            ox = math.floor((x_min - m) / res) * res
            oy = math.floor((y_min - m) / res) * res
            left = bottom = 0
            width = int(math.ceil((x_max + m - ox) / res))
            height = int(math.ceil((y_max + m - oy) / res))
        else:
            ox0, oy0 = self.origin_xy
            x_end, y_end = ox0 + self.width * res, oy0 + self.height * res
            if x_min >= ox0 and y_min >= oy0 and x_max < x_end and y_max < y_end:
                return True
            # Cells added on each overflowing side (plus a margin); old cells keep alignment.
            left = int(math.ceil((ox0 - x_min + m) / res)) if x_min < ox0 else 0
            bottom = int(math.ceil((oy0 - y_min + m) / res)) if y_min < oy0 else 0
            right = int(math.ceil((x_max - x_end + m) / res)) if x_max >= x_end else 0
            top = int(math.ceil((y_max - y_end + m) / res)) if y_max >= y_end else 0
            width = self.width + left + right
            height = self.height + bottom + top
            ox, oy = ox0 - left * res, oy0 - bottom * res
        if max(width, height) * res > self.config.max_side_m:
            return False
        logodds = np.zeros((height, width), np.float32)
        observed = np.zeros((height, width), bool)
        if self.logodds.size:
            logodds[bottom:bottom + self.height, left:left + self.width] = self.logodds
            observed[bottom:bottom + self.height, left:left + self.width] = self.observed
        self.logodds, self.observed = logodds, observed
        self.origin_xy = (float(ox), float(oy))
        return True

    def integrate(self, origin_xy, end_xy, hit):
        """Update the grid with rays from origin_xy (map frame) to each end (N, 2).

        ``hit[i]`` says whether ray i ends on an obstacle; free-only rays clear their cells
        up to the end without marking it. Returns the number of cells changed.
        """
        end = np.asarray(end_xy, dtype=float).reshape(-1, 2)
        hit = np.asarray(hit, dtype=bool).reshape(-1)
        ox, oy = float(origin_xy[0]), float(origin_xy[1])
        if end.shape[0] == 0 or not (math.isfinite(ox) and math.isfinite(oy)):
            return 0
        finite = np.isfinite(end).all(axis=1)
        end, hit = end[finite], hit[finite]
        half = self.config.max_side_m / 2.0
        far = np.abs(end - (ox, oy)).max(axis=1) > half
        if far.any():
            self.clipped_rays += int(far.sum())
            end, hit = end[~far], hit[~far]
        if end.shape[0] == 0:
            return 0
        x_min, x_max = min(ox, end[:, 0].min()), max(ox, end[:, 0].max())
        y_min, y_max = min(oy, end[:, 1].min()), max(oy, end[:, 1].max())
        if not self._ensure_extent(x_min, y_min, x_max, y_max):
            self.clipped_rays += len(end)
            return 0
        res = self.resolution
        # Window of the grid that holds this scan: masks stay small on big maps.
        wx0, wy0 = self.world_to_cell(x_min, y_min)
        wx1, wy1 = self.world_to_cell(x_max, y_max)
        wx0, wy0 = max(int(wx0), 0), max(int(wy0), 0)
        wx1, wy1 = min(int(wx1), self.width - 1), min(int(wy1), self.height - 1)
        win_w, win_h = wx1 - wx0 + 1, wy1 - wy0 + 1
        wox = self.origin_xy[0] + wx0 * res
        woy = self.origin_xy[1] + wy0 * res

        d = end - (ox, oy)
        length = np.hypot(d[:, 0], d[:, 1])
        unit = d / np.maximum(length, 1e-9)[:, None]
        margin = self.config.hit_free_margin_m
        hidx = None
        if hit.any():
            hit_xy = end[hit] - (wox, woy)
            if self.config.hit_depth_m > 0.0:
                # A surface on a cell border (range noise puts half its hits in the free
                # cell in front) is the cell behind's: else every such wall is a cell thicker.
                hit_xy = hit_xy + unit[hit] * self.config.hit_depth_m
            hx = np.clip((hit_xy[:, 0] / res).astype(np.int64), 0, win_w - 1)
            hy = np.clip((hit_xy[:, 1] / res).astype(np.int64), 0, win_h - 1)
            hidx = hy * win_w + hx
        seen = None
        vetoed = None
        if margin > 0.0 and hidx is not None:
            # Stop hit rays' free part short of the hit: pose noise along the beam must not
            # erode the wall cell behind it. The cells of that last stretch were still seen
            # (the beam crossed them): they become observed with their evidence unchanged,
            # and are published free while nothing else is known of them (unknown, they were
            # a false frontier along every wall; occupied, every wall a cell thicker).
            passed = self._margin_cells(end[hit] - (wox, woy), unit[hit],
                                        np.minimum(length[hit], margin), win_w, win_h)
            seen = np.zeros(win_h * win_w, bool)
            seen[passed.ravel()] = True
            if self.config.hit_vote:
                # A cell is hit in this scan only if more beams end in it than go on through
                # it (within their last margin): a few short returns in front of a wall do
                # not make the free cell there occupied.
                through = passed.copy()
                through[through == hidx[:, None]] = -1          # a ray's own hit cell
                through.sort(axis=1)
                first = np.ones(through.shape, bool)
                first[:, 1:] = through[:, 1:] != through[:, :-1]
                through = through[first & (through >= 0)]
                ends = np.bincount(hidx, minlength=win_h * win_w)
                goes_on = np.bincount(through, minlength=win_h * win_w)
                vetoed = np.flatnonzero((ends > 0) & (ends <= goes_on))
                seen[vetoed] = True                         # seen, with no evidence
            seen = seen.reshape(win_h, win_w)
            scale = np.where(hit, np.maximum(length - margin, 0.0) / np.maximum(length, 1e-9), 1.0)
            d = d * scale[:, None]
        free = self._free_cells(ox - wox, oy - woy, d, win_w, win_h)
        # Free-only rays also clear their end cell.
        if (~hit).any():
            ex = np.clip(((end[~hit, 0] - wox) / res).astype(np.int64), 0, win_w - 1)
            ey = np.clip(((end[~hit, 1] - woy) / res).astype(np.int64), 0, win_h - 1)
            free[ey, ex] = True
        occ = np.zeros(win_h * win_w, bool)
        if hidx is not None:
            occ[hidx] = True
            if vetoed is not None:
                occ[vetoed] = False
        occ = occ.reshape(win_h, win_w)
        free &= ~occ
        cfg = self.config
        win = self.logodds[wy0:wy1 + 1, wx0:wx1 + 1]
        win[free] = np.maximum(win[free] + cfg.miss_logodds, cfg.min_logodds)
        win[occ] = np.minimum(win[occ] + cfg.hit_logodds, cfg.max_logodds)
        obs = self.observed[wy0:wy1 + 1, wx0:wx1 + 1]
        obs |= free | occ
        if seen is not None:
            obs |= seen
        self.scans_integrated += 1
        return int(free.sum() + occ.sum())

    def _free_cells(self, ox_win, oy_win, d, win_w, win_h):
        """Return the (win_h, win_w) mask of cells the rays cross (ends excluded).

        Rays are sorted by length and sampled in chunks of similar length, so one dense
        (rays × samples) array per chunk replaces a ragged per-sample index (5× faster).
        """
        res = self.resolution
        step = res * self.config.ray_step_fraction
        free = np.zeros(win_h * win_w, bool)
        length = np.hypot(d[:, 0], d[:, 1])
        order = np.argsort(length)
        inv_res = np.float32(1.0 / res)
        for c in range(0, len(order), 128):
            idx = order[c:c + 128]
            ray_len = length[idx]
            n_max = int(math.ceil(ray_len[-1] / step))
            if n_max == 0:
                continue
            along = np.arange(n_max, dtype=np.float32) * np.float32(step)
            safe = np.maximum(ray_len, 1e-9)
            ux = (d[idx, 0] / safe).astype(np.float32)[:, None]
            uy = (d[idx, 1] / safe).astype(np.float32)[:, None]
            fx = ((ux * along + np.float32(ox_win)) * inv_res).astype(np.int32)
            fy = ((uy * along + np.float32(oy_win)) * inv_res).astype(np.int32)
            inside = along[None, :] < ray_len.astype(np.float32)[:, None]
            np.clip(fx, 0, win_w - 1, out=fx)
            np.clip(fy, 0, win_h - 1, out=fy)
            free[(fy * win_w + fx)[inside]] = True
        return free.reshape(win_h, win_w)

    def _margin_cells(self, end_win, unit, margin, win_w, win_h):
        """Return the flat window cell index of samples within ``margin`` before each hit.

        end_win: hit points in window metres; unit: beam directions; margin: per-ray length.
        Shape (rays, samples); a ray's samples start at its end point.
        """
        res = self.resolution
        step = res * self.config.ray_step_fraction
        n = int(math.ceil(float(margin.max()) / step)) + 1
        back = np.minimum(np.arange(n) * step, margin[:, None])          # (rays, n)
        fx = ((end_win[:, :1] - unit[:, :1] * back) / res).astype(np.int64)
        fy = ((end_win[:, 1:] - unit[:, 1:] * back) / res).astype(np.int64)
        np.clip(fx, 0, win_w - 1, out=fx)
        np.clip(fy, 0, win_h - 1, out=fy)
        return fy * win_w + fx

    def probabilities(self):
        """Return occupancy probabilities (H, W); unobserved cells are 0.5."""
        return 1.0 - 1.0 / (1.0 + np.exp(self.logodds.astype(np.float64)))

    def to_ros_values(self, occupied_thresh=0.65, free_thresh=0.25, trinary=True):
        """Return int8 (H, W) OccupancyGrid values, row 0 = lowest y.

        Unobserved → −1. Trinary: p ≤ free_thresh → 0, else p ≥ occupied_thresh → 100, else
        (mixed evidence) −1. With equal thresholds (GMapping's occ_thresh 0.25) every observed
        cell is 0 or 100: mixed evidence next to a wall counts as occupied, so it neither looks
        like a frontier nor like free space. A cell only crossed by the last stretch of hit
        beams (hit_free_margin_m: observed, no evidence either way) is 0: the beams went
        through it, only their depth was too uncertain to clear it. Graded: round(100·p) for
        observed cells.
        """
        p = self.probabilities()
        if trinary:
            out = np.full(p.shape, -1, np.int8)
            out[p >= occupied_thresh] = 100
            out[p <= free_thresh] = 0
            out[self.logodds == 0.0] = 0        # crossed only (unobserved: -1 just below)
        else:
            out = np.rint(p * 100.0).astype(np.int8)
        out[~self.observed] = -1
        return out
