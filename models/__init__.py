"""Robot descriptions and the vocabulary types.

    from stridelab.models import load_robot
    robot = load_robot("littledog")          # or load_robot("t1", "rested"), or a spec path
    robot.mj_model, robot.pin_model, robot.spec
"""
from .errors import UserError, read_toml
from .robot import Robot, list_robots, load_robot
from .spec import FootSpec, JointSpec, RobotSpec, builtin_spec_paths, load_spec
from .types import Command, JointCommand, RobotState, cross3, quat_to_rotmat, rotmat_to_rpy, solve_time_log

__all__ = [
    "Command", "FootSpec", "JointCommand", "JointSpec", "Robot", "RobotSpec", "RobotState", "UserError", "read_toml",
    "builtin_spec_paths", "cross3", "list_robots", "load_robot", "load_spec", "quat_to_rotmat", "rotmat_to_rpy",
]
