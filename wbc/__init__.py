"""The QP whole-body controller on Pinocchio dynamics: tasks (tasks/), contacts, the QP."""
from .dynamics import RobotDynamics
from .whole_body_qp import WBCConfig, WBCResult, WholeBodyQP

__all__ = ["RobotDynamics", "WBCConfig", "WBCResult", "WholeBodyQP"]
