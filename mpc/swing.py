"""Swing-foot trajectories: lift-off to touch-down with zero velocity at both ends.

Horizontal: a quintic blend s(u) = 10u^3 - 15u^4 + 6u^5 (zero velocity and acceleration at the
ends). Vertical: up to the apex at mid-swing and down again, each half a quintic, so lift-off and
touch-down vertical velocities are zero. Optional keep-out sphere (the LittleDog seed's swing
controller): points of the path inside it are pushed radially out to its surface.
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

    def sample(self, u: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Position, velocity, acceleration at swing progress u in [0, 1]."""
        # in Python floats (a few feet every control tick), in the order of the array form
        # p = start + s (end - start), v = ds / T (end - start), a = dds / T^2 (end - start)
        T = self.duration
        s, ds, dds = _blend(u)
        (x0, y0, z0), (x1, y1, z1) = self.start.tolist(), self.end.tolist()
        dx, dy = x1 - x0, y1 - y0
        # vertical: rise to apex (relative to the higher end point) then fall
        top = max(z0, z1) + self.height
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
        if self.keep_out_center is not None and self.keep_out_radius > 0:
            r = p - self.keep_out_center
            dist = np.linalg.norm(r)
            if 1e-9 < dist < self.keep_out_radius:
                p = self.keep_out_center + r * (self.keep_out_radius / dist)
        return p, v, a
