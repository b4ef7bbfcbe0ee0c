"""The QP whole-body controller on Pinocchio dynamics: tasks (tasks/), contacts, the QP."""
from .dynamics import NativeRobotDynamics, RobotDynamics, make_robot_dynamics
from .whole_body_qp import WBCConfig, WBCResult, WholeBodyQP

__all__ = ["NativeRobotDynamics", "RobotDynamics", "WBCConfig", "WBCResult", "WholeBodyQP", "make_robot_dynamics"]
