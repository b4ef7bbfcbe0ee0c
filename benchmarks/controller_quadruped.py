"""The quadruped reference controller's acceptance runs, at full length, on one core.

    python benchmarks/controller_quadruped.py [--out benchmarks/results/controller_quadruped.json]

Every run reports the metrics of docs/metrics.md (walk's JSON keys); each acceptance target
is checked against the measured value and listed with `pass` true or false. Nothing is tuned here:
the controllers run with their defaults, exactly as `stridelab walk` does.
"""
from __future__ import annotations

import os
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from acceptance import acceptance_main  # noqa: E402

from stridelab.control import make_reference_controller  # noqa: E402
from stridelab.envs import Simulator  # noqa: E402
from stridelab.models import Command, load_robot  # noqa: E402
from stridelab.studies import CommandSchedule, RunOptions, load_commands, run_controller  # noqa: E402

SCRIPT = """
[[command]]
t = 0.0
gait = "stand"
[[command]]
t = 2.0
gait = "crawl"
vx = 0.08
[[command]]
t = 14.0
gait = "trot"
vx = 0.2
[[command]]
t = 19.0
yaw_rate = 0.5
[[command]]
t = 24.0
gait = "stand"
vx = 0.0
yaw_rate = 0.0
"""

# The real-time factor moves by +-25% from one minute to the next on this project's 2-core
# machines (the README's speed notes): the LittleDog trot is timed three more times, spread over
# the benchmark, and the target counts as held only if every one of the four runs meets it.
SPEED_REPEATS = ["littledog_trot_speed_2", "littledog_trot_speed_3", "littledog_trot_speed_4"]
TROT = ("littledog", "trot", 0.3, 0.0, 20.0, None, None)

# name, robot, gait, vx, yaw_rate, seconds, push (t, (vx, vy)) or None, script or None
RUNS = [
    ("littledog_crawl", "littledog", "crawl", 0.08, 0.0, 30.0, None, None),
    ("littledog_trot", *TROT),
    (SPEED_REPEATS[0], *TROT),
    ("littledog_trot_turn", "littledog", "trot", 0.2, 0.5, 20.0, None, None),
    ("littledog_walk", "littledog", "walk", 0.15, 0.0, 20.0, None, None),
    (SPEED_REPEATS[1], *TROT),
    ("littledog_pace", "littledog", "pace", 0.15, 0.0, 20.0, None, None),
    ("littledog_bound", "littledog", "bound", 0.3, 0.0, 20.0, None, None),
    (SPEED_REPEATS[2], *TROT),
    ("littledog_trot_push", "littledog", "trot", 0.2, 0.0, 10.0, (5.0, (0.0, 0.3)), None),
    ("littledog_script", "littledog", "stand", 0.0, 0.0, 28.0, None, SCRIPT),
    ("jidog8_trot", "jidog8", "trot", 0.3, 0.0, 20.0, None, None),
    ("jidog4_trot", "jidog4", "trot", 0.3, 0.0, 20.0, None, None),
]


def run(name, robot_name, gait, vx, yaw_rate, seconds, push, script):
    robot = load_robot(robot_name)
    sim = Simulator(robot)
    command = Command(vx=vx, yaw_rate=yaw_rate, gait=gait)
    if script:
        with tempfile.NamedTemporaryFile("w", suffix=".toml", delete=False) as f:
            f.write(script)
        schedule = load_commands(f.name, robot.spec, command)
        os.unlink(f.name)
    else:
        schedule = CommandSchedule.constant_command(command)
    controller = make_reference_controller(robot, gait)
    options = RunOptions(seconds=seconds)
    if push:
        options.push_at, options.push_vel = push
    t0 = time.perf_counter()
    result = run_controller(sim, controller, schedule, options)
    result["wall_s"] = round(time.perf_counter() - t0, 2)
    result["command"] = {"gait": gait, "vx": vx, "yaw_rate": yaw_rate, "push": push, "scripted": bool(script)}
    return result


def check(results: dict) -> list[dict]:
    """The acceptance targets against the measured values."""
    r = results
    t = []

    def add(target, run, key, value, ok):
        t.append({"target": target, "run": run, "key": key, "measured": value, "pass": bool(ok)})

    def fell(name):
        return r[name]["fell"]

    crawl = r["littledog_crawl"]
    add("crawl 0.08 m/s 30 s: no fall", "littledog_crawl", "fell", crawl["fell"], not crawl["fell"])
    add("crawl: vx_tracking_error <= 0.25", "littledog_crawl", "vx_tracking_error", crawl.get("vx_tracking_error"),
        (crawl.get("vx_tracking_error") or 9) <= 0.25)
    add("crawl: min stability margin >= 0.005 m whenever a leg is in the air", "littledog_crawl",
        "min_stability_margin_leg_up_m", crawl.get("min_stability_margin_leg_up_m"),
        (crawl.get("min_stability_margin_leg_up_m") or -9) >= 0.005)
    trot = r["littledog_trot"]
    add("trot 0.3 m/s 20 s: no fall", "littledog_trot", "fell", trot["fell"], not trot["fell"])
    add("trot: vx_tracking_error <= 0.20", "littledog_trot", "vx_tracking_error", trot.get("vx_tracking_error"),
        (trot.get("vx_tracking_error") or 9) <= 0.20)
    turn = r["littledog_trot_turn"]
    yaw = turn.get("mean_yaw_rate")
    add("trot 0.2 m/s + 0.5 rad/s: mean_yaw_rate within 25%", "littledog_trot_turn", "mean_yaw_rate", yaw,
        yaw is not None and not turn["fell"] and abs(yaw - 0.5) <= 0.125)
    for name in ("littledog_walk", "littledog_pace"):
        add(f"{name.split('_')[1]} 0.15 m/s 20 s: no fall", name, "fell", r[name]["fell"], not fell(name))
    add("trot 0.2 m/s survives a 0.3 m/s lateral kick at t = 5 s", "littledog_trot_push", "fell",
        r["littledog_trot_push"]["fell"], not fell("littledog_trot_push"))
    add("scripted stand -> crawl -> trot -> turn -> stand: no fall", "littledog_script", "fell",
        r["littledog_script"]["fell"], not fell("littledog_script"))
    j8 = r["jidog8_trot"]
    add("Ji-Dog 8 trot 20 s at its spec speed (0.3 m/s >= half a leg length per s): no fall", "jidog8_trot", "fell",
        j8["fell"], not j8["fell"])
    add("Ji-Dog 8: vx_tracking_error <= 0.25", "jidog8_trot", "vx_tracking_error", j8.get("vx_tracking_error"),
        (j8.get("vx_tracking_error") or 9) <= 0.25)
    j4 = r["jidog4_trot"]
    add("Ji-Dog 4: >= one body length (0.6 m) in 20 s, no fall", "jidog4_trot", "distance_m", j4["distance_m"],
        j4["distance_m"] >= 0.6 and not j4["fell"])
    add("speed, LittleDog trot, one core: mpc_solve_ms_median <= 1.0", "littledog_trot", "mpc_solve_ms_median",
        trot["mpc_solve_ms_median"], trot["mpc_solve_ms_median"] <= 1.0)
    add("speed: wbc_solve_ms_median <= 0.2", "littledog_trot", "wbc_solve_ms_median", trot["wbc_solve_ms_median"],
        trot["wbc_solve_ms_median"] <= 0.2)
    timed = ["littledog_trot"] + [n for n in SPEED_REPEATS if n in r]
    rtfs = [r[n]["real_time_factor"] for n in timed]
    add(f"speed: real_time_factor >= 5 in every one of the {len(timed)} LittleDog trot runs (the lowest; all: "
        f"{', '.join(str(x) for x in rtfs)})", "littledog_trot", "real_time_factor", min(rtfs), min(rtfs) >= 5)
    # the repeats walk the same walk: the same distance to the bit, or the timing is not all that moved
    add("the timed trot runs walk bit-identically", "littledog_trot", "distance_m",
        [r[n]["distance_m"] for n in timed], len({r[n]["distance_m"] for n in timed}) == 1)
    return t


def line(name: str, r: dict) -> str:
    return (f"{name:<22} fell={r['fell']!s:<5} dist {r['distance_m']:.2f} m  vx {r.get('mean_vx') or 0:.3f}  "
            f"err {r.get('vx_tracking_error') if r.get('vx_tracking_error') is not None else '-'}  "
            f"rtf {r['real_time_factor']}  ({r['wall_s']} s)")


def main() -> int:
    return acceptance_main("controller_quadruped", __doc__, RUNS, run, line, check, targets_on_subset=False)


if __name__ == "__main__":
    sys.exit(main())
