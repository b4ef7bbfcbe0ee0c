"""Terrain-aware footholds and swings (the LittleDog seed's terrain quality map and keep-out swings).

    planner = TerrainPlanner(heights, base_height, foot_radius, config)   # heights(x, y) -> z, arrays
    planner.update(t, base_xy)                     # the local heightmap, at its rate
    planner.select(i, nominal_xyz)                 # the foothold of foot i near its nominal one
    planner.clear_swing(trajectory, foot_radius)   # the apex that clears the map under the swing
    planner.body_pitch(front_z, hind_z, length)    # the ground's pitch under the feet

The **local heightmap** is a square grid around the robot sampled from the terrain (a stand-in for
perception): optional height noise and a delay (the planner uses the map taken `delay_s` ago).

The **terrain-quality cost** of each cell, dimensionless, every term in units of the robot's
standing height h (so the same config serves LittleDog and Ji-Dog 8):

    slope      (|grad z| / max_slope)^2
    roughness  (2 max |z - its footprint mean| over the footprint / (rough_share h))^2: zero on a
               plane, flat or sloped
    edge       (1 - d / (edge_clear_share h))^2 within that distance d of an edge, where an edge is
               a cell whose neighbourhood spans more than edge_share h; infinite within the foot
               radius plus edge_forbid_share h of it
    gap        infinite in a trench: a cell lower by gap_share h than the ground on both sides of it
               (along x or along y, within gap_reach_share h)

**Foothold selection**: a nominal foothold on good ground (cost at most `accept_cost`, within the
hip's reach) stands as it is. Otherwise the planner minimises cost + distance_weight q over the
cells of a search region around
the nominal foothold (the Raibert / capture-point one, which keeps the leg within its reach): q is
the squared distance normalised to the region, an ellipse in the heading frame `search_share` h
ahead, `search_side_share` h sideways and `search_back_share` h behind (shortening a step is what keeps a leg in
reach), grown by half when none of its cells is allowed, and never farther than `hip_reach_share`
h from where the leg's hip will be at touch-down. The choice is kept for the rest of the swing as
an offset from the moving nominal foothold, while the cell it gives stays allowed and in reach. When no cell that far is allowed the nominal foothold stands (counted in
`no_foothold`).

**Swings** get a keep-out profile: the map under the straight line from lift-off to touch-down,
raised by the foot radius and `clearance_share` h, dilated by the foot's footprint; the
SwingTrajectory's apex goes up until the path clears it and its horizontal motion waits for the
first and last `lift_share` of the swing (continuous velocity and acceleration throughout).

**Body pitch** from the feet (the seed's stance controller): the pitch that matches the slope from
the hind feet to the front feet, the ground's heights there read from the map averaged over a few
centimetres (its trend, not the bump under one foot).
"""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np
from scipy import ndimage


@dataclass
class TerrainPlanningConfig:
    enabled: bool = True
    # Footholds and swing clearance on dynamic gaits too (trot, pace, bound, walk); off, those gaits
    # keep their nominal footholds and swings and take only the pitch from the feet. Measured on
    # LittleDog's trot at 0.2 m/s: moving footholds off edges broke its balance (steps:0.05,0.3
    # fell at 7.5 s), raised swings over per-cell rough ground tripped it (rough:0.04 at 14.8 s);
    # with the pitch alone both run 15 s.
    dynamic_gaits: bool = False
    map_half_share: float = 3.0        # the map covers +- this x h around the base (m / h)
    resolution_share: float = 0.07     # cell size / h (1 cm on LittleDog)
    update_every_s: float = 0.05       # the map's rate (20 Hz)
    noise_std: float = 0.0             # height noise of the map (m)
    delay_s: float = 0.0               # the map in use was taken this long ago
    seed: int = 0
    max_slope: float = 0.6             # a slope of this costs 1
    rough_share: float = 0.05          # roughness over the footprint of this x h costs 1
    edge_share: float = 0.1            # an edge: a neighbourhood spanning more than this x h
    edge_clear_share: float = 0.35     # the edge cost falls to zero this far (x h) from an edge
    edge_forbid_share: float = 0.05    # no foothold this close (x h, plus the foot radius) to an edge
    gap_share: float = 0.15            # a trench this deep (x h) below the ground on both sides ...
    gap_reach_share: float = 0.5       # ... within this (x h) is forbidden
    search_share: float = 0.2          # footholds within this x h ahead of the nominal one,
    search_side_share: float = 0.1     # ... this x h beside it (a foothold moved inward narrows the
                                       # crawl's support triangles: a hip roll went to its limit)
    search_back_share: float = 0.6     # ... and this x h behind it (a shorter step keeps the leg in
                                       # reach; a longer one over a gap overstretched it); 1.5 times
                                       # the region when nothing in it is allowed
    accept_cost: float = 0.3           # a nominal foothold of this cost or less stands as it is
    hip_reach_share: float = 0.4       # no foothold farther than this x h from its hip at touch-down
                                       # (0.55: a LittleDog front leg reached over a gap, straightened
                                       # and its knee flipped through)
    distance_weight: float = 0.5       # cost of moving the foothold to the search region's boundary
    clearance_share: float = 0.12      # swings pass this x h above the map (plus the foot radius)
    lift_share: float = 0.1            # share of a swing at each end without horizontal motion
    max_swing_share: float = 0.8       # the apex never goes higher than this x h above the ends
    pitch_limit: float = 0.25          # the body's pitch from the feet stays within +- this (rad)
    pitch_smoothing_share: float = 0.15  # the pitch reads the map averaged over +- this x h (m / h):
                                       # from the raw heights under the feet, per-cell rough ground
                                       # jerked the trot's pitch at every touch-down and it fell


class LocalHeightmap:
    """A square grid of heights around a point, sampled from `heights(x, y)` (arrays)."""

    def __init__(self, heights, half_size: float, resolution: float, noise_std: float = 0.0, rng=None):
        self.heights_fn, self.half, self.res = heights, half_size, resolution
        self.noise_std = noise_std
        self.rng = rng if rng is not None else np.random.default_rng(0)
        self.n = int(round(2 * half_size / resolution)) + 1
        self.origin = np.zeros(2)
        self.z = np.zeros((self.n, self.n))

    def sample(self, center_xy) -> "LocalHeightmap":
        """A new map around center_xy (snapped to the grid, so cells stay put as the robot moves)."""
        out = LocalHeightmap(self.heights_fn, self.half, self.res, self.noise_std, self.rng)
        c = np.round(np.asarray(center_xy, dtype=float)[:2] / self.res) * self.res
        out.origin = c - self.half
        ticks = np.arange(self.n) * self.res
        X, Y = np.meshgrid(out.origin[0] + ticks, out.origin[1] + ticks)      # rows along y
        z = np.asarray(self.heights_fn(X, Y), dtype=float)
        if self.noise_std > 0:
            z = z + self.rng.normal(0.0, self.noise_std, z.shape)
        out.z = z
        return out

    def cell(self, xy) -> tuple[np.ndarray, np.ndarray]:
        """(row, column) indices of points (..., 2), clipped to the map."""
        xy = np.asarray(xy, dtype=float)
        col = np.clip(np.round((xy[..., 0] - self.origin[0]) / self.res).astype(int), 0, self.n - 1)
        row = np.clip(np.round((xy[..., 1] - self.origin[1]) / self.res).astype(int), 0, self.n - 1)
        return row, col

    def xy(self, row, col) -> np.ndarray:
        return np.stack((self.origin[0] + np.asarray(col) * self.res, self.origin[1] + np.asarray(row) * self.res), -1)

    def contains(self, xy, margin: float = 0.0) -> bool:
        xy = np.asarray(xy, dtype=float)
        lo, hi = self.origin + margin, self.origin + 2 * self.half - margin
        return bool(np.all((xy[..., :2] >= lo) & (xy[..., :2] <= hi)))


def quality_cost(z: np.ndarray, res: float, h: float, foot_radius: float, cfg: TerrainPlanningConfig) -> np.ndarray:
    """The terrain-quality cost of every cell of a heightmap (module docstring); inf where forbidden."""
    foot = max(1, int(round(foot_radius / res)))
    size = 2 * foot + 1
    gy, gx = np.gradient(z, res)
    slope = np.hypot(gx, gy)
    # roughness: how far the ground under the footprint is from flat or evenly sloped (a plane's
    # heights equal their mean over a symmetric window; a slope alone is the slope term's)
    bumps = np.abs(z - ndimage.uniform_filter(z, size=size, mode="nearest"))
    rough = 2.0 * ndimage.maximum_filter(bumps, size=size)
    cost = (slope / cfg.max_slope) ** 2 + (rough / (cfg.rough_share * h)) ** 2
    # edges: a neighbourhood of one cell around spanning more than edge_share h
    near = ndimage.maximum_filter(z, size=3) - ndimage.minimum_filter(z, size=3)
    edge = near > cfg.edge_share * h
    if np.any(edge):
        d = ndimage.distance_transform_edt(~edge) * res
        clear = cfg.edge_clear_share * h
        cost = cost + np.where(d < clear, (1.0 - d / clear) ** 2, 0.0)
        cost[d <= foot_radius + cfg.edge_forbid_share * h] = np.inf
    # gaps: lower than the ground on both sides (along x, or along y) by gap_share h
    reach = max(1, int(round(cfg.gap_reach_share * h / res)))
    depth = cfg.gap_share * h
    for axis in (0, 1):
        before = _side_max(z, reach, axis, -1)
        after = _side_max(z, reach, axis, +1)
        cost[np.minimum(before, after) - z > depth] = np.inf
    return cost


def _side_max(z: np.ndarray, reach: int, axis: int, side: int) -> np.ndarray:
    """The highest cell within `reach` cells on one side of each cell along an axis (edge-padded)."""
    pad = [(0, 0), (0, 0)]
    pad[axis] = (reach, reach)
    zp = np.pad(z, pad, mode="edge")
    n = z.shape[axis]
    out = np.full(z.shape, -np.inf)
    for k in range(1, reach + 1):
        start = reach + side * k
        out = np.maximum(out, np.take(zp, np.arange(start, start + n), axis=axis))
    return out


class TerrainPlanner:
    """The local heightmap, its quality cost, footholds and swing clearance for one robot
    (module docstring). `heights(x, y)`: the terrain's height at arrays of points;
    `base_height`: the robot's standing height h, the unit of every share in the config."""

    def __init__(self, heights, base_height: float, n_feet: int, foot_radius: float = 0.0,
                 config: TerrainPlanningConfig | None = None):
        self.cfg = cfg = config or TerrainPlanningConfig()
        self.h = float(base_height)
        self.foot_radius = float(foot_radius)
        res = cfg.resolution_share * self.h
        self.template = LocalHeightmap(heights, cfg.map_half_share * self.h, res, cfg.noise_std,
                                       np.random.default_rng(cfg.seed))
        self.n_feet = n_feet
        self.reset()

    def reset(self) -> None:
        self.map: LocalHeightmap | None = None
        self.cost: np.ndarray | None = None
        self.dilated: np.ndarray | None = None
        self._queue: deque = deque()
        self._next_t = -np.inf
        self.choice: list = [None] * self.n_feet
        self._hip = None
        self.no_foothold = 0
        self.moved = 0                     # footholds moved off the nominal one (a stat)

    # --- the map ------------------------------------------------------------------------------
    def update(self, t: float, base_xy) -> None:
        """Sample a new map at the map's rate; use the newest one at least `delay_s` old."""
        cfg = self.cfg
        if t >= self._next_t or self.map is None and not self._queue:
            self._queue.append((t, self.template.sample(base_xy)))
            self._next_t = t + cfg.update_every_s
        ready = None
        while self._queue and self._queue[0][0] <= t - cfg.delay_s + 1e-9:
            ready = self._queue.popleft()[1]
        if ready is None and self.map is None and self._queue:
            ready = self._queue.popleft()[1]       # the first map: nothing older to use
        if ready is not None:
            self._use(ready)

    def _use(self, m: LocalHeightmap) -> None:
        self.map = m
        self.cost = quality_cost(m.z, m.res, self.h, self.foot_radius, self.cfg)
        foot = max(1, int(math.ceil((self.foot_radius + 0.5 * m.res) / m.res)))
        self.dilated = ndimage.maximum_filter(m.z, size=2 * foot + 1)
        k = max(1, int(round(self.cfg.pitch_smoothing_share * self.h / m.res)))
        self.smooth = ndimage.uniform_filter(m.z, size=2 * k + 1, mode="nearest")

    def height(self, xy) -> float:
        """The map's height at a point (nearest cell)."""
        r, c = self.map.cell(xy)
        return float(self.map.z[r, c])

    def ground_heights(self, xy) -> np.ndarray | None:
        """The map smoothed over +- pitch_smoothing_share h at points (n, 2): the ground's trend
        under the feet, without a bump or a hole under one of them (None before the first map)."""
        if self.map is None:
            return None
        r, c = self.map.cell(np.asarray(xy, dtype=float)[:, :2])
        return self.smooth[r, c]

    # --- footholds ----------------------------------------------------------------------------
    def select(self, i: int, nominal, yaw: float = 0.0, hip=None) -> np.ndarray:
        """The foothold (x, y, z on the map) of foot i near its nominal foothold (module docstring);
        `yaw`: the heading, whose forward direction the search region is short in; `hip`: where
        the leg's hip will be at touch-down (x, y): no foothold farther than `hip_reach_share` h."""
        nominal = np.asarray(nominal, dtype=float)
        self._hip = None if hip is None else np.asarray(hip, dtype=float)[:2]
        m, cfg = self.map, self.cfg
        reach = max(cfg.search_share, cfg.search_back_share) * self.h
        if m is None or not m.contains(nominal, 1.5 * reach):
            return nominal.copy()
        offset = self.choice[i]
        if offset is not None:
            # a swing keeps its offset from the nominal foothold while the cell it gives stays
            # good and in reach: the foothold still follows the nominal one's velocity feedback
            # (a foothold fixed in the world drifted a crawl sideways off its line), and does not
            # jump late in a swing from before a gap to beyond it (measured: a foot landed 5.6 cm
            # past its target, in the gap)
            p = nominal[:2] + offset
            if self._acceptable(p, 1.25, limit=np.inf if np.any(offset) else cfg.accept_cost):
                return nominal.copy() if not np.any(offset) else self._on_map(p)
        elif self._acceptable(nominal[:2], 1.0, limit=cfg.accept_cost):
            self.choice[i] = np.zeros(2)          # good ground where the nominal foothold is
            return nominal.copy()
        for grow in (1.0, 1.5):      # look in the region, then half as far again
            found = self._best(nominal, yaw, grow)
            if found is not None:
                break
        else:
            self.no_foothold += 1
            self.choice[i] = None
            return nominal.copy()
        p = m.xy(*found)
        self.choice[i] = p - nominal[:2]
        self.moved += 1
        return self._on_map(p)

    def _acceptable(self, xy: np.ndarray, reach_grow: float, limit: float) -> bool:
        """Is the cell at xy allowed, of cost at most `limit`, and within the (grown) hip reach?"""
        r, c = self.map.cell(xy)
        if not self.cost[r, c] <= limit:
            return False
        return self._hip is None or np.hypot(*(xy - self._hip)) <= reach_grow * self.cfg.hip_reach_share * self.h

    def _on_map(self, xy: np.ndarray) -> np.ndarray:
        r, c = self.map.cell(xy)
        return np.array((xy[0], xy[1], self.map.z[r, c]))

    def _region(self, d: np.ndarray, yaw: float) -> np.ndarray:
        """The squared normalised distance of offsets d (..., 2) from the nominal foothold: 1 on the
        search region's boundary (search_share h ahead and sideways, search_back_share h behind)."""
        c, s = math.cos(yaw), math.sin(yaw)
        ahead = d[..., 0] * c + d[..., 1] * s
        side = -d[..., 0] * s + d[..., 1] * c
        long = np.where(ahead > 0, self.cfg.search_share, self.cfg.search_back_share) * self.h
        return (ahead / long) ** 2 + (side / (self.cfg.search_side_share * self.h)) ** 2

    def _best(self, nominal: np.ndarray, yaw: float, grow: float):
        """(row, col) of the cheapest allowed cell in the search region grown by `grow`, or None."""
        m, cfg = self.map, self.cfg
        k = int(math.ceil(grow * max(cfg.search_share, cfg.search_back_share, cfg.search_side_share) * self.h / m.res))
        r0, c0 = m.cell(nominal)
        rows = np.arange(max(r0 - k, 0), min(r0 + k, m.n - 1) + 1)
        cols = np.arange(max(c0 - k, 0), min(c0 + k, m.n - 1) + 1)
        R, C = np.meshgrid(rows, cols, indexing="ij")
        xy = m.xy(R, C)
        q = self._region(xy - nominal[None, None, :2], yaw)
        total = self.cost[R, C] + cfg.distance_weight * q
        total[q > grow * grow] = np.inf
        if self._hip is not None:
            total[np.sum((xy - self._hip) ** 2, axis=-1) > (cfg.hip_reach_share * self.h) ** 2] = np.inf
        best = np.unravel_index(int(np.argmin(total)), total.shape)
        if not np.isfinite(total[best]):
            return None
        return R[best], C[best]

    def forget(self, i: int) -> None:
        """Foot i has landed: its next swing chooses afresh."""
        self.choice[i] = None

    # --- swings -------------------------------------------------------------------------------
    def clear_swing(self, traj, foot_radius: float) -> float:
        """Give a SwingTrajectory the lift share and the apex that clear the map under its path."""
        m = self.map
        traj.lift_share = self.cfg.lift_share
        if m is None:
            return 0.0
        s = np.linspace(0.0, 1.0, 25)
        xy = traj.start[None, :2] + s[:, None] * (traj.end[:2] - traj.start[:2])[None, :]
        r, c = m.cell(xy)
        need = self.dilated[r, c] + foot_radius + self.cfg.clearance_share * self.h
        # the cells under the foot at lift-off and touch-down are where it stands, not obstacles
        length = float(np.hypot(*(traj.end[:2] - traj.start[:2])))
        away = foot_radius + 1.5 * m.res
        keep = (s * length > away) & ((1 - s) * length > away)
        height = traj.clear_profile(s[keep], need[keep]) if np.any(keep) else 0.0
        cap = self.cfg.max_swing_share * self.h
        if height > cap:
            traj.clearance_height = height = cap
        return height

    # --- body ---------------------------------------------------------------------------------
    def body_pitch(self, front_z: float, hind_z: float, length: float) -> float:
        """The pitch (rad, about the body's y: positive noses down) that matches the ground from
        the hind feet to the front feet `length` ahead of them."""
        pitch = -math.atan2(front_z - hind_z, max(length, 1e-6))
        return min(max(pitch, -self.cfg.pitch_limit), self.cfg.pitch_limit)
