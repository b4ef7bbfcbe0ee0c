"""`stridelab compare-logs`: RMS gaps of two deploy logs, the figure, and clear errors."""
import json

import numpy as np
import pytest

from stridelab.cli import main
from stridelab.sdk.compare_logs import compare, load_log
from stridelab.sdk.messages import MODE_CUSTOM, MODE_PREPARE, MOTOR_FIELDS

NAMES = ["j0", "j1"]
PERIOD = 0.3


def synthetic_log(path, offset=0.0, dq_scale=1.0, seconds=4.0, prepare_rows=50):
    """A deploy-log-shaped file: q_j = sin(2 pi t / T + j) + offset (custom rows after prepare rows)."""
    dt = 0.002
    n = len(NAMES)
    rows, modes = [], []
    for k in range(prepare_rows + int(seconds / dt)):
        custom = k >= prepare_rows
        t = (k - prepare_rows) * dt + 10.0          # the robot's clock need not start at 0
        state = np.zeros(12 + MOTOR_FIELDS * n)
        state[0], state[1] = t, n
        for j in range(n):
            w = 2 * np.pi / PERIOD
            state[12 + MOTOR_FIELDS * j + 1] = np.sin(w * t + j) + offset if custom else 0.0
            state[12 + MOTOR_FIELDS * j + 2] = dq_scale * w * np.cos(w * t + j) if custom else 0.0
        rows.append(state)
        modes.append(MODE_CUSTOM if custom else MODE_PREPARE)
    np.savez(path, t=np.arange(len(rows)) * dt, mode=np.array(modes), low_state=np.array(rows),
             joint_names=np.array(NAMES), gait_period_s=np.array(PERIOD), robot=np.array("synthetic"))
    return path


def test_rms_gaps_of_known_differences(tmp_path):
    a = load_log(synthetic_log(tmp_path / "a.npz"))
    b = load_log(synthetic_log(tmp_path / "b.npz", offset=0.1, dq_scale=1.5))
    assert a["t"][0] == 0.0 and len(a["t"]) == 2000          # custom rows only, on the robot's clock
    r = compare(a, b)
    w = 2 * np.pi / PERIOD
    assert r["overall"]["q_rms_rad"] == pytest.approx(0.1, abs=1e-9)
    # dq gap 0.5 w cos(.): RMS 0.5 w / sqrt(2)
    assert r["overall"]["dq_rms_rad_s"] == pytest.approx(0.5 * w / np.sqrt(2), rel=1e-2)
    assert r["cycle"]["q_rms_rad"] == pytest.approx(0.1, abs=1e-6)
    assert r["cycle"]["dq_rms_rad_s"] == pytest.approx(0.5 * w / np.sqrt(2), rel=3e-2)
    same = compare(a, a)
    assert same["overall"]["q_rms_rad"] == 0.0 and same["cycle"]["dq_rms_rad_s"] == 0.0


def test_cli_writes_figure_and_json(tmp_path, capsys):
    a = synthetic_log(tmp_path / "a.npz")
    b = synthetic_log(tmp_path / "b.npz", offset=0.05)
    out = tmp_path / "fig" / "cmp.png"
    assert main(["compare-logs", str(a), str(b), "--out", str(out), "--labels", "bridge,direct"]) == 0
    assert out.stat().st_size > 10_000
    data = json.loads(out.with_suffix(".json").read_text())
    assert data["overall"]["q_rms_rad"] == pytest.approx(0.05, abs=1e-9)
    assert data["labels"] == ["bridge", "direct"] and data["period_s"] == PERIOD
    printed = capsys.readouterr().out
    assert "overall RMS gap q 0.0500 rad" in printed and "j1" in printed


def test_cli_errors_are_one_line_and_exit_2(tmp_path, capsys):
    good = synthetic_log(tmp_path / "a.npz")
    junk = tmp_path / "junk.npz"
    junk.write_text("not a log")
    other = tmp_path / "other.npz"
    np.savez(other, x=np.zeros(3))
    idle = synthetic_log(tmp_path / "idle.npz", seconds=0.0)
    cases = [
        ([str(tmp_path / "missing.npz"), str(good)], "does not exist"),
        ([str(good), str(junk)], "is not an .npz archive"),
        ([str(good), str(other)], "lacks t, mode, low_state, joint_names"),
        ([str(good), str(idle)], "0 usable Custom-mode rows"),
    ]
    for files, message in cases:
        assert main(["compare-logs", *files, "--out", str(tmp_path / "c.png")]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and message in err[0] and "Traceback" not in err[0], err
    assert main(["compare-logs", str(good), str(good), "--out", str(tmp_path / "c.pdf")]) == 2
    assert "must end in .png" in capsys.readouterr().err
