"""State estimators (ground truth, linear Kalman filter, motion-capture pose).

Not built yet: the reference controller reads the simulator's ground truth through the
`RobotState` seam, and an estimator will slot in there without changing the controllers.
"""
