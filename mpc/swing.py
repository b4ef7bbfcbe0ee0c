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
        T = self.duration
        s, ds, dds = _blend(u)
        delta = self.end - self.start
        p = self.start + s * delta
        v = ds / T * delta
        a = dds / T ** 2 * delta
        # vertical: rise to apex (relative to the higher end point) then fall
        top = max(self.start[2], self.end[2]) + self.height
        if u < 0.5:
            sz, dsz, ddsz = _blend(2 * u)
            z0, z1, k = self.start[2], top, 2.0
        else:
            sz, dsz, ddsz = _blend(2 * u - 1)
            z0, z1, k = top, self.end[2], 2.0
        p[2] = z0 + sz * (z1 - z0)
        v[2] = dsz * k / T * (z1 - z0)
        a[2] = ddsz * (k / T) ** 2 * (z1 - z0)
        if self.keep_out_center is not None and self.keep_out_radius > 0:
            r = p - self.keep_out_center
            dist = np.linalg.norm(r)
            if 1e-9 < dist < self.keep_out_radius:
                p = self.keep_out_center + r * (self.keep_out_radius / dist)
        return p, v, a
