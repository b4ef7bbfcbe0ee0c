"""The estimator in the loop: truth leaves the controller alone, kf and mocap put the filter (and
Locap) in front of it; the filter's foot heights read the terrain; user errors are one line."""
import json

import numpy as np
import pytest

from stridelab.cli import main
from stridelab.control import make_reference_controller
from stridelab.control.in_loop import with_estimator
from stridelab.envs import Simulator
from stridelab.estimation import LegKinematicsKF
from stridelab.models import UserError, load_robot


def test_truth_is_the_controller_itself_and_names_are_checked():
    robot = load_robot("littledog")
    ctrl = make_reference_controller(robot, "trot")
    assert with_estimator(ctrl, robot, "truth") is ctrl and with_estimator(ctrl, robot, None) is ctrl
    with pytest.raises(UserError, match="choose one of: truth, kf, mocap"):
        with_estimator(ctrl, robot, "vicon")
    jidog = load_robot("jidog8")
    with pytest.raises(UserError, match="no motion-capture markers"):
        with_estimator(make_reference_controller(jidog, "trot"), jidog, "mocap")


def test_filter_foot_heights_come_from_the_ground_under_the_feet():
    robot = load_robot("littledog")
    state = Simulator(robot).state()
    flat, raised = LegKinematicsKF(robot), LegKinematicsKF(robot, ground=lambda x, y: 0.03)
    flat.reset(state)
    raised.reset(state)
    contact = np.ones(4, dtype=bool)
    for _ in range(20):
        a, b = flat.update(state, contact), raised.update(state, contact)
    assert abs(a.base_pos[2] - state.base_pos[2]) < 2e-3
    assert abs((b.base_pos[2] - a.base_pos[2]) - 0.03) < 1e-3


@pytest.mark.parametrize("estimator", ["kf", "mocap"])
def test_walk_runs_with_an_estimator_in_the_loop(estimator, tmp_path):
    out = tmp_path / "walk.json"
    assert main(["walk", "--robot", "littledog", "--gait", "trot", "--seconds", "1.5", "--estimator", estimator,
                 "--json", str(out)]) == 0
    result = json.loads(out.read_text())
    assert result["estimator"] == estimator and not result["fell"]
    if estimator == "mocap":
        assert result["mocap_frames"] > 150 and result["mocap_invalid_frames"] == 0


def test_walk_refuses_an_unknown_estimator_in_one_line(capsys):
    assert main(["walk", "--robot", "littledog", "--estimator", "imu"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "unknown estimator 'imu'" in err[0]
