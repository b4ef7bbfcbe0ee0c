"""Where each swinging foot lands. Quadrupeds: the Raibert + capture-point heuristic (Raibert's hopping-machine rule plus a capture-point term).
Bipeds: `CapturePointPlanner`, from the DCM of the linear inverted pendulum (below).

    p = p_hip(at touch-down) + v T_stance / 2 + k (v - v_des) + 0.5 sqrt(z/g) (v x omega_des)

in the heading frame, clamped to a disc of the spec's leg reach around the hip's nominal foot
position, and placed on the terrain under it.
"""
from __future__ import annotations

import math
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
             static: bool = False, width_share: float = 1.0, capture_lateral: bool = False) -> np.ndarray:
        """Landing positions (n, 3) in the world for every foot (used for the swinging ones).

        `static` (crawl): the body moves in spurts and stands still while a leg swings, so the
        measured velocity says nothing about where the body will be; the v T_stance / 2 term then
        uses the commanded velocity. `width_share` scales the nominal feet's lateral offsets
        (a gait's stance width). `capture_lateral`: the lateral velocity error is corrected with
        the capture point's gain sqrt(z / g) instead of k_velocity; on a same-side pair (a pace)
        the body is an inverted pendulum sideways over the support line, and only the footholds
        steer it (measured on LittleDog's pace: with 0.03 s it drifted sideways at 0.2-0.5 m/s
        and rolled over; with 0.1 s or more it held its line)."""
        # in Python floats: four feet every control tick, where numpy's per-call cost is the time
        c, s = math.cos(yaw), math.sin(yaw)
        vx, vy = float(v_world[0]), float(v_world[1])
        vdx, vdy = float(v_des_world[0]), float(v_des_world[1])
        capture = math.sqrt(self.base_height / self.gravity)
        gain_y = capture if capture_lateral else self.k_velocity
        # offset from the hip: v T_stance / 2 + k (v - v_des)
        ox = (vdx if static else vx) * stance_time / 2 + self.k_velocity * (vx - vdx)
        oy = (vdy if static else vy) * stance_time / 2 + gain_y * (vy - vdy)
        # turning: centripetal term of the capture point, 0.5 sqrt(z/g) (v x omega_des)
        k = 0.5 * capture * yaw_rate_des
        ox, oy = ox + vy * k, oy - vx * k
        # clamp in the heading frame to the leg's reach
        lx, ly = c * ox + s * oy, -s * ox + c * oy
        norm = math.hypot(lx, ly)
        if norm > self.reach:
            lx, ly = lx * self.reach / norm, ly * self.reach / norm
        dx, dy = c * lx - s * ly, s * lx + c * ly
        bx, by = float(base_pos[0]), float(base_pos[1])
        out = np.zeros((len(self.nominal_feet_body), 3))
        feet = zip(self.nominal_feet_body.tolist(), np.asarray(time_to_touchdown).tolist())
        for i, ((nx, ny, _), ttd) in enumerate(feet):
            # where the hip will be at touch-down, turned by the commanded yaw rate meanwhile
            yaw_td = yaw + yaw_rate_des * ttd
            ct, st = math.cos(yaw_td), math.sin(yaw_td)
            ny *= width_share
            x = bx + vdx * ttd + ct * nx - st * ny + dx
            y = by + vdy * ttd + st * nx + ct * ny + dy
            out[i] = (x, y, terrain_height(x, y) if terrain_height is not None else 0.0)
        return out


@dataclass
class CapturePointPlanner:
    """Biped footholds from the divergent component of motion (DCM, the LIPM's capture point).

    With the CoP held at the stance foot p for a step of duration T, the DCM xi = c + c'/omega
    runs away from it: xi(t) = p + (xi(0) - p) e^(omega t). A periodic gait of steps d_k (from
    one foot to the next) needs, at each touch-down, the DCM at the offset

        o_(k+1) = (a d_(k+1) + d_k) / (a^2 - 1)      from the new foot,   a = e^(omega T)

    (stepping in place with feet W apart: W / (1 + a) inward; walking with steps L: L / (a - 1)
    ahead). So the new foot goes to  xi_td - o, where xi_td is the DCM predicted at touch-down.
    The nominal steps come from the feet's home positions and the commanded velocity; the
    foothold is kept within `reach` of its nominal place and at least `min_width` beside the
    stance foot (no crossing), both in the heading frame at touch-down.
    """

    nominal_feet_body: np.ndarray    # (n, 3) home foot positions in the base frame (yaw only)
    reach: float                     # max distance of a foothold from its nominal place (m)
    min_width: float                 # least lateral distance between the feet (m)
    # share of the DCM's deviation from its periodic orbit that the step corrects (1: all of it,
    # in one step, as the LIPM says; the MPC's CoP corrects the rest during the stance)
    gain: float = 1.0
    # The stance ankle moves the CoP by up to (toe, heel, half_width) from the sole centre; with
    # the CoP held at an offset D the DCM at touch-down ends D (e^(omega t) - 1) short of the
    # centre-CoP prediction. This share of that range is credited to the ankle before the step
    # corrects the rest (0: the step corrects everything).
    ankle_share: float = 0.0
    cop_range: tuple = (0.0, 0.0, 0.0)   # toe, heel, half_width (m)
    # tandem steps (see _clamp): sole clearance ahead/behind (0: off) and the least lateral
    # distance between the feet then (m)
    tandem_length: float = 0.0
    tandem_width: float = 0.0
    # the longest step a swing can make: the landing place stays within this distance of the
    # foot's lift-off place (0: off)
    max_step: float = 0.0

    def plan(self, swing: int, stance: int, stance_pos: np.ndarray, dcm: np.ndarray, omega: float,
             time_to_touchdown: float, step_time: float, yaw_td: float, v_des_heading: np.ndarray,
             terrain_height=None, liftoff: np.ndarray | None = None) -> np.ndarray:
        """Landing position (3,) in the world of foot `swing` while `stance` carries the robot.
        dcm: (2,) world; v_des_heading: (2,) commanded velocity in the heading frame; liftoff:
        (2,) world, where the swing foot left the ground (for `max_step`)."""
        local, nominal, side, p_st, rot = self._step(swing, stance, stance_pos, dcm, omega, time_to_touchdown,
                                                     step_time, yaw_td, v_des_heading)
        local = self._clamp(local, nominal, side)
        if self.max_step > 0 and liftoff is not None:
            start = rot.T @ (np.asarray(liftoff[:2], dtype=float) - p_st)
            delta = local - start
            norm = float(np.linalg.norm(delta))
            if norm > self.max_step:
                local = start + delta * (self.max_step / norm)
        out = np.zeros(3)
        out[:2] = p_st + rot @ local
        if terrain_height is not None:
            out[2] = terrain_height(out[0], out[1])
        return out

    def _clamp(self, local, nominal, side):
        """The landing place (heading frame, from the stance foot) nearest the DCM's step that
        the clamps allow. Beside the stance foot: within `reach` of the nominal step and at
        least `min_width` out to the swing foot's side. With `tandem_length` > 0 a step that
        would cross that line may instead land ahead of (or behind) the stance sole, clear of
        it by `tandem_length`, and then come as close as `tandem_width` to its line (a tandem or
        crossover step, for a DCM pushed past the stance foot); the nearer of the places wins."""
        def within_reach(p):
            delta = p - nominal
            norm = np.linalg.norm(delta)
            return nominal + delta * (self.reach / norm) if norm > self.reach else p.copy()
        beside = within_reach(local)
        if side * beside[1] < self.min_width:
            beside[1] = side * self.min_width
        if self.tandem_length <= 0 or side * local[1] >= self.min_width:
            return beside
        best, best_d = beside, float(np.linalg.norm(beside - local))
        for sign in (1.0, -1.0):                    # ahead of the stance sole, behind it
            p = local.copy()
            p[0] = sign * max(sign * p[0], self.tandem_length)
            p[1] = side * max(side * p[1], self.tandem_width)
            p = within_reach(p)
            clear = sign * p[0] >= self.tandem_length - 1e-9 and side * p[1] >= self.tandem_width - 1e-9
            d = float(np.linalg.norm(p - local))
            if clear and d < best_d:
                best, best_d = p, d
        return best

    def _step(self, swing, stance, stance_pos, dcm, omega, time_to_touchdown, step_time, yaw_td, v_des_heading):
        """The unclamped landing place in the heading frame at touch-down, relative to the stance
        foot, with the nominal step, the side the swing foot belongs to, the stance foot (world)
        and the heading rotation."""
        c, s = np.cos(yaw_td), np.sin(yaw_td)
        rot = np.array([[c, -s], [s, c]])
        lateral = self.nominal_feet_body[swing, :2] - self.nominal_feet_body[stance, :2]
        travel = np.asarray(v_des_heading[:2]) * step_time
        d_now = travel + lateral
        d_next = travel - lateral
        a = np.exp(omega * step_time)
        offset = (a * d_next + d_now) / (a * a - 1.0)
        p_st = np.asarray(stance_pos[:2], dtype=float)
        xi_td = p_st + (np.asarray(dcm[:2]) - p_st) * np.exp(omega * max(time_to_touchdown, 0.0))
        target = xi_td - rot @ offset
        nominal_world = p_st + rot @ (travel + lateral)
        deviation = rot.T @ (target - nominal_world)
        if self.ankle_share > 0:
            toe, heel, half_width = self.cop_range
            grow = np.exp(omega * max(time_to_touchdown, 0.0)) - 1.0
            absorb = self.ankle_share * grow * np.array([toe if deviation[0] > 0 else heel, half_width])
            deviation = np.sign(deviation) * np.maximum(np.abs(deviation) - absorb, 0.0)
        target = nominal_world + self.gain * (rot @ deviation)
        local = rot.T @ (target - p_st)
        side = np.sign(lateral[1]) if abs(lateral[1]) > 1e-9 else 1.0
        return local, d_now, side, p_st, rot
