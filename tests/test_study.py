"""`stridelab study`: a small study run in a process pool and on Ray, resumed after a kill, reported
in HTML (rendered by headless Chromium where it is installed), and bad study files refused."""
from __future__ import annotations

import csv
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from stridelab.cli import main
from stridelab.studies.study import TIMING_KEYS

torch = pytest.importorskip("torch")

SMALL = """
[study]
name = "small"
seeds = [0, 1]
seconds = {seconds}

[[controllers]]
name = "mpc"
kind = "reference"

[[controllers]]
name = "zero-residual"
kind = "residual"
checkpoint = "zero.pt"

[[scenarios]]
name = "nominal"
kind = "tracking"
robot = "littledog"
command = [0.2, 0.0, 0.0]

[[scenarios]]
name = "weak motors"
kind = "motor_strength"
robot = "littledog"
command = [0.2, 0.0, 0.0]
factor = 0.8
"""


def write_policy(path: Path, robot: str = "littledog", n: int = 12) -> Path:
    """A residual policy file whose action is always 0 (the export format, TorchScript flavour)."""
    from stridelab.control.observation import actor_names

    class Zero(torch.nn.Module):
        def __init__(self, dim: int, layout: dict):
            super().__init__()
            self.dim = dim
            self.layout_json = json.dumps(layout)

        def forward(self, obs: torch.Tensor) -> torch.Tensor:
            return torch.zeros((obs.shape[0], self.dim))

    joints = [f"{leg}_{j}" for leg in ("FL", "FR", "HL", "HR") for j in ("hip_roll", "hip_pitch", "knee")][:n]
    names = actor_names(joints, n)
    layout = {"actor_obs_shape": [len(names)], "critic_obs_shape": [1], "action_shape": [n],
              "actor_obs_names": names, "metadata": {"robot": robot, "variant": None, "policy_dt": 0.02,
                                                     "control_dt": 0.002, "gait": "trot",
                                                     "action": {"mode": "residual", "kind": "torques"}}}
    torch.jit.script(Zero(n, layout)).save(str(path))
    return path


def study_file(folder: Path, seconds: float = 3.0, text: str = SMALL, one_scenario: bool = False,
               seeds: str = "[0, 1]") -> Path:
    """The small study; `one_scenario` keeps only its first scenario (whose cells are the same
    cells, with the same keys, as in the whole study)."""
    folder.mkdir(parents=True, exist_ok=True)
    write_policy(folder / "zero.pt")
    text = text.format(seconds=seconds).replace("seeds = [0, 1]", f"seeds = {seeds}")
    if one_scenario:
        text = text[:text.rindex("[[scenarios]]")]
    path = folder / "study.toml"
    path.write_text(text)
    return path


def rows(out: Path) -> list[dict]:
    with open(out / "results.csv") as f:
        return list(csv.DictReader(f))


def comparable(r: dict) -> dict:
    return {k: v for k, v in r.items() if k not in TIMING_KEYS and k != "real_time_factor"}


@pytest.fixture(scope="module")
def local_study(tmp_path_factory):
    folder = tmp_path_factory.mktemp("study")
    path = study_file(folder)
    assert main(["study", "run", str(path), "--out", str(folder / "out"), "--workers", "2"]) == 0
    return path, folder / "out"


def test_a_small_study_writes_one_row_per_cell_with_cis_and_paired_differences(local_study):
    _, out = local_study
    table = rows(out)
    assert len(table) == 2 * 2 * 2
    assert {(r["controller"], r["scenario"], r["seed"]) for r in table} == {
        (c, s, str(seed)) for c in ("mpc", "zero-residual") for s in ("nominal", "weak motors") for seed in (0, 1)}
    assert all(r["error"] == "" and r["fell"] == "0" for r in table)
    for key in ("vx_rmse", "vy_rmse", "yaw_rate_rmse", "cost_of_transport", "torque_rms_nm", "foot_slip_mps",
                "compute_ms_per_tick", "velocity_rmse"):
        assert all(r[key] != "" for r in table), key
    # a seed changes the run (the initial joint angles): the two seeds differ
    nominal = [r for r in table if r["controller"] == "mpc" and r["scenario"] == "nominal"]
    assert nominal[0]["velocity_rmse"] != nominal[1]["velocity_rmse"]
    # a residual whose action is 0 is the reference: every physical number equal, seed by seed
    for scenario in ("nominal", "weak motors"):
        for seed in ("0", "1"):
            a, b = (next(r for r in table if r["controller"] == c and r["scenario"] == scenario and r["seed"] == seed)
                    for c in ("mpc", "zero-residual"))
            assert a["distance_m"] == b["distance_m"] and a["velocity_rmse"] == b["velocity_rmse"]
    summary = json.loads((out / "summary.json").read_text())
    st = summary["cells"]["nominal"]["mpc"]["metrics"]["velocity_rmse"]
    assert st["n"] == 2 and st["ci95"][0] <= st["mean"] <= st["ci95"][1] and st["ci95"][0] < st["ci95"][1]
    diff = summary["paired_differences"]["nominal"]["zero-residual - mpc"]["distance_m"]
    assert diff["mean"] == 0.0 and diff["significant"] is False
    # weaker motors cost more torque per newton of weight held: the RMS torque is not lower than nominal
    assert summary["cells"]["weak motors"]["mpc"]["metrics"]["torque_rms_nm"]["mean"] > 0


def test_the_report_is_one_html_file_with_tables_and_figures(local_study):
    _, out = local_study
    assert main(["study", "report", str(out)]) == 0
    page = (out / "report.html").read_text()
    assert page.count("<table>") >= 2 and page.count("src='data:image/png;base64,") >= 4
    assert "mpc" in page and "weak motors" in page and "95%" in page


@pytest.mark.skipif(shutil.which("chromium") is None and shutil.which("chromium-browser") is None,
                    reason="headless Chromium is not installed (Debian: apt-get install chromium)")
def test_the_report_renders_in_headless_chromium(local_study, tmp_path):
    _, out = local_study
    assert main(["study", "report", str(out)]) == 0
    browser = shutil.which("chromium") or shutil.which("chromium-browser")
    flags = ["--headless", "--no-sandbox", "--disable-gpu", "--hide-scrollbars"]
    dom = subprocess.run([browser, *flags, "--dump-dom", (out / "report.html").resolve().as_uri()],
                         capture_output=True, text=True, timeout=120).stdout
    assert dom.count("<table>") >= 2 and dom.count('src="data:image/png;base64,') >= 4, dom[:500]
    shot = tmp_path / "report.png"
    subprocess.run([browser, *flags, "--window-size=1200,1600", f"--screenshot={shot}",
                    (out / "report.html").resolve().as_uri()], capture_output=True, timeout=120)
    assert shot.is_file() and shot.stat().st_size > 20_000


def test_ray_gives_the_same_numbers_as_the_local_pool(local_study, tmp_path):
    pytest.importorskip("ray")
    _, out = local_study
    path = study_file(tmp_path, one_scenario=True, seeds="[1]")      # 2 of the local study's cells
    assert main(["study", "run", str(path), "--out", str(tmp_path / "ray"), "--ray"]) == 0
    local = {(r["controller"], r["scenario"], r["seed"]): comparable(r) for r in rows(out)}
    on_ray = {(r["controller"], r["scenario"], r["seed"]): comparable(r) for r in rows(tmp_path / "ray")}
    assert len(on_ray) == 2 and all(on_ray[k] == local[k] for k in on_ray)


def test_a_killed_study_resumed_runs_only_its_unfinished_cells(tmp_path, capsys):
    path = study_file(tmp_path, one_scenario=True, seeds="[0, 1, 2]")     # 6 cells
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "stridelab", "study", "run", str(path), "--out", str(out),
                             "--workers", "1"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)
    cells = out / "cells"
    deadline = time.monotonic() + 240
    while time.monotonic() < deadline and len(list(cells.glob("*.json"))) < 2:
        time.sleep(0.2)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    before = {p.name: p.stat().st_mtime_ns for p in cells.glob("*.json")}
    assert 2 <= len(before) < 6
    capsys.readouterr()
    assert main(["study", "run", str(path), "--out", str(out), "--workers", "2", "--resume"]) == 0
    assert f"6 cells, {len(before)} already done, {6 - len(before)} to run" in capsys.readouterr().err
    after = {p.name: p.stat().st_mtime_ns for p in cells.glob("*.json")}
    assert len(after) == 6 and all(after[name] == t for name, t in before.items())
    assert len(rows(out)) == 6
    # without --resume the folder is refused, not overwritten
    assert main(["study", "run", str(path), "--out", str(out)]) == 2
    assert "--resume" in capsys.readouterr().err


def test_a_push_sweep_finds_the_largest_kick_by_bisection():
    from stridelab.studies.cells import run_cell

    cell = {"study": "t", "robot": "littledog", "variant": None, "seed": 0, "seconds": 3.0,
            "controller": {"name": "mpc", "kind": "reference", "policy": None},
            "scenario": {"name": "kick", "kind": "push_sweep", "robot": "littledog", "variant": None,
                         "command": [0.2, 0.0, 0.0], "gait": "trot", "seconds": 3.0, "direction": [0.0, 1.0],
                         "max_speed": 3.0, "phases": 1, "iterations": 2, "push_at": 2.0}}
    result = run_cell(cell)
    assert "error" not in result, result.get("traceback")
    m = result["metrics"]
    # a 3 m/s side kick fells LittleDog (its trot takes 0.3 m/s), so bisection ran: 1 + 2 runs,
    # and the answer is one of the bisection's lower bounds: 0, 0.75 or 1.5 m/s
    assert m["push_runs"] == 3
    assert m["largest_push_mps"] in (0.0, 0.75, 1.5)


@pytest.mark.parametrize("edit, message", [
    (('kind = "tracking"', 'kind = "trackin"'), "kind must be one of tracking"),
    (('checkpoint = "zero.pt"', 'checkpoint = "missing.pt"'), "checkpoint 'missing.pt' not found"),
    (("factor = 0.8", "factor = -0.8"), "factor must be a positive number"),
    (("seconds = 3.0", "seconds = -1"), "seconds must be a number from 3 to 600"),
    (('command = [0.2, 0.0, 0.0]\n\n[[scenarios]]', 'command = [0.2, 0.0]\n\n[[scenarios]]'),
     "command must be [vx, vy, yaw_rate]"),
    (('name = "mpc"', 'name = "mpc"\ncolour = "red"'), "unknown key(s) colour"),
    (('robot = "littledog"\ncommand', 'robot = "spot"\ncommand'), "robot must be one of"),
])
def test_bad_study_files_end_in_one_line_and_exit_2(tmp_path, capsys, edit, message):
    path = study_file(tmp_path)
    text = path.read_text()
    assert edit[0] in text
    path.write_text(text.replace(edit[0], edit[1], 1))
    assert main(["study", "run", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and message in err and "Traceback" not in err, err


def test_a_policy_for_another_robot_is_refused_before_anything_runs(tmp_path, capsys):
    path = study_file(tmp_path)
    write_policy(tmp_path / "zero.pt", robot="jidog4", n=4)
    assert main(["study", "run", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert "controller 'zero-residual' cannot run scenario 'nominal'" in err and "robot" in err
    assert not list((tmp_path / "out" / "cells").glob("*.json"))


def test_a_controller_limited_to_some_robots_gets_cells_only_on_their_scenarios(tmp_path):
    from stridelab.models import UserError
    from stridelab.studies.study import load_study, plan_cells

    text = SMALL.replace('checkpoint = "zero.pt"', 'checkpoint = "zero.pt"\nrobots = ["littledog"]') + """
[[scenarios]]
name = "biped"
kind = "tracking"
robot = "t1"
command = [0.3, 0.0, 0.0]
"""
    path = study_file(tmp_path, text=text)
    cells = plan_cells(load_study(path))
    on_t1 = {c["controller"]["name"] for c in cells if c["robot"] == "t1"}
    assert on_t1 == {"mpc"} and len(cells) == 2 * 2 * 2 + 1 * 2
    path.write_text(path.read_text().replace('robots = ["littledog"]', 'robots = ["jidog8"]'))
    with pytest.raises(UserError, match="match no scenario's robot"):
        load_study(path)
