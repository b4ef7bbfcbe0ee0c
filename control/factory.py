"""Pick the reference controller a robot can use, from its spec alone.

Feet with two or more joints can be placed in the plane and pushed with chosen forces: the full
MPC + WBC stack. Feet on a single joint cannot (Ji-Dog 4): a phase-based joint gait.

`kind` names the base controller: `reference` (the stack as it is) or `reference_integral` (the
same with offset-free velocity tracking, control/integral.py), which needs the MPC + WBC stack.
"""
from __future__ import annotations

from stridelab.models import Robot, UserError

from .base import Controller

BASE_CONTROLLERS = ("reference", "reference_integral")


def make_reference_controller(robot: Robot, gait: str, terrain=None, kind: str = "reference",
                              mpc: str = "convex") -> Controller:
    """`mpc`: the stack's MPC, "convex" or "nonlinear" (ReferenceConfig.mpc_kind); the joint gait
    has none."""
    from stridelab.mpc import MPC_KINDS
    if kind not in BASE_CONTROLLERS:
        raise UserError(f"unknown controller {kind!r}; choose one of {', '.join(BASE_CONTROLLERS)}")
    if mpc not in MPC_KINDS:
        raise UserError(f"unknown MPC {mpc!r}; choose one of {', '.join(MPC_KINDS)}")
    if all(len(f.joints) >= 2 for f in robot.spec.feet):
        from .reference import ReferenceConfig
        config = ReferenceConfig(mpc_kind=mpc)
        if kind == "reference_integral":
            from .integral import IntegralReferenceController
            return IntegralReferenceController(robot, gait, config, terrain=terrain)
        from .reference import ReferenceController
        return ReferenceController(robot, gait, config, terrain=terrain)
    if kind == "reference_integral":
        raise UserError(f"reference_integral needs the MPC + WBC stack, which {robot.spec.name} (one joint per "
                        f"leg, a joint-space gait) does not run; use the controller 'reference'")
    from .joint_gait import JointGaitController
    return JointGaitController(robot, gait)
