"""The command line: outputs a newcomer relies on, and one clear message (exit 2) per mistake."""
import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from stridelab.cli import main

REPO = Path(__file__).resolve().parents[1]


def run_cli(*args):
    proc = subprocess.run([sys.executable, "-m", "stridelab", *args], capture_output=True, text=True, timeout=300)
    return proc.returncode, proc.stdout, proc.stderr


def test_robots_json_lists_every_robot_and_variant(capsys):
    assert main(["robots", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    names = {(r["name"], r["variant"]) for r in rows}
    assert {("littledog", None), ("jidog4", None), ("jidog8", None), ("t1", "retracted"), ("t1", "rested"),
            ("t1_manip", None)} <= names
    for r in rows:
        assert {"name", "variant", "dof", "mass_kg", "base_height_m", "feet"} <= set(r)
    dog = next(r for r in rows if r["name"] == "littledog")
    assert dog["dof"] == 12 and dog["feet"] == ["FL", "FR", "HL", "HR"]


def test_stand_reports_drift_and_stays_up(tmp_path):
    out = tmp_path / "stand.json"
    assert main(["stand", "--robot", "littledog", "--seconds", "1.5", "--json", str(out)]) == 0
    result = json.loads(out.read_text())
    assert result["fell"] is False
    assert abs(result["base_height_drift_m"]) < 0.01
    assert result["seconds"] == pytest.approx(1.5)


def test_show_renders_a_png(tmp_path):
    out = tmp_path / "dog.png"
    assert main(["show", "--robot", "littledog", "--out", str(out), "--width", "160", "--height", "120"]) == 0
    import imageio.v3 as iio
    image = iio.imread(out)
    assert image.shape == (120, 160, 3)
    assert image.std() > 5  # not a blank frame


@pytest.mark.parametrize("args, message", [
    (["stand", "--robot", "spot"], "unknown robot 'spot'; choose one of: "),
    (["stand", "--robot", "t1", "--variant", "folded"], "has no variant 'folded'; choose one of: retracted, rested"),
    (["stand", "--robot", "littledog", "--variant", "x"], "has no variants"),
    (["stand", "--robot", "/nonexistent/robot.toml"], "does not exist"),
    (["stand", "--robot", "littledog", "--terrain", "lava"], "unknown terrain 'lava'"),
    (["show", "--robot", "littledog", "--out", "picture.bmp"], "must end in .png"),
])
def test_user_errors_are_one_clear_message(args, message, capsys):
    assert main(args) == 2
    err = capsys.readouterr().err
    assert message in err
    assert "Traceback" not in err


def test_bad_value_is_refused_by_the_parser():
    code, _, err = run_cli("stand", "--robot", "littledog", "--seconds", "-3")
    assert code == 2 and "must be a positive number" in err and "Traceback" not in err


def _copy_littledog(tmp_path):
    src = REPO / "models" / "littledog"
    dst = tmp_path / "mydog"
    shutil.copytree(src, dst)
    return dst


def test_broken_model_file_is_a_clear_error(tmp_path, capsys):
    dst = _copy_littledog(tmp_path)
    xml = dst / "littledog.xml"
    xml.write_text(xml.read_text().replace("</worldbody>", "", 1))
    assert main(["stand", "--robot", str(dst / "littledog.toml")]) == 2
    err = capsys.readouterr().err
    assert "MuJoCo cannot load the MJCF" in err and "Traceback" not in err


def test_broken_spec_file_is_a_clear_error(tmp_path, capsys):
    dst = _copy_littledog(tmp_path)
    spec = dst / "littledog.toml"
    spec.write_text(spec.read_text().replace("effort = 3.0", "effort = 4.0", 1))
    assert main(["stand", "--robot", str(spec)]) == 2
    assert "ctrlrange" in capsys.readouterr().err
    spec.write_text("name = [unclosed")
    assert main(["stand", "--robot", str(spec)]) == 2
    assert "not valid TOML" in capsys.readouterr().err


def test_missing_mjcf_is_a_clear_error(tmp_path, capsys):
    dst = _copy_littledog(tmp_path)
    (dst / "littledog.xml").unlink()
    assert main(["robots"]) == 0  # built-ins unaffected
    capsys.readouterr()
    assert main(["stand", "--robot", str(dst / "littledog.toml")]) == 2
    assert "fix the 'mjcf' key" in capsys.readouterr().err


def test_console_script_entry_point():
    code, out, _ = run_cli("robots")
    assert code == 0 and "littledog" in out


# --- stridelab walk ----------------------------------------------------------------------------
WALK_KEYS = {"fell", "distance_m", "mean_vx", "mean_vy", "mean_yaw_rate", "vx_tracking_error", "velocity_rmse",
             "min_stability_margin_m", "mpc_solve_ms_median", "mpc_solve_ms_p99", "wbc_solve_ms_median",
             "wbc_solve_ms_p99", "real_time_factor", "qp_failures"}


def test_walk_writes_the_metrics_json_plot_and_video(tmp_path):
    out, plot, video = tmp_path / "walk.json", tmp_path / "walk.png", tmp_path / "walk.mp4"
    code = main(["walk", "--robot", "littledog", "--gait", "trot", "--seconds", "3", "--json", str(out),
                 "--plot", str(plot), "--video", str(video)])
    assert code == 0
    result = json.loads(out.read_text())
    assert WALK_KEYS <= set(result)
    assert result["command"]["vx"] == 0.3            # the gait's nominal speed from the spec
    assert plot.stat().st_size > 10_000 and video.stat().st_size > 10_000


def test_walk_jidog4_uses_the_joint_gait(tmp_path):
    out = tmp_path / "j4.json"
    assert main(["walk", "--robot", "jidog4", "--seconds", "3", "--json", str(out)]) == 0
    result = json.loads(out.read_text())
    assert result["distance_m"] > 0.3 and result["mpc_solve_ms_median"] is None


def test_walk_from_a_config_file(tmp_path):
    cfg = tmp_path / "walk.toml"
    out = tmp_path / "w.json"
    cfg.write_text(f'robot = "littledog"\ngait = "stand"\nseconds = 1.0\njson = "{out}"\n')
    assert main(["walk", "--config", str(cfg)]) == 0
    assert json.loads(out.read_text())["gait"] == "stand"


@pytest.mark.parametrize("args, message", [
    (["walk", "--robot", "littledog", "--gait", "gallop"], "choose one of: stand, crawl, walk, trot, pace, bound"),
    (["walk", "--robot", "littledog", "--vx", "5"], "beyond littledog's limit of +-0.5"),
    (["walk", "--robot", "littledog", "--push-at", "1"], "needs both --push-at"),
    (["walk", "--robot", "littledog", "--video", "a.avi"], "must end in .mp4"),
    (["walk", "--config", "/nonexistent.toml"], "not found"),
])
def test_walk_user_errors(args, message, capsys):
    assert main(args) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err


@pytest.mark.parametrize("content, message", [
    ("[[command]]\nvx = 0.1\n", "needs a time 't'"),
    ("[[command]]\nt = 1.0\n[[command]]\nt = 0.5\n", "times must start at >= 0 and increase"),
    ("[[command]]\nt = 0.0\ngait = 'moonwalk'\n", "unknown gait 'moonwalk'"),
    ("[[command]]\nt = 0.0\nspeed = 1\n", "unknown key(s) ['speed']"),
    ("[[command]\nt = 0", "malformed"),
    ("[[command]]\nt = 0.0\nvx = 3.0\n", "beyond littledog's limit"),
])
def test_malformed_commands_files(tmp_path, content, message, capsys):
    path = tmp_path / "commands.toml"
    path.write_text(content)
    assert main(["walk", "--robot", "littledog", "--commands", str(path), "--seconds", "1"]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err


def test_a_nan_in_the_state_stops_walk_with_a_message(monkeypatch, capsys):
    from stridelab.envs import Simulator
    real_state = Simulator.state
    calls = {"n": 0}

    def poisoned(self):
        calls["n"] += 1
        state = real_state(self)
        if calls["n"] > 100:
            state.base_lin_vel[0] = float("nan")
        return state

    monkeypatch.setattr(Simulator, "state", poisoned)
    assert main(["walk", "--robot", "littledog", "--seconds", "2"]) == 3
    err = capsys.readouterr().err
    assert "run stopped" in err and "NaN" in err and "Traceback" not in err


def test_walk_says_why_it_exits_non_zero(tmp_path, capsys, monkeypatch):
    import stridelab.studies as studies

    def fell(sim, controller, schedule, options):
        return {"robot": "littledog", "variant": None, "seconds": 1.234, "fell": True,
                "fall_reason": "base tilt 60 deg above 57 deg", "distance_m": 0.1}
    monkeypatch.setattr(studies, "run_controller", fell)
    assert main(["walk", "--robot", "littledog", "--seconds", "2"]) == 1
    printed = capsys.readouterr()
    assert printed.err.strip() == "stridelab walk: exit code 1: the robot fell at 1.23 s (base tilt 60 deg above 57 deg)"
    assert "FELL" in printed.out


def test_walk_logs_progress_lines_when_stderr_is_not_a_terminal(monkeypatch, capsys):
    import stridelab.cli as cli

    monkeypatch.setattr(cli, "PROGRESS_EVERY_S", 0.0)       # a line at every update, not every 5 s
    assert main(["walk", "--robot", "littledog", "--seconds", "0.5"]) == 0
    lines = [ln for ln in capsys.readouterr().err.splitlines() if ln.startswith("walk littledog trot: ")]
    assert len(lines) >= 5, lines
    assert "real time, ETA" in lines[0]
    done = [float(ln.split(": ")[1].split("/")[0]) for ln in lines]
    assert done == sorted(done) and 0.35 <= done[-1] <= 0.5     # reported every 0.1 s of sim time


def test_a_reader_that_stops_reading_is_not_a_traceback():
    import os

    read_end, write_end = os.pipe()
    os.close(read_end)                     # `| head` that has already gone: every write fails
    proc = subprocess.run([sys.executable, "-m", "stridelab", "robots", "--json"], stdout=write_end,
                          stderr=subprocess.PIPE, text=True, timeout=120)
    os.close(write_end)
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stderr and "BrokenPipe" not in proc.stderr
