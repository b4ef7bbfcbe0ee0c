"""Weighted tasks of the whole-body QP: each turns the state into rows A x = b on the QP
variables x = [qdd (nv), contact wrenches]. One concept per file (the mink/pink shape)."""
from .base import Objective, Task, TaskContext
from .base_orientation import BaseOrientationTask
from .base_position import BasePositionTask
from .force_tracking import ForceTrackingTask
from .posture import PostureTask
from .swing_foot import SwingFootTask

__all__ = ["Objective", "Task", "TaskContext", "BaseOrientationTask", "BasePositionTask", "ForceTrackingTask",
           "PostureTask", "SwingFootTask"]
