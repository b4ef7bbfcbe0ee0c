"""EstimatedController: a controller that needs base position, base velocity and contacts, run on
what a robot reports (IMU + joints), with a state estimator filling in the rest.

    ctrl = EstimatedController(LegKinematicsKF(robot), make_reference_controller(robot, "trot"))
    ctrl.reset(state); cmd = ctrl.act(state, command)    # state: robot_state_from_low_state(...)

Each tick: the estimator predicts with the IMU, corrects with leg kinematics on the feet the inner
controller has planned to be in stance, and the inner controller acts on the estimated state,
unchanged. The planned stance is read from the inner controller's gait scheduler (its public
`scheduler`: `contact()` and `stance_progress()`), the schedule it executes, so the estimator
anchors exactly the feet the controller is pushing with. Trust is lowered over the first and last
`trust_window` share of each stance (touchdown and lift-off timing is where plan and reality
differ). A controller without a scheduler (e.g. the joint-space gait) counts every foot as planted.

Missed LowStates: the inner controller advances its gait one control_dt per call; when the LowState
stamps say more time passed (a busy deploy loop skipped states), the gait schedule is advanced by
the missed time through the scheduler's public `advance` (see `_keep_gait_time`; `missed_s` sums it),
except while the controller holds its gait phase itself (`holds_gait_phase()`, a biped settling).
A LowState seen again (same stamp) gets the last command back without a controller call
(`repeated` counts them): acting on it would move the gait ahead of the robot.

`last_estimate` is the state the inner controller saw on the last tick (for logs and metrics).
"""
from __future__ import annotations

import numpy as np

from stridelab.models import Command, JointCommand, RobotState

from .base import Controller


def gait_owner(controller):
    """The controller that executes a GaitScheduler: itself, or the reference controller it wraps
    (a ResidualController's `reference`); None for controllers without one."""
    inner = controller
    while inner is not None and getattr(inner, "scheduler", None) is None:
        inner = getattr(inner, "reference", None) or getattr(inner, "inner", None)
    return inner


def gait_scheduler(controller):
    """The GaitScheduler a controller executes (see gait_owner), or None."""
    owner = gait_owner(controller)
    return owner.scheduler if owner is not None else None


def planned_contact(controller, n_feet: int, trust_window: float = 0.2) -> tuple[np.ndarray, np.ndarray]:
    """(contact, trust) per foot from a controller's gait scheduler (gait_scheduler), or all
    planted with full trust."""
    sched = gait_scheduler(controller)
    if sched is None:
        return np.ones(n_feet, dtype=bool), np.ones(n_feet)
    contact = np.asarray(sched.contact(), dtype=bool)
    if sched.gait.duty >= 1.0:
        return contact, np.ones(n_feet)
    s = np.asarray(sched.stance_progress(), dtype=float)
    w = max(trust_window, 1e-6)
    trust = np.where(contact, np.clip(np.minimum(s / w, (1.0 - s) / w), 0.0, 1.0), 0.0)
    return contact, trust


class EstimatedController(Controller):
    def __init__(self, estimator, controller: Controller, trust_window: float = 0.2):
        self.estimator = estimator
        self.inner = controller
        self.control_dt = controller.control_dt
        self.trust_window = trust_window
        self.n_feet = estimator.n_feet
        self.last_estimate: RobotState | None = None
        self.last_contact = np.ones(self.n_feet, dtype=bool)

    def reset(self, state: RobotState) -> None:
        self._last_t = float(state.t)
        self.missed_s = 0.0
        self.repeated = 0
        self._last_cmd: JointCommand | None = None
        self.estimator.reset(state)
        est = self.estimator.estimate(state)
        self.inner.reset(est)
        self.last_estimate = est

    def act(self, state: RobotState, command: Command) -> JointCommand:
        if self._last_cmd is not None and float(state.t) - self._last_t < 0.5 * self.control_dt:
            # the same LowState again (a loop that woke without a new one): nothing new to act on,
            # and acting would advance the gait ahead of the robot's clock
            self.repeated += 1
            return self._last_cmd
        self._keep_gait_time(state)
        contact, trust = planned_contact(self.inner, self.n_feet, self.trust_window)
        est = self.estimator.update(state, contact, trust)
        self.last_estimate = est
        self.last_contact = contact
        self._last_cmd = self.inner.act(est, command)
        return self._last_cmd

    def _keep_gait_time(self, state: RobotState) -> None:
        """The inner controller advances its gait by one control_dt per call. When the robot's
        clock (the LowState stamps) moved on by more, because a busy loop missed LowStates, the
        gait schedule is advanced by the time missed, through the scheduler's public `advance`,
        so that swing and stance stay in step with the robot (measured: missing every 2nd
        LowState otherwise breaks the LittleDog trot within 0.7 s). Static gaits (the crawl waits
        for its CoM shift) keep their own clock."""
        t = float(state.t)
        gap = t - getattr(self, "_last_t", t)
        self._last_t = t
        owner = gait_owner(self.inner)
        sched = owner.scheduler if owner is not None else None
        if sched is None or sched.gait.static or sched.gait.duty >= 1.0:
            return
        held = getattr(owner, "holds_gait_phase", None)
        if held is not None and held():
            # the controller holds the phase itself (a biped re-centring and settling in double
            # support): advancing it here lifted a foot of a T1 still re-centring, and it fell
            # 1 s into custom mode when every other LowState was missed (measured)
            return
        extra = gap - self.control_dt
        if extra > 0.5 * self.control_dt:
            extra = min(extra, 0.05)
            sched.advance(extra, t)
            self.missed_s += extra

    def after_command(self) -> None:
        self.inner.after_command()

    def stats(self) -> dict:
        out = dict(self.inner.stats())
        estimator_stats = getattr(self.estimator, "stats", None)
        if estimator_stats is not None:
            out.update(estimator_stats())
        return out
