"""`reference_integral`: the reference controller with offset-free velocity tracking.

The reference integrates its command into a body reference and plans footholds for it, but a
model error it does not know about (a payload, a shifted centre of mass, slippery ground) leaves
a steady velocity bias: under a torso 60% heavier with its CoM 20 mm forward and 8 mm left on
friction 0.5, LittleDog trots 0.33 m/s for 0.25 and drifts 0.1 m/s sideways. An integral of the
velocity error removes such a bias, as an integrator in any servo loop does (there: 0.249 m/s
and 0.000 m/s once it has settled, in about 2 s):

    e = command - measured (vx, vy, yaw rate; heading frame, the base's velocity)
    I = clip(I + ki * e * dt, -I_max, I_max)                     (anti-windup: a clamp)
    the reference plans for command + I

`I_max` is a share of the spec's `[limits]` per axis. The integral restarts at zero on reset(),
on a gait change, and while the gait stands (the reference then plans no body velocity, so there
is nothing to correct); the corrected command is clipped to the spec's limits.

Bipeds: the reference already integrates its velocity error into its footsteps, once per tick
from the CoM's velocity (control/biped.py, bounded by `biped_velocity_int_max`, 0.1 m/s). A
second integral on the command, fed the velocity of a biped that sways +-0.2 m/s within every
step, wound up toward half the speed limit and the T1 fell in 8 of 9 study scenarios. On a biped
`reference_integral` widens the footsteps' own integral instead (`biped_int_max`, 0.25 m/s:
the T1's 20 s walk at 0.3 m/s then tracks within 10% instead of 14%, measured).
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from stridelab.models import Command, JointCommand, Robot, RobotState

from .reference import ReferenceConfig, ReferenceController


@dataclass
class IntegralConfig:
    # 1/s per axis (vx, vy, yaw rate). The yaw rate's is 0: the reference already steers to an
    # integrated heading, and under the payload below its mean yaw rate is 0.001 rad/s. A lateral
    # command offset moves LittleDog about half as much, hence the larger vy gain and clamp
    ki: tuple[float, float, float] = (2.0, 3.0, 0.0)
    limit_share: tuple[float, float, float] = (0.5, 0.8, 0.3)   # I_max per axis, share of the spec's limit
    biped_int_max: float = 0.25    # m/s: a biped's footstep integral bound (module doc)


class IntegralReferenceController(ReferenceController):
    """ReferenceController whose command carries the integral of its velocity error (module doc)."""

    name = "reference_integral"

    def __init__(self, robot: Robot, gait: str = "trot", config: ReferenceConfig | None = None, terrain=None,
                 integral: IntegralConfig | None = None):
        integral = integral or IntegralConfig()
        if robot.spec.kind == "biped":
            config = replace(config or ReferenceConfig(), biped_velocity_int_max=integral.biped_int_max)
        super().__init__(robot, gait, config, terrain)
        self.integral_config = integral
        lim = self.spec.limits
        self.command_limit = np.array([float(lim.get("max_vx", 0.5)), float(lim.get("max_vy", 0.5)),
                                       float(lim.get("max_yaw_rate", 1.0))])
        self.ki = np.asarray(self.integral_config.ki, dtype=float)
        self.i_max = np.asarray(self.integral_config.limit_share, dtype=float) * self.command_limit
        self.v_integral = np.zeros(3)
        self._integral_gait = None

    def reset(self, state: RobotState) -> None:
        super().reset(state)
        self.v_integral = np.zeros(3)
        self._integral_gait = self.scheduler.target.name

    def act(self, state: RobotState, command: Command) -> JointCommand:
        if self.biped:       # its footsteps carry the integral (module doc)
            return super().act(state, command)
        gait = command.gait or self.scheduler.target.name
        if gait != self._integral_gait or self.scheduler.gait.duty >= 1.0 or self.fault_stand:
            self.v_integral[:] = 0.0      # a new gait, or a stand: the old bias says nothing
            self._integral_gait = gait
        elif not self._settling():
            wanted = np.array([command.vx, command.vy, command.yaw_rate])
            error = wanted - state.heading_velocity()
            self.v_integral = np.clip(self.v_integral + self.ki * error * self.control_dt, -self.i_max, self.i_max)
        if self.v_integral.any():
            vx, vy, wz = np.clip(np.array([command.vx, command.vy, command.yaw_rate]) + self.v_integral,
                                 -self.command_limit, self.command_limit).tolist()
            command = replace(command, vx=vx, vy=vy, yaw_rate=wz)
        return super().act(state, command)
