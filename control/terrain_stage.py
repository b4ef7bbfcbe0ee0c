"""The reference controller's terrain stage: on a heightfield, footholds from the terrain-quality map,
swings that clear the map, and the body's pitch from the feet (mpc/terrain_footholds.py).

Static gaits (the crawl) get all three; dynamic ones (trot, pace, bound, walk) only the pitch, unless
`TerrainPlanningConfig.dynamic_gaits` (measured there). The controller calls it at three places of a
tick, and only when it walks a quadruped over a terrain other than the plane (with no terrain, or `ReferenceConfig.terrain_planning.enabled`
False, there is no stage and every tick is what it was):

    footholds(targets, tick, t, base_xy)   after the Raibert / capture-point footholds
    shape_swing(traj, i)                   after a swing's end is set
    pitch(controller)                      the trunk's pitch reference (home pitch + the ground's)
"""
from __future__ import annotations

import numpy as np

from stridelab.mpc.terrain_footholds import TerrainPlanner


class TerrainStage:
    def __init__(self, controller, config):
        spec = controller.spec
        terrain = controller.terrain
        heights = getattr(terrain, "heights", None)
        if heights is None:          # a terrain object with only the scalar height(x, y)
            scalar = np.vectorize(terrain.height, otypes=[float])
            heights = scalar
        self.radii = [f.radius if f.type == "point" else 0.0 for f in spec.feet]
        self.planner = TerrainPlanner(heights, controller.h_nominal, len(spec.feet), max(self.radii), config)
        self.hips = controller.foothold_nominal[:, :2].copy()     # each leg's hip (x) and home foot (y), base frame
        x = controller.nominal_feet[:, 0]
        self.front, self.hind = x > 0, x <= 0
        self.length = float(x[self.front].mean() - x[self.hind].mean()) if self.front.any() and self.hind.any() else 0.0
        self.home_pitch = controller._home_pitch

    @classmethod
    def for_controller(cls, controller, config) -> "TerrainStage | None":
        """The stage for a quadruped on a heightfield with planning enabled, else None."""
        if controller.terrain is None or controller.spec.kind != "quadruped" or not config.enabled:
            return None
        return cls(controller, config)

    def reset(self) -> None:
        self.planner.reset()
        self.placing = False       # this tick's gait moves footholds and shapes swings

    def footholds(self, targets: np.ndarray, tick, t: float, base_xy, yaw: float = 0.0) -> np.ndarray:
        """The nominal footholds of the swinging feet moved to the best cell near them."""
        self.planner.update(t, base_xy)
        self.placing = tick.gait.static or self.planner.cfg.dynamic_gaits
        if not self.placing:
            return targets
        out = targets.copy()
        c, s = np.cos(yaw), np.sin(yaw)
        swing_time = tick.gait.swing_time
        for i, (down, u) in enumerate(zip(tick.in_contact, tick.progress)):
            if down:
                self.planner.forget(i)
            elif u < 0.8:
                # where the hip will be at touch-down, the body moving with the command
                ttd = (1.0 - u) * swing_time
                hx, hy = self.hips[i]
                hip = (base_xy[0] + c * hx - s * hy + tick.v_cmd[0] * ttd, base_xy[1] + s * hx + c * hy + tick.v_cmd[1] * ttd)
                out[i] = self.planner.select(i, targets[i], yaw, hip)
        return out

    def shape_swing(self, traj, i: int) -> None:
        if self.placing:
            self.planner.clear_swing(traj, self.radii[i])

    def pitch(self, controller) -> float | None:
        """The trunk's pitch: the home pose's plus the ground's slope from the hind feet to the
        front feet (stance feet where they stand, swinging ones where they will land; the
        ground's heights there from the smoothed map), in the heading frame."""
        if self.length <= 0:
            return None
        feet = np.where(np.asarray(controller.prev_contact)[:, None], controller.stance_pos, controller.landing)
        yaw = controller.yaw_des
        c, s = np.cos(yaw), np.sin(yaw)
        along = feet[:, 0] * c + feet[:, 1] * s
        length = float(along[self.front].mean() - along[self.hind].mean())
        z = self.planner.ground_heights(feet)
        z = feet[:, 2] if z is None else z
        front_z, hind_z = float(z[self.front].mean()), float(z[self.hind].mean())
        return self.home_pitch + self.planner.body_pitch(front_z, hind_z, length)

    def stats(self) -> dict:
        return {"terrain_footholds_moved": self.planner.moved, "terrain_no_foothold": self.planner.no_foothold}
