"""The state estimator in front of a controller, by name: what `walk --estimator`, the envs and the
studies choose.

    truth   the simulator's state as it is (base pose, velocity and foot contacts are exact)
    kf      LegKinematicsKF: IMU + leg kinematics estimate base position, velocity and contacts;
            on a heightfield its foot-height measurements read the terrain under the footholds
    mocap   the same filter with Locap (estimation/locap.py): the body pose from the base markers
            of a simulated motion capture, fused at its frame rate; needs `[[markers]]` in the spec

    controller = with_estimator(controller, robot, "kf", terrain=sim.terrain)

Truth returns the controller itself (bit-identical runs); the others wrap it in an
EstimatedController, whose planned stance tells the filter which feet anchor it.
"""
from __future__ import annotations

from stridelab.models import UserError

ESTIMATORS = ("truth", "kf", "mocap")


def check_estimator(kind: str | None) -> str:
    """The estimator's name, `truth` for None; a UserError naming the choices otherwise."""
    kind = "truth" if kind is None else str(kind)
    if kind not in ESTIMATORS:
        raise UserError(f"unknown estimator '{kind}'; choose one of: {', '.join(ESTIMATORS)} (e.g. --estimator kf)")
    return kind


def with_estimator(controller, robot, kind: str | None, terrain=None, seed: int = 0, locap_config=None):
    """`controller` behind the named estimator (module docstring)."""
    kind = check_estimator(kind)
    if kind == "truth":
        return controller
    from stridelab.estimation.kalman import LegKinematicsKF

    from .estimated import EstimatedController

    flat = terrain is None or getattr(terrain, "kind", "flat") == "flat"
    kf = LegKinematicsKF(robot, dt=controller.control_dt, ground=None if flat else terrain.height)
    if kind == "kf":
        return EstimatedController(kf, controller)
    from dataclasses import replace

    from stridelab.estimation.locap import LocapConfig, LocapEstimator, template_of
    template = template_of(robot.spec)
    config = replace(locap_config or LocapConfig(), seed=seed)
    return EstimatedController(LocapEstimator(kf, template, config), controller)
