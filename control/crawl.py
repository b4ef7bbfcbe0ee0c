"""The static crawl's stance control (the LittleDog seed's): shift the CoM first, then lift.

Before each lift the CoM moves (min-jerk) to the nearest point that keeps a margin inside the
triangle of the three feet that stay down, within reach of their hips; the scheduler's phase is
held at a lift-off until the CoM is there (or `crawl_max_hold_s` has passed). The
ReferenceController asks `ready_to_lift` before it advances the gait and takes `reference` as its
body reference while the gait is static.
"""
from __future__ import annotations

import numpy as np

from stridelab.mpc.support import inset_polygon_projection, stability_margin


def min_jerk(u: float) -> tuple[float, float]:
    """The min-jerk profile's position and its derivative (in u) at u, clipped to [0, 1]."""
    u = min(max(u, 0.0), 1.0)
    return u ** 3 * (10 - 15 * u + 6 * u * u), 30 * u * u * (1 - u) ** 2


class StaticCrawl:
    """The crawl's CoM shifts and lift gating. Settings from the ReferenceConfig's `crawl_*`;
    `hips`: each foot's hip (x) and home foot (y) in the base frame, the footholds' nominal."""

    def __init__(self, config, h_nominal: float, hips: np.ndarray, control_dt: float):
        self.config, self.h_nominal, self.hips, self.control_dt = config, h_nominal, hips, control_dt
        self.n_feet = len(hips)
        self.reset(np.zeros(3))

    def reset(self, com: np.ndarray) -> None:
        self.holds = 0                  # ticks the phase was held for the CoM (a stat)
        self.hold_s = 0.0               # how long the current lift has waited
        self.target = com[:2].copy()    # where the current shift ends
        self.ref = com[:2].copy()       # the command's own trajectory
        self.aim = com[:2].copy()       # where the command will be mid-swing
        self.start = com[:2].copy()     # where the current shift began
        self.window = (0.0, 1e-6)       # the shift's (start time, duration)
        self.next = -1                  # the foot the current shift prepares

    def ready_to_lift(self, scheduler, state, dyn, dt: float) -> bool:
        """May the phase advance past the next lift-off? Only when the three feet that stay are
        on the ground (measured contact) and the CoM is inside their triangle with the required
        share of the margin (the seed's crawl: shift first, then lift)."""
        ttl = scheduler.time_to_next_liftoff()
        lifting = np.nonzero((ttl > 0) & (ttl <= dt / scheduler.gait.period * scheduler.gait.period + 1e-12))[0]
        if lifting.size == 0:
            return True
        support = np.delete(np.arange(self.n_feet), lifting)
        if not np.all(state.foot_contact[support]):
            return False
        margin = stability_margin(dyn.com[:2], dyn.foot_pos[support])
        need = self.config.crawl_ready_share * self.config.crawl_margin_share * self.h_nominal
        return margin >= need

    def reference(self, scheduler, dyn, contact, v_cmd, p_des_xy, landing, yaw: float, t: float):
        """The body reference (x, y) and its velocity this tick: before each lift, a min-jerk
        shift from where the reference is to the target `_project` picks."""
        # the command's trajectory, kept within reach of the robot (no wind-up while it waits)
        self.ref += v_cmd[:2] * self.control_dt
        lag = self.ref - dyn.com[:2]
        limit = 0.5 * self.h_nominal
        if np.linalg.norm(lag) > limit:
            self.ref = dyn.com[:2] + lag * (limit / np.linalg.norm(lag))
        swinging = np.nonzero(~contact)[0]
        if swinging.size:
            nxt = int(swinging[0])
            window = None
        else:
            ttl = scheduler.time_to_next_liftoff()
            nxt = int(np.argmin(ttl))
            window = float(ttl[nxt])
        if nxt != self.next:
            # a new shift: from where the reference is now, toward where the command's own
            # trajectory will be in the middle of the coming swing
            self.next = nxt
            lead = (window or 0.0) + scheduler.gait.swing_time / 2
            self.aim = self.ref + v_cmd[:2] * lead
            self.start = p_des_xy.copy()
            self.window = (t, max(window if window is not None else 1e-6, 1e-6))
            self._project(dyn, contact, landing, nxt, yaw)
        t0, dur = self.window
        s, ds = min_jerk((t - t0) / dur)
        p = self.start + s * (self.target - self.start)
        v = ds / dur * (self.target - self.start)
        return p, v

    def _project(self, dyn, contact, landing, nxt: int, yaw: float) -> None:
        """The shift's target: the aim, moved into the triangle of the feet that stay, inset by
        the margin, and no farther from any of them than its leg reaches: each staying foot
        within `crawl_reach_share` of the base height of its hip (horizontally). Without the
        reach a shift could carry the body a whole stride past a foot that had not stepped yet:
        the leg straightened behind its hip and its knee flipped through to its far stop
        (LittleDog's stand -> crawl start, the front-left knee 0.26 rad past its limit).
        Alternating the two projections finds a point of both sets where they meet; where they
        do not, the last (the triangle) wins, since the margin is what keeps a crawl standing."""
        feet = np.where(contact[:, None], dyn.foot_pos, landing)
        keep = np.delete(np.arange(self.n_feet), nxt)
        support = feet[keep]
        margin = self.config.crawl_margin_share * self.h_nominal
        target = inset_polygon_projection(self.aim, support, margin)
        reach = self.config.crawl_reach_share
        if reach is not None:
            c, s = np.cos(yaw), np.sin(yaw)
            # each staying foot's hip relative to the CoM, turned to the heading
            hips = self.hips[keep, :2] @ np.array([[c, s], [-s, c]]) + (dyn.data.oMi[1].translation[:2] - dyn.com[:2])
            radius = reach * self.h_nominal
            for _ in range(20):
                moved = False
                for hip, foot in zip(hips, support[:, :2]):
                    d = target + hip - foot
                    n = float(np.hypot(*d))
                    if n > radius:
                        target = target - d * (1.0 - radius / n)
                        moved = True
                if not moved:
                    break
                target = inset_polygon_projection(target, support, margin)
        self.target = target
