"""The linear Kalman filter (IMU + leg kinematics) against the simulator's ground truth.

The controller runs on the estimate only: each tick the simulator's state goes through the
LowState a robot would send (no base position, no base velocity, no contacts, orientation as rpy)
and the EstimatedController fills those in before the unchanged reference controller acts.
"""
import numpy as np

from stridelab.control import make_reference_controller
from stridelab.control.estimated import EstimatedController, planned_contact
from stridelab.envs.simulator import Simulator
from stridelab.estimation.kalman import LegKinematicsKF
from stridelab.models import Command, load_robot
from stridelab.mpc import GaitScheduler, make_gait
from stridelab.sdk.messages import low_state_from_robot_state, robot_state_from_low_state


def run_on_estimate(robot, gait, command, seconds, sparse_every=None):
    """Trot on the estimate; with `sparse_every` a second filter sees only every n-th LowState
    (a deploy loop that falls behind) and its velocity estimates are returned too."""
    sim = Simulator(robot)
    ctrl = EstimatedController(LegKinematicsKF(robot), make_reference_controller(robot, gait))
    sparse = LegKinematicsKF(robot) if sparse_every else None
    sparse_v = []
    n_sub = int(round(ctrl.control_dt / sim.dt))
    state = sim.state()

    def reported(s):
        return robot_state_from_low_state(low_state_from_robot_state(s, robot), robot=robot)

    ctrl.reset(reported(state))
    if sparse is not None:
        sparse.reset(reported(state))
    start = state.base_pos.copy()
    t, true_v, est_v, true_p, est_p = [], [], [], [], []
    for k in range(int(round(seconds / ctrl.control_dt))):
        if sparse is not None and k % sparse_every == 0:
            contact, trust = planned_contact(ctrl.inner, len(robot.spec.feet))
            sparse_v.append((k, sparse.update(reported(state), contact, trust).base_lin_vel))
        cmd = ctrl.act(reported(state), command)
        est = ctrl.last_estimate          # the estimate for `state`, the state the controller acted on
        t.append(state.t)
        true_v.append(state.base_lin_vel), est_v.append(est.base_lin_vel)
        true_p.append(state.base_pos - start * [1, 1, 0]), est_p.append(est.base_pos)
        sim.step(cmd, n_sub)
        state = sim.state()
        assert sim.fell() is None, sim.fell()
    out = tuple(np.array(a) for a in (t, true_v, est_v, true_p, est_p))
    return out + (sparse_v,) if sparse is not None else out


def test_kalman_filter_tracks_a_littledog_trot():
    robot = load_robot("littledog")
    t, true_v, est_v, true_p, est_p, sparse = run_on_estimate(robot, "trot", Command(vx=0.3, gait="trot"), 4.0,
                                                              sparse_every=5)
    late = t >= 1.0                       # after the first steps
    err = est_v[late] - true_v[late]
    planar_rms = float(np.sqrt(np.mean(np.sum(err[:, :2] ** 2, axis=1))))
    vz_rms = float(np.sqrt(np.mean(err[:, 2] ** 2)))
    travelled = float(np.linalg.norm(true_p[-1, :2]))
    drift = float(np.linalg.norm(est_p[-1, :2] - true_p[-1, :2]))
    height_err = float(np.max(np.abs(est_p[late, 2] - true_p[late, 2])))
    print(f"planar velocity error rms {planar_rms:.4f} m/s, vz rms {vz_rms:.4f} m/s, mean vx error "
          f"{err[:, 0].mean():+.4f} m/s, xy drift {drift:.3f} m of {travelled:.2f} m, height error max {height_err:.4f} m")
    # measured on this machine: planar 0.007 m/s, vz 0.007 m/s, mean vx error +0.006 m/s, drift 0.04 m
    # of 1.2 m (most of it in the first steps), height within 3 mm
    assert travelled > 0.8                      # it really trotted at ~0.3 m/s on the estimate
    assert planar_rms < 0.02                    # < 7% of the commanded speed
    assert abs(err[:, 0].mean()) < 0.015        # the distance estimate is biased < 5%
    assert vz_rms < 0.02
    assert drift < 0.06 * travelled
    assert height_err < 0.01
    # a filter that sees every 5th LowState (10 ms apart) integrates over the real interval
    ks = np.array([k for k, _ in sparse])
    sv = np.array([v for _, v in sparse])
    keep = t[ks] >= 1.0
    sparse_rms = float(np.sqrt(np.mean(np.sum((sv[keep] - true_v[ks][keep])[:, :2] ** 2, axis=1))))
    print(f"every 5th LowState: planar velocity error rms {sparse_rms:.4f} m/s")
    assert sparse_rms < 0.03


def test_filter_at_rest_reads_gravity_out_of_the_accelerometer():
    """Standing: the accelerometer reads +9.81 up (specific force); a sign or frame slip would
    integrate to metres per second within the second."""
    robot = load_robot("littledog")
    t, true_v, est_v, true_p, est_p = run_on_estimate(robot, "stand", Command(gait="stand"), 1.0)
    after = t >= 0.1      # the first sample reads free fall: the keyframe starts a hair above the ground
    print(f"max velocity error {np.max(np.abs(est_v - true_v)):.4f} m/s, after 0.1 s "
          f"{np.max(np.abs(est_v - true_v)[after]):.4f} m/s; last 0.5 s |v| {np.max(np.abs(est_v[t >= 0.5])):.4f} m/s")
    assert np.max(np.abs(est_v - true_v)[after]) < 0.01
    assert np.max(np.abs(est_v[t >= 0.5])) < 0.005
    assert np.max(np.abs(est_p[:, 2] - true_p[:, 2])) < 0.005


def test_planned_contact_trusts_the_middle_of_each_stance():
    robot = load_robot("littledog")
    ctrl = make_reference_controller(robot, "trot")
    sched = ctrl.scheduler
    seen = []
    for _ in range(150):                        # one 0.3 s trot cycle
        contact, trust = planned_contact(ctrl, 4)
        assert np.all(trust[~contact] == 0) and np.all((trust >= 0) & (trust <= 1))
        seen.append((contact.copy(), trust.copy()))
        sched.advance(0.002)
    contacts = np.array([c for c, _ in seen])
    trusts = np.array([w for _, w in seen])
    assert contacts.sum(axis=1).min() == 2 and contacts.sum(axis=1).max() == 2   # diagonal pairs
    assert trusts.max() == 1.0 and trusts[contacts].min() < 0.2                  # low at touchdown / lift-off
    standing = GaitScheduler(make_gait("stand", robot.spec), sched.roles)
    ctrl.scheduler = standing
    contact, trust = planned_contact(ctrl, 4)
    assert contact.all() and np.all(trust == 1.0)
