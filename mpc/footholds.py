"""Where each swinging foot lands: the Raibert + capture-point heuristic (FACTS.md).

    p = p_hip(at touch-down) + v T_stance / 2 + k (v - v_des) + 0.5 sqrt(z/g) (v x omega_des)

in the heading frame, clamped to a disc of the spec's leg reach around the hip's nominal foot
position, and placed on the terrain under it.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class FootholdPlanner:
    nominal_feet_body: np.ndarray    # (n, 3) foot positions at home in the base frame (base yaw only)
    base_height: float               # nominal base height above the ground (m)
    reach: float                     # max horizontal distance from the nominal foot position (m)
    k_velocity: float = 0.03         # capture-point gain on the velocity error (s)
    gravity: float = 9.81

    def plan(self, base_pos: np.ndarray, yaw: float, v_world: np.ndarray, v_des_world: np.ndarray,
             yaw_rate_des: float, time_to_touchdown: np.ndarray, stance_time: float, terrain_height=None,
             static: bool = False) -> np.ndarray:
        """Landing positions (n, 3) in the world for every foot (used for the swinging ones).

        `static` (crawl): the body moves in spurts and stands still while a leg swings, so the
        measured velocity says nothing about where the body will be; the v T_stance / 2 term then
        uses the commanded velocity."""
        c, s = np.cos(yaw), np.sin(yaw)
        Rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        out = np.zeros_like(self.nominal_feet_body)
        v = np.array([v_world[0], v_world[1], 0.0])
        vd = np.array([v_des_world[0], v_des_world[1], 0.0])
        for i, nominal in enumerate(self.nominal_feet_body):
            # where the hip will be at touch-down, rotated by the commanded yaw rate meanwhile
            yaw_td = yaw + yaw_rate_des * time_to_touchdown[i]
            ct, st = np.cos(yaw_td), np.sin(yaw_td)
            Rtd = np.array([[ct, -st, 0.0], [st, ct, 0.0], [0.0, 0.0, 1.0]])
            hip = base_pos + vd * time_to_touchdown[i] + Rtd @ np.array([nominal[0], nominal[1], 0.0])
            offset = (vd if static else v) * stance_time / 2 + self.k_velocity * (v - vd)
            # turning: centripetal term of the capture point
            offset += 0.5 * np.sqrt(self.base_height / self.gravity) * np.cross(v, [0.0, 0.0, yaw_rate_des])
            # clamp in the heading frame to the leg's reach
            local = Rz.T @ offset
            norm = np.hypot(local[0], local[1])
            if norm > self.reach:
                local[:2] *= self.reach / norm
            p = hip + Rz @ local
            p[2] = 0.0 if terrain_height is None else terrain_height(p[0], p[1])
            out[i] = p
        return out
