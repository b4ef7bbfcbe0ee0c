"""State estimators.

- `LegKinematicsKF` (kalman.py): the linear Kalman filter of MIT Cheetah, IMU acceleration in the
  prediction and leg kinematics (Pinocchio, the robot's MJCF) as measurements: base position, base
  velocity and stance-foot positions from what a robot reports. The deploy runner puts it in front
  of the reference controller (control/estimated.py).
- Ground truth needs no estimator: the simulator's RobotState is the truth (`stridelab walk`).
- `locap_fit` and `LocapEstimator` (locap.py): the body pose from the motion-capture markers on
  the top of the base (the LittleDog "Locap" fit: every triple matched to the template by its
  sides, the largest agreeing cluster), robust to lost and swapped markers, fused with the filter.
"""
from .kalman import KalmanConfig, LegKinematics, LegKinematicsKF
from .locap import LocapConfig, LocapEstimator, MocapStream, locap_fit

__all__ = ["KalmanConfig", "LegKinematics", "LegKinematicsKF", "LocapConfig", "LocapEstimator", "MocapStream",
           "locap_fit"]
