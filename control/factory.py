"""Pick the reference controller a robot can use, from its spec alone.

Feet with two or more joints can be placed in the plane and pushed with chosen forces: the full
MPC + WBC stack. Feet on a single joint cannot (Ji-Dog 4): a phase-based joint gait.
"""
from __future__ import annotations

from stridelab.models import Robot

from .base import Controller


def make_reference_controller(robot: Robot, gait: str, terrain=None) -> Controller:
    if all(len(f.joints) >= 2 for f in robot.spec.feet):
        from .reference import ReferenceController
        return ReferenceController(robot, gait, terrain=terrain)
    from .joint_gait import JointGaitController
    return JointGaitController(robot, gait)
