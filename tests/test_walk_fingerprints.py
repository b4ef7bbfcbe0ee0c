"""The reference controller's walks, pinned: a short closed-loop walk per robot and gait ends in
the state stored in tests/data/walk_fingerprints.json. A change to the controller's structure
(moving a stage into its own class, renaming, reordering independent work) must leave every walk
where it was; a change meant to alter a walk regenerates the file and says why in its commit:

    STRIDELAB_WRITE_FINGERPRINTS=1 python -m pytest tests/test_walk_fingerprints.py

The walks run on the Python cores (STRIDELAB_NATIVE=0), which every machine has whether or not
the compiled ones are built: the compiled cores reassociate floating-point sums, and a crawl's
lift gating turns a 1e-15 difference into one of 3e-8 within 3 s. The tolerance, 1e-9, admits
nothing a changed gain, limit or plan would do (those move the base by millimetres)."""
import json
import os
from pathlib import Path

import numpy as np
import pytest

from stridelab.control import make_reference_controller
from stridelab.envs import Simulator
from stridelab.models import Command, load_robot

DATA = Path(__file__).parent / "data" / "walk_fingerprints.json"
TOLERANCE = 1e-9
WRITE = os.environ.get("STRIDELAB_WRITE_FINGERPRINTS") == "1"

# name -> robot, gait, command (vx, vy, yaw_rate), control ticks
CASES = {
    "littledog_trot_turn": ("littledog", "trot", (0.3, 0.0, 0.3), 600),
    "littledog_crawl": ("littledog", "crawl", (0.1, 0.0, 0.0), 1500),
    "littledog_bound": ("littledog", "bound", (0.3, 0.0, 0.0), 600),
    "jidog8_trot_side": ("jidog8", "trot", (0.1, 0.1, 0.0), 600),
    "t1_walk": ("t1", "walk", (0.3, 0.0, 0.0), 1500),
    "t1_walk_turn": ("t1", "walk", (0.2, 0.0, 0.3), 1500),
}


def fingerprint(robot_name: str, gait: str, command, ticks: int) -> dict:
    robot = load_robot(robot_name)
    sim = Simulator(robot)
    controller = make_reference_controller(robot, gait)
    controller.reset(sim.state())
    substeps = max(1, round(controller.control_dt / sim.dt))
    cmd = Command(vx=command[0], vy=command[1], yaw_rate=command[2], gait=gait)
    tau = 0.0
    for _ in range(ticks):
        joint_cmd = controller.act(sim.state(), cmd)
        tau += float(np.sum(np.abs(joint_cmd.tau_ff)))
        sim.step(joint_cmd, substeps)
    state = sim.state()
    return {"base_pos": state.base_pos.tolist(), "q": state.q.tolist(), "dq": state.dq.tolist(),
            "tau_abs_sum": tau}


def _stored() -> dict:
    return json.loads(DATA.read_text()) if DATA.is_file() else {}


@pytest.mark.parametrize("name", list(CASES))
def test_a_reference_walk_ends_where_it_is_pinned(name, monkeypatch):
    monkeypatch.setenv("STRIDELAB_NATIVE", "0")
    got = fingerprint(*CASES[name])
    if WRITE:
        stored = _stored()
        stored[name] = got
        DATA.write_text(json.dumps(stored, indent=1) + "\n")
        pytest.skip("fingerprint written")
    want = _stored().get(name)
    assert want is not None, f"no fingerprint for {name}: regenerate with STRIDELAB_WRITE_FINGERPRINTS=1"
    for key in ("base_pos", "q", "dq"):
        np.testing.assert_allclose(got[key], want[key], rtol=0, atol=TOLERANCE * (100 if key == "dq" else 1),
                                   err_msg=f"{name}: {key} moved")
    assert got["tau_abs_sum"] == pytest.approx(want["tau_abs_sum"], rel=1e-9)
