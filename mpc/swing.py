"""Swing-foot trajectories: lift-off to touch-down with zero velocity at both ends.

Horizontal: a quintic blend s(u) = 10u^3 - 15u^4 + 6u^5 (zero velocity and acceleration at the
ends), optionally held for the first and last `lift_share` of the swing (the foot rises before it
moves and lands straight down). Vertical: up to the apex at mid-swing and down again, each half a
quintic, so lift-off and touch-down vertical velocities are zero.

Clearing the ground (the LittleDog seed's swing controller with its keep-out region): the apex is
raised until the path clears what lies under it, so the path stays the same pair of quintics and
keeps continuous velocity and acceleration (pushing points out of a region would not). Two sources:
a keep-out sphere (`keep_out_center`, `keep_out_radius`: the path passes above it) and a profile of
the ground under the path (`clear_profile`: heights the foot must pass above at points along the
way, e.g. from a heightmap).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def _blend(u: float) -> tuple[float, float, float]:
    u = min(max(u, 0.0), 1.0)
    s = u ** 3 * (10 - 15 * u + 6 * u * u)
    ds = 30 * u * u * (1 - u) ** 2
    dds = 60 * u * (1 - u) * (1 - 2 * u)
    return s, ds, dds


@dataclass
class SwingTrajectory:
    start: np.ndarray
    end: np.ndarray
    height: float
    duration: float
    keep_out_center: np.ndarray | None = None
    keep_out_radius: float = 0.0
    lift_share: float = 0.0          # share of the swing at each end without horizontal motion
    clearance_height: float = 0.0    # apex above the higher end that clears the ground (clear_profile)

    def clear_profile(self, s: np.ndarray, z_need: np.ndarray) -> float:
        """Raise the apex (`clearance_height`) so that at horizontal progress s (0 at the start, 1 at
        the end, along the straight line) the path is at least z_need high; returns that apex height
        above the higher end. Points at s = 0 or 1 cannot be cleared and are left out."""
        self.clearance_height = self._needed_height(np.asarray(s, dtype=float), np.asarray(z_need, dtype=float))
        return self.clearance_height

    def _needed_height(self, s: np.ndarray, z_need: np.ndarray) -> float:
        a = self.lift_share
        inner = (s > 1e-3) & (s < 1 - 1e-3)
        if not np.any(inner):
            return 0.0
        s, z_need = s[inner], z_need[inner]
        u = a + np.interp(s, _S_TABLE, _U_TABLE) * (1.0 - 2.0 * a)    # the progress at which the foot is at s
        z0, z1 = float(self.start[2]), float(self.end[2])
        rising = u < 0.5
        sz = np.where(rising, _blend_array(2 * u), _blend_array(2 * u - 1))
        with np.errstate(divide="ignore", invalid="ignore"):
            top = np.where(rising, z0 + (z_need - z0) / np.maximum(sz, 1e-3),
                           (z_need - sz * z1) / np.maximum(1.0 - sz, 1e-3))
        top = np.where(np.where(rising, z_need <= z0, z_need <= z1), -np.inf, top)
        return max(float(np.max(top)) - max(z0, z1), 0.0)

    def _keep_out_height(self) -> float:
        """The apex height above the higher end at which the path passes over the keep-out sphere."""
        c, r = np.asarray(self.keep_out_center, dtype=float), self.keep_out_radius
        s = np.linspace(0.0, 1.0, 33)
        xy = self.start[None, :2] + s[:, None] * (self.end[:2] - self.start[:2])[None, :]
        d2 = np.sum((xy - c[None, :2]) ** 2, axis=1)
        inside = d2 < r * r
        if not np.any(inside):
            return 0.0
        return self._needed_height(s[inside], c[2] + np.sqrt(r * r - d2[inside]))

    def sample(self, u: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Position, velocity, acceleration at swing progress u in [0, 1]."""
        # in Python floats (a few feet every control tick), in the order of the array form
        # p = start + s (end - start), v = ds / T (end - start), a = dds / T^2 (end - start)
        T = self.duration
        if self.lift_share > 0.0:
            span = 1.0 - 2.0 * self.lift_share
            s, ds, dds = _blend((u - self.lift_share) / span)
            ds, dds = ds / span, dds / (span * span)
        else:
            s, ds, dds = _blend(u)
        (x0, y0, z0), (x1, y1, z1) = self.start.tolist(), self.end.tolist()
        dx, dy = x1 - x0, y1 - y0
        # vertical: rise to apex (relative to the higher end point) then fall
        height = self.height
        if self.clearance_height > height:
            height = self.clearance_height
        if self.keep_out_center is not None and self.keep_out_radius > 0:
            height = max(height, self._keep_out_height())
        top = max(z0, z1) + height
        if u < 0.5:
            sz, dsz, ddsz = _blend(2 * u)
            za, zb = z0, top
        else:
            sz, dsz, ddsz = _blend(2 * u - 1)
            za, zb = top, z1
        k = 2.0
        p = np.array((x0 + s * dx, y0 + s * dy, za + sz * (zb - za)))
        v = np.array((ds / T * dx, ds / T * dy, dsz * k / T * (zb - za)))
        a = np.array((dds / T ** 2 * dx, dds / T ** 2 * dy, ddsz * (k / T) ** 2 * (zb - za)))
        return p, v, a


def _blend_array(u: np.ndarray) -> np.ndarray:
    u = np.clip(u, 0.0, 1.0)
    return u ** 3 * (10 - 15 * u + 6 * u * u)


_U_TABLE = np.linspace(0.0, 1.0, 401)
_S_TABLE = _blend_array(_U_TABLE)        # s(u), increasing: inverted by interpolation
