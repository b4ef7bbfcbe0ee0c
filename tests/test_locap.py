"""Locap: the body pose from the top markers, robust to lost and swapped markers; invalid frames are
reported, and the estimator falls back to the Kalman filter when frames stop."""
import itertools

import numpy as np
import pinocchio as pin
import pytest

from stridelab.estimation.locap import (LocapConfig, LocapEstimator, MocapStream, locap_fit, rotation_angle,
                                        template_of)
from stridelab.models import UserError, load_spec


@pytest.fixture(scope="module")
def template():
    return template_of(load_spec("littledog"))


def _pose(seed):
    rng = np.random.default_rng(seed)
    R = pin.rpy.rpyToMatrix(*rng.uniform([-0.3, -0.3, -np.pi], [0.3, 0.3, np.pi]))
    return rng.uniform([-1, -1, 0.1], [1, 1, 0.2]), R


def test_spec_layout_names_every_triangle_by_its_sides(template):
    sides = []
    for c in itertools.combinations(range(len(template)), 3):
        a, b, d = template[list(c)]
        sides.append(sorted([np.linalg.norm(a - b), np.linalg.norm(b - d), np.linalg.norm(a - d)]))
    sides = np.array(sides)
    assert np.diff(sides, axis=1).min() > 2 * LocapConfig().side_tolerance
    apart = min(np.abs(sides[i] - sides[j]).max() for i, j in itertools.combinations(range(len(sides)), 2))
    assert apart > 2 * LocapConfig().side_tolerance


def test_two_lost_and_two_swapped_markers_keep_the_pose_within_3mm_and_1deg(template):
    cfg = LocapConfig(drop_probability=0.0, swap_probability=0.0)
    worst_p, worst_a = 0.0, 0.0
    for seed, lost in enumerate(itertools.combinations(range(6), 2)):    # every pair lost, one pair swapped
        rest = [i for i in range(6) if i not in lost]
        p, R = _pose(seed)
        stream = MocapStream(template, LocapConfig(drop_probability=0.0, swap_probability=0.0, seed=seed),
                             force_lost=lost, force_swap=((rest[seed % 4], rest[(seed + 1) % 4]),))
        fit = locap_fit(template, stream.frame(0.0, p, R).markers, cfg)
        assert fit.valid and fit.markers_seen == 4 and fit.cluster == 4
        worst_p = max(worst_p, float(np.linalg.norm(fit.position - p)))
        worst_a = max(worst_a, rotation_angle(fit.rotation, R))
    assert worst_p <= 0.003 and np.degrees(worst_a) <= 1.0


def test_a_swapped_label_does_not_move_the_pose_a_labelled_fit_would(template):
    p, R = _pose(3)
    stream = MocapStream(template, LocapConfig(drop_probability=0, swap_probability=0, noise_std=0),
                         force_swap=((2, 5),))
    fit = locap_fit(template, stream.frame(0.0, p, R).markers)
    assert fit.valid and fit.cluster == 20
    assert np.linalg.norm(fit.position - p) < 1e-9


def test_a_frame_with_no_valid_triple_is_reported_not_guessed(template):
    p, R = _pose(5)
    two = MocapStream(template, LocapConfig(drop_probability=0, swap_probability=0), force_lost=(0, 1, 2, 3))
    fit = locap_fit(template, two.frame(0.0, p, R).markers)
    assert not fit.valid and fit.position is None and fit.markers_seen == 2
    junk = np.random.default_rng(0).uniform(-1, 1, (6, 3))       # points that form no template triangle
    fit = locap_fit(template, junk)
    assert not fit.valid and fit.position is None and fit.candidates == 0


def test_spec_without_markers_is_a_user_error():
    with pytest.raises(UserError, match="no motion-capture markers"):
        template_of(load_spec("jidog8"))


def test_estimator_counts_invalid_frames_and_falls_back_to_the_filter(template):
    from stridelab.envs import Simulator
    from stridelab.estimation import LegKinematicsKF
    from stridelab.models import load_robot

    robot = load_robot("littledog")
    sim = Simulator(robot)
    state = sim.state()
    cfg = LocapConfig(drop_probability=0.0, swap_probability=0.0)
    est = LocapEstimator(LegKinematicsKF(robot), template, cfg)
    est.reset(state)
    contact = np.ones(4, dtype=bool)
    hold = robot.spec.home
    from stridelab.models import JointCommand
    cmd = JointCommand.hold(hold, robot.spec.kp, robot.spec.kd)
    for _ in range(100):                       # 0.2 s with every frame valid
        sim.step(cmd, 2)
        est.update(sim.state(), contact)
    assert est.frames >= 20 and est.invalid_frames == 0 and est.stale_ticks == 0
    est.stream.force_lost = (0, 1, 2, 3)      # the capture loses the body: no valid triple
    for _ in range(150):
        sim.step(cmd, 2)
        out = est.update(sim.state(), contact)
    assert est.invalid_frames >= 30 and est.stale_ticks > 50
    assert np.all(np.isfinite(out.base_pos))
    assert np.linalg.norm(out.base_pos - sim.state().base_pos) < 0.01      # the filter carried on
    s = est.stats()
    assert s["mocap_position_error_mm_max"] < 3.0
