"""A biped's stepping: the DCM (capture-point) walk of the ReferenceController.

While a biped walks, three things come from the linear inverted pendulum and its divergent
component of motion (DCM, xi = c + v / omega):
- the step velocity: the command plus an integral of the heading-frame velocity error, because
  the LIPM reference is re-anchored at every support foot and nothing else corrects a steady bias;
- the CoM reference over the MPC horizon and its velocity now, from the DCM of the coming
  nominal footsteps (mpc/dcm.py's lipm_reference);
- the landing place of the swinging foot, from the measured DCM (CapturePointPlanner: where the
  DCM goes is what the next foot has to catch, within the sole's CoP and the leg's reach).
Standing and settling bipeds sway their body reference toward the coming stance foot instead
(`biped_sway_share`, off by default), and every biped's command is ramped at `biped_accel`.

`DcmStepping` holds that state and the capture planner; the controller asks it each tick and
keeps the gait, the MPC and the QP. Settings are the ReferenceConfig's `biped_*` fields.
"""
from __future__ import annotations

import math

import numpy as np

from stridelab.models import Command
from stridelab.mpc import CapturePointPlanner
from stridelab.mpc.dcm import lipm_reference

GRAVITY = 9.81
# the DCM reference's footstep chain: step 0 put the support foot down, steps 1..3 follow
_STEP_INDEX = np.arange(4)
_STEP_SIDE = np.array([-1.0, 1.0, -1.0, 1.0])     # the lateral offset alternates with the foot


class DcmStepping:
    """The DCM walk's state (ramped command, velocity integral, sway) and its planners.
    `nominal_feet`: the home feet in the base frame; `limits`: the single-support contact limits
    the capture planner keeps the CoP within."""

    def __init__(self, config, spec, nominal_feet: np.ndarray, h_nominal: float, limits):
        cfg = self.config = config
        self.spec, self.nominal_feet, self.h_nominal = spec, nominal_feet, h_nominal
        self.n_feet = len(nominal_feet)
        separation = float(np.ptp(nominal_feet[:, 1]))
        self.capture = CapturePointPlanner(nominal_feet, cfg.reach_share * h_nominal,
                                           cfg.biped_min_width_share * separation, cfg.biped_step_gain)
        self.capture.cop_range = (limits.toe, limits.heel, limits.half_width)
        self.capture.ankle_share = cfg.biped_ankle_share
        # tandem steps (push recovery): clear of the stance sole by its length plus a clearance
        soles = [f.size[0] for f in spec.feet if f.type == "flat"]
        if soles and cfg.biped_tandem_width_share is not None:
            self.capture.tandem_length = max(soles) + cfg.biped_sole_clearance_share * h_nominal
            self.capture.tandem_width = cfg.biped_tandem_width_share * separation
        if cfg.biped_max_step_share is not None:
            self.capture.max_step = cfg.biped_max_step_share * h_nominal
        self.reset()

    def reset(self) -> None:
        self.sway = np.zeros(2)          # body reference offset toward the stance foot
        self.sway_rate = np.zeros(2)     # ... and its rate (the DCM walk: the reference's velocity)
        self.cmd_ramped = np.zeros(3)
        self.v_int = np.zeros(2)         # integral of the heading-frame velocity error
        self.v_step = np.zeros(2)        # the velocity the footsteps are planned for

    def _omega(self, com_z: float, ground: float) -> float:
        return math.sqrt(GRAVITY / max(com_z - ground, 0.1 * self.h_nominal))

    # --- each tick -----------------------------------------------------------------------------
    def ramp(self, command: Command, dt: float) -> Command:
        """A biped's first steps out of a stand cannot take a velocity step: the command is
        ramped at `biped_accel` (m/s^2, rad/s^2 for the yaw rate)."""
        target = np.array([command.vx, command.vy, command.yaw_rate])
        step = self.config.biped_accel * dt
        self.cmd_ramped = self.cmd_ramped + np.clip(target - self.cmd_ramped, -step, step)
        return Command(vx=float(self.cmd_ramped[0]), vy=float(self.cmd_ramped[1]),
                       yaw_rate=float(self.cmd_ramped[2]), gait=command.gait, body_height=command.body_height)

    def walk_tick(self, command: Command, yaw: float, dyn, scheduler, yaw_des: float, v_des_xy: np.ndarray,
                  ground: float, dt: float) -> None:
        """A walking tick: the step velocity (command + integral of the velocity error, heading
        frame at the measured `yaw`) and the reference's velocity now. The CoM reference starts
        at the measured CoM, so the error the QP and MPC see is the DCM's, as a velocity error."""
        cfg = self.config
        c_, s_ = np.cos(yaw), np.sin(yaw)
        v_head = np.array([c_ * dyn.vcom[0] + s_ * dyn.vcom[1], -s_ * dyn.vcom[0] + c_ * dyn.vcom[1]])
        err_v = np.array([command.vx, command.vy]) - v_head
        self.v_int = np.clip(self.v_int + cfg.biped_velocity_ki * err_v * dt,
                             -cfg.biped_velocity_int_max, cfg.biped_velocity_int_max)
        self.v_step = np.array([command.vx, command.vy]) + self.v_int
        self.sway = np.zeros(2)     # the reference starts at the measured CoM
        self.sway_rate = self.velocity_now(command, dyn, scheduler, yaw_des, ground) - v_des_xy

    def update_sway(self, scheduler, contact: np.ndarray, stance_pos: np.ndarray, p_des_xy: np.ndarray,
                    dt: float) -> None:
        """Not walking: the body reference sways toward the foot that carries the robot through
        the coming single support, `biped_sway_share` of the way, filtered with `biped_sway_tau`;
        without it the MPC's position weight holds the CoM between the feet and the robot tips
        over the lifted foot."""
        cfg = self.config
        if scheduler.gait.duty >= 1.0:
            target = np.zeros(2)
        else:
            if contact.all():
                ttl = scheduler.time_to_next_liftoff()
                stance = int(np.argmax(ttl))          # the foot that stays down next
            else:
                stance = int(np.nonzero(contact)[0][0])
            target = cfg.biped_sway_share * (stance_pos[stance, :2] - p_des_xy)
        rate = (target - self.sway) / cfg.biped_sway_tau
        self.sway = self.sway + rate * dt
        self.sway_rate = rate

    def dcm_outward(self, dyn, scheduler, yaw: float, ground: float) -> float:
        """How far (m) the measured DCM lies outward of the foot that carries the coming single
        support, across the heading (positive: beyond its centre line, away from the foot that
        lifts next)."""
        to_liftoff = scheduler.time_to_next_liftoff()
        lift = int(np.argmin(to_liftoff))
        stance = 1 - lift if self.n_feet == 2 else int(np.argmax(to_liftoff))
        omega = self._omega(float(dyn.com[2]), ground)
        dcm = dyn.com[:2] + dyn.vcom[:2] / omega
        s_, c_ = math.sin(yaw), math.cos(yaw)
        lateral = lambda p: -s_ * p[0] + c_ * p[1]          # noqa: E731
        side = math.copysign(1.0, lateral(dyn.foot_pos[stance]) - lateral(dyn.foot_pos[lift]))
        return side * (lateral(dcm) - lateral(dyn.foot_pos[stance]))

    # --- the DCM of the coming footsteps ---------------------------------------------------------
    def step_timing(self, scheduler) -> tuple[int, int, float, float, float]:
        """(support foot, the other foot, step time, time to the other's touch-down, time since
        the support's): the support foot is the one that touched down last."""
        gait = scheduler.gait
        swing_u = scheduler.swing_progress()
        # time to each foot's next touch-down
        next_td = np.where(swing_u >= 0, (1 - swing_u) * gait.swing_time,
                           scheduler.time_to_next_liftoff() + gait.swing_time)
        support = int(np.argmax(next_td))
        other = 1 - support if self.n_feet == 2 else int(np.argmin(next_td))
        step_time = gait.period / self.n_feet
        remaining = float(next_td[other])
        return support, other, step_time, remaining, max(step_time - remaining, 0.0)

    def reference(self, command: Command, times: np.ndarray, dyn, scheduler, yaw_des: float, ground: float):
        """CoM position and velocity references (len(times), 2) from the DCM of the coming
        footsteps: the support foot is the one that touched down last, the next ones go where
        the gait's nominal steps (home foot spacing, commanded velocity and yaw rate) put them."""
        support, other, step_time, remaining, elapsed = self.step_timing(scheduler)
        travel = self.v_step * step_time
        lateral = self.nominal_feet[other, :2] - self.nominal_feet[support, :2]
        # steps[k]: the nominal step k (k = 0 the one that put `support` down), heading-rotated
        yaw = yaw_des + command.yaw_rate * (remaining + (_STEP_INDEX - 1) * step_time)
        yaw[0] = yaw_des
        d = travel + _STEP_SIDE[:, None] * lateral
        c, s_ = np.cos(yaw), np.sin(yaw)
        steps = np.stack((c * d[:, 0] - s_ * d[:, 1], s_ * d[:, 0] + c * d[:, 1]), axis=1)
        omega = np.sqrt(GRAVITY / max(dyn.com[2] - ground, 0.1 * self.h_nominal))
        c_ref, v_ref, _ = lipm_reference(dyn.com[:2], dyn.foot_pos[support, :2], elapsed, step_time, steps,
                                         omega, times)
        return c_ref, v_ref

    def velocity_now(self, command: Command, dyn, scheduler, yaw_des: float, ground: float) -> np.ndarray:
        """reference()'s CoM velocity at time 0 (every tick of a biped walk), in floats:
        omega (xi_ref - c) needs only the support foot's step and the next two of the chain, and
        the vectorised form cost ~0.15 ms a tick in small array operations."""
        support, other, step_time, remaining, elapsed = self.step_timing(scheduler)
        tx, ty = (self.v_step * step_time).tolist()
        lx, ly = (self.nominal_feet[other, :2] - self.nominal_feet[support, :2]).tolist()
        last = len(_STEP_INDEX) - 2                      # the last step with a DCM offset

        def step(j: int) -> tuple[float, float]:
            yaw = yaw_des if j == 0 else yaw_des + command.yaw_rate * (remaining + (j - 1) * step_time)
            side = float(_STEP_SIDE[j])
            dx, dy = tx + side * lx, ty + side * ly
            c, s_ = math.cos(yaw), math.sin(yaw)
            return c * dx - s_ * dy, s_ * dx + c * dy

        cx, cy, cz = dyn.com.tolist()
        omega = self._omega(cz, ground)
        a = math.exp(omega * step_time)
        k = min(int(elapsed // step_time), last)
        steps = [step(j) for j in range(k + 2)]
        fx, fy = dyn.foot_pos[support, :2].tolist()      # the foot of step k: support + steps 1..k
        for sx, sy in steps[1:k + 1]:
            fx, fy = fx + sx, fy + sy
        (kx, ky), (nx, ny) = steps[k], steps[k + 1]
        grow = math.exp(omega * (elapsed - k * step_time))
        xi_x = fx + (a * nx + kx) / (a * a - 1.0) * grow
        xi_y = fy + (a * ny + ky) / (a * a - 1.0) * grow
        return np.array([omega * (xi_x - cx), omega * (xi_y - cy)])

    def footholds(self, dyn, scheduler, contact, time_to_td, command: Command, yaw_des: float, ground: float,
                  stance_pos: np.ndarray, liftoffs: dict, terrain_fn, flat_ground: bool) -> np.ndarray:
        """Landing places of the swinging feet from the DCM (CapturePointPlanner); a foot in
        stance keeps its place. The measured CoM state, not the reference: where the DCM goes
        is what the next foot has to catch. `liftoffs`: where each swinging foot lifted off
        (absent: its position now); on flat ground the landing height is the ground's."""
        targets = stance_pos.copy()
        down = np.nonzero(contact)[0]
        if down.size == 0:
            return targets
        stance = int(down[0])
        omega = np.sqrt(GRAVITY / max(dyn.com[2] - ground, 0.1 * self.h_nominal))
        dcm = dyn.com[:2] + dyn.vcom[:2] / omega
        step_time = scheduler.gait.period / self.n_feet
        for i in np.nonzero(~contact)[0]:
            yaw_td = yaw_des + command.yaw_rate * time_to_td[i]
            liftoff = liftoffs.get(int(i), dyn.foot_pos[i])
            targets[i] = self.capture.plan(int(i), stance, dyn.foot_pos[stance], dcm, omega, float(time_to_td[i]),
                                           step_time, yaw_td, self.v_step, terrain_fn, liftoff=liftoff)
            if flat_ground:
                targets[i, 2] = ground
        return targets
