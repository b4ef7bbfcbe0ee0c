"""State estimators.

- `LegKinematicsKF` (kalman.py): the linear Kalman filter of MIT Cheetah, IMU acceleration in the
  prediction and leg kinematics (Pinocchio, the robot's MJCF) as measurements: base position, base
  velocity and stance-foot positions from what a robot reports. The deploy runner puts it in front
  of the reference controller (control/estimated.py).
- Ground truth needs no estimator: the simulator's RobotState is the truth (`stridelab walk`).
- Motion-capture body pose (the LittleDog "Locap" fit): not built yet.
"""
from .kalman import KalmanConfig, LegKinematics, LegKinematicsKF

__all__ = ["KalmanConfig", "LegKinematics", "LegKinematicsKF"]
