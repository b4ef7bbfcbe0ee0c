"""The humanoid reference controller's acceptance runs, at full length, on one core.

    python benchmarks/controller_humanoid.py [--out benchmarks/results/controller_humanoid.json]
                                             [--only RUN,RUN]

Besides the acceptance runs, the humanoid-baseline runs: 0.5 m/s walking, 0.2 m/s sideways, 0.5 rad/s
turning, 0.5 m/s lateral kicks at 8 phases of the gait (walking 0.3 m/s), 0.8 m/s reported,
t1_manip at 0.3 m/s, a 0.1 rad slope and rough:0.02 ground; targets on joint limits (none
passed, the ankle on its stop <= 5% of ticks) and loop speed (MPC <= 0.4 ms, >= 5x real time).

Every run reports the metrics of docs/metrics.md (walk's JSON keys); each acceptance target
is checked against the measured value and listed with `pass` true or false. Nothing is tuned here:
the controllers run with their defaults, exactly as `stridelab walk --robot t1 ...` does.

The arms study (the seed's hypothesis: the arm configuration moves the CoM and changes how hard
the ankles work) compares retracted vs rested walking at 0.3 m/s: CoM offset from the feet's
centre (heading frame, mean over the scored window), vx_tracking_error, RMS ankle torque (pitch and
roll joints, the torque the motors applied) and min_stability_margin_m.
"""
from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from acceptance import acceptance_main  # noqa: E402

from stridelab.control import make_reference_controller  # noqa: E402
from stridelab.envs import Simulator  # noqa: E402
from stridelab.models import Command, load_robot  # noqa: E402
from stridelab.studies import CommandSchedule, RunOptions, run_controller  # noqa: E402

SETTLE_S = 2.0          # docs/metrics.md: statistics skip the first 2 s
KICK = (0.0, 0.3)       # the acceptance run's lateral velocity kick (m/s, world frame)

# name, robot, variant, gait, vx, vy, yaw_rate, seconds, push (t, (vx, vy)) or None
RUNS = []
for _v in ("retracted", "rested"):
    RUNS += [
        (f"t1_{_v}_stand", "t1", _v, "stand", 0.0, 0.0, 0.0, 30.0, None),
        (f"t1_{_v}_step", "t1", _v, "step", 0.0, 0.0, 0.0, 20.0, None),
        (f"t1_{_v}_walk", "t1", _v, "walk", 0.3, 0.0, 0.0, 20.0, None),
        (f"t1_{_v}_backward", "t1", _v, "walk", -0.15, 0.0, 0.0, 10.0, None),
        (f"t1_{_v}_sideways", "t1", _v, "walk", 0.0, 0.1, 0.0, 10.0, None),
        (f"t1_{_v}_turn", "t1", _v, "walk", 0.0, 0.0, 0.3, 10.0, None),
        (f"t1_{_v}_stand_kick", "t1", _v, "stand", 0.0, 0.0, 0.0, 10.0, (5.0, KICK)),
        (f"t1_{_v}_walk_kick", "t1", _v, "walk", 0.2, 0.0, 0.0, 10.0, (5.0, KICK)),
    ]
RUNS += [
    ("t1_manip_stand", "t1_manip", None, "stand", 0.0, 0.0, 0.0, 30.0, None),
    ("t1_manip_walk", "t1_manip", None, "walk", 0.2, 0.0, 0.0, 20.0, None),
]
# The walking targets a humanoid baseline is held to (faster, sideways, turning, kicks at every
# phase of the gait, slopes and rough ground); a run may name its terrain as a tenth field.
KICK_PHASES = 8
KICK_SPEED = 0.5
for _v in ("retracted", "rested"):
    RUNS += [
        (f"t1_{_v}_walk_0.5", "t1", _v, "walk", 0.5, 0.0, 0.0, 20.0, None),
        (f"t1_{_v}_sideways_0.2", "t1", _v, "walk", 0.0, 0.2, 0.0, 20.0, None),
        (f"t1_{_v}_turn_0.5", "t1", _v, "walk", 0.0, 0.0, 0.5, 20.0, None),
    ]
    # kicks 1/8 of the 1.2 s gait period apart, from 5 s, walking at 0.3 m/s
    RUNS += [(f"t1_{_v}_kick_{KICK_SPEED}_phase{k}", "t1", _v, "walk", 0.3, 0.0, 0.0, 9.0,
              (round(5.0 + k * 1.2 / KICK_PHASES, 3), (0.0, KICK_SPEED))) for k in range(KICK_PHASES)]
RUNS += [
    ("t1_retracted_walk_0.8", "t1", "retracted", "walk", 0.8, 0.0, 0.0, 20.0, None),
    ("t1_manip_walk_0.3", "t1_manip", None, "walk", 0.3, 0.0, 0.0, 20.0, None),
    ("t1_retracted_slope_0.1", "t1", "retracted", "walk", 0.3, 0.0, 0.0, 20.0, None, "slope:0.1"),
    ("t1_retracted_rough_0.02", "t1", "retracted", "walk", 0.3, 0.0, 0.0, 20.0, None, "rough:0.02"),
]
STUDY_RUNS = ("t1_retracted_walk", "t1_rested_walk")


class StudyRecorder:
    """Wraps a controller's act() to sample, every `every` ticks after the settle window, the
    CoM offset from the feet's centre (heading frame) and the ankle torques the motors apply."""

    def __init__(self, controller, robot, every: int = 5):
        self.controller, self.every = controller, every
        names = robot.spec.joint_names
        self.ankles = np.array([i for i, n in enumerate(names) if "ankle" in n])
        self.effort = robot.spec.effort
        self.offsets, self.ankle_tau = [], []
        self._act, self._tick = controller.act, 0
        controller.act = self.act

    def act(self, state, command):
        cmd = self._act(state, command)
        self._tick += 1
        if state.t >= SETTLE_S and self._tick % self.every == 0:
            dyn = self.controller.dyn
            c, s = np.cos(state.yaw), np.sin(state.yaw)
            d = dyn.com[:2] - dyn.foot_pos[:, :2].mean(axis=0)
            self.offsets.append((c * d[0] + s * d[1], -s * d[0] + c * d[1]))
            tau = cmd.tau_ff + cmd.kp * (cmd.q_des - state.q) + cmd.kd * (cmd.dq_des - state.dq)
            self.ankle_tau.append(np.clip(tau, -self.effort, self.effort)[self.ankles])
        return cmd

    def summary(self) -> dict:
        off = np.array(self.offsets) if self.offsets else np.zeros((1, 2))
        tau = np.array(self.ankle_tau) if self.ankle_tau else np.zeros((1, len(self.ankles)))
        return {"com_offset_x_m": float(off[:, 0].mean()), "com_offset_y_m": float(off[:, 1].mean()),
                "rms_ankle_torque_nm": float(np.sqrt(np.mean(tau ** 2)))}


def run(name, robot_name, variant, gait, vx, vy, yaw_rate, seconds, push, terrain="flat"):
    robot = load_robot(robot_name, variant)
    sim = Simulator(robot, terrain=terrain)
    command = Command(vx=vx, vy=vy, yaw_rate=yaw_rate, gait=gait)
    controller = make_reference_controller(robot, gait, terrain=sim.terrain)
    study = StudyRecorder(controller, robot) if name in STUDY_RUNS else None
    options = RunOptions(seconds=seconds)
    if push:
        options.push_at, options.push_vel = push
    t0 = time.perf_counter()
    result = run_controller(sim, controller, CommandSchedule.constant_command(command), options)
    result["wall_s"] = round(time.perf_counter() - t0, 2)
    result["command"] = {"gait": gait, "vx": vx, "vy": vy, "yaw_rate": yaw_rate, "push": push, "terrain": terrain}
    heights = np.array(options.trace["height"])
    t = np.array(options.trace["t"])
    scored = heights[t >= SETTLE_S] if np.any(t >= SETTLE_S) else heights
    result["max_height_error_m"] = float(np.max(np.abs(scored - robot.spec.nominal_base_height))) if len(scored) else None
    if study is not None:
        result["study"] = study.summary()
    return result


def check(r: dict) -> list[dict]:
    """The acceptance targets against the measured values (missing runs are skipped)."""
    t = []

    def add(target, run, key, value, ok):
        t.append({"target": target, "run": run, "key": key, "measured": value, "pass": bool(ok)})

    def ok_run(name):
        return name in r and not r[name]["fell"]

    for v in ("retracted", "rested"):
        n = f"t1_{v}_stand"
        if n in r:
            add(f"T1 {v}: stand 30 s, no fall", n, "fell", r[n]["fell"], ok_run(n))
            h = r[n]["max_height_error_m"]
            add(f"T1 {v}: stand, trunk height within 2 cm of the spec's", n, "max_height_error_m", h,
                h is not None and h <= 0.02 and ok_run(n))
        for suffix, label in (("step", "step in place 20 s"), ("backward", "walk backward 0.15 m/s 10 s"),
                              ("sideways", "walk sideways 0.1 m/s 10 s"), ("turn", "turn 0.3 rad/s 10 s"),
                              ("stand_kick", "standing, survives a 0.3 m/s lateral kick"),
                              ("walk_kick", "walking 0.2 m/s, survives a 0.3 m/s lateral kick")):
            n = f"t1_{v}_{suffix}"
            if n in r:
                add(f"T1 {v}: {label}: no fall", n, "fell", r[n]["fell"], ok_run(n))
        n = f"t1_{v}_walk"
        if n in r:
            add(f"T1 {v}: walk forward 0.3 m/s 20 s: no fall", n, "fell", r[n]["fell"], ok_run(n))
            e = r[n].get("vx_tracking_error")
            add(f"T1 {v}: walk 0.3 m/s: vx_tracking_error <= 0.25", n, "vx_tracking_error", e,
                e is not None and e <= 0.25 and ok_run(n))
    for n, label in (("t1_manip_stand", "t1_manip: stand 30 s"), ("t1_manip_walk", "t1_manip: walk 0.2 m/s 20 s")):
        if n in r:
            add(f"{label}: no fall", n, "fell", r[n]["fell"], ok_run(n))
    strict_targets(r, add, ok_run)
    speed_targets(r, add, mpc_ms=2.0, rtf=2.0, wbc_ms=1.0)
    return t


def strict_targets(r: dict, add, ok_run) -> None:
    """The humanoid-baseline targets: speed and accuracy, kicks at every phase, terrain, joint
    limits, loop speed."""
    def within(n, key, want, share):
        v = r[n].get(key)
        return v is not None and abs(v - want) <= share * abs(want) and ok_run(n)

    for v in ("retracted", "rested"):
        n = f"t1_{v}_walk_0.5"
        if n in r:
            e, rmse = r[n].get("vx_tracking_error"), r[n].get("velocity_rmse")
            add(f"T1 {v}: walk 0.5 m/s 20 s: no fall", n, "fell", r[n]["fell"], ok_run(n))
            add(f"T1 {v}: walk 0.5 m/s: vx_tracking_error <= 0.05", n, "vx_tracking_error", e,
                e is not None and e <= 0.05 and ok_run(n))
            add(f"T1 {v}: walk 0.5 m/s: velocity_rmse <= 0.20", n, "velocity_rmse", rmse,
                rmse is not None and rmse <= 0.20 and ok_run(n))
        n = f"t1_{v}_walk"
        if n in r:
            e = r[n].get("vx_tracking_error")
            add(f"T1 {v}: walk 0.3 m/s: vx_tracking_error <= 0.05", n, "vx_tracking_error", e,
                e is not None and e <= 0.05 and ok_run(n))
        n = f"t1_{v}_sideways_0.2"
        if n in r:
            add(f"T1 {v}: sideways 0.2 m/s within 10%", n, "mean_vy", r[n].get("mean_vy"), within(n, "mean_vy", 0.2, 0.1))
        n = f"t1_{v}_turn_0.5"
        if n in r:
            add(f"T1 {v}: turn 0.5 rad/s within 10%", n, "mean_yaw_rate", r[n].get("mean_yaw_rate"),
                within(n, "mean_yaw_rate", 0.5, 0.1))
        kicks = [k for k in r if k.startswith(f"t1_{v}_kick_{KICK_SPEED}_phase")]
        if kicks:
            survived = sum(ok_run(k) for k in kicks)
            add(f"T1 {v}: walking 0.3 m/s, {KICK_SPEED} m/s lateral kicks at {KICK_PHASES} phases: survives all",
                kicks[0], "kicks_survived", f"{survived} of {len(kicks)}", survived == len(kicks) == KICK_PHASES)
    n = "t1_retracted_walk_0.8"
    if n in r:
        add("T1 retracted: walk 0.8 m/s (reported): no fall", n, "fell", r[n]["fell"], ok_run(n))
    n = "t1_manip_walk_0.3"
    if n in r:
        add("t1_manip: walk 0.3 m/s within 10%", n, "mean_vx", r[n].get("mean_vx"), within(n, "mean_vx", 0.3, 0.1))
    for n, label in (("t1_retracted_slope_0.1", "slope:0.1 up"), ("t1_retracted_rough_0.02", "rough:0.02")):
        if n in r:
            e = r[n].get("vx_tracking_error")
            add(f"T1 retracted: {label}, 0.3 m/s 20 s: no fall, vx_tracking_error <= 0.15", n, "vx_tracking_error", e,
                e is not None and e <= 0.15 and ok_run(n))
    excess = max((x.get("joint_limit_excess_max_rad") or 0.0 for x in r.values()), default=0.0)
    add("no joint past its limit in any run (joint_limit_excess_max_rad, max over runs)", "all",
        "joint_limit_excess_max_rad", excess, excess <= 0.0)
    ankle = [(x.get("joint_on_stop_share_max") or 0.0, n) for n, x in r.items()
             if "ankle" in (x.get("joint_on_stop_joint") or "")]
    worst = max(ankle, default=(0.0, "all"))
    add("the ankle on its stop in <= 5% of ticks (max over runs)", worst[1], "joint_on_stop_share_max", worst[0],
        worst[0] <= 0.05)
    speed_targets(r, add, mpc_ms=0.4, rtf=5.0)


def speed_targets(r: dict, add, mpc_ms: float, rtf: float, wbc_ms: float | None = None) -> None:
    """The loop's speed on the T1's 0.3 m/s walk, one core."""
    n = "t1_retracted_walk"
    if n not in r:
        return
    s = r[n]
    add(f"speed, T1 walk 0.3 m/s, one core: mpc_solve_ms_median <= {mpc_ms}", n, "mpc_solve_ms_median",
        s["mpc_solve_ms_median"], (s["mpc_solve_ms_median"] or 9e9) <= mpc_ms)
    if wbc_ms is not None:
        add(f"speed: wbc_solve_ms_median <= {wbc_ms}", n, "wbc_solve_ms_median", s["wbc_solve_ms_median"],
            (s["wbc_solve_ms_median"] or 9e9) <= wbc_ms)
    add(f"speed: real_time_factor >= {rtf:g}", n, "real_time_factor", s["real_time_factor"],
        (s["real_time_factor"] or 0) >= rtf)


def arms_table(r: dict) -> list[dict]:
    rows = []
    for v in ("retracted", "rested"):
        n = f"t1_{v}_walk"
        if n in r and "study" in r[n]:
            s = r[n]["study"]
            rows.append({"variant": v, "fell": r[n]["fell"],
                         "com_offset_x_m": round(s["com_offset_x_m"], 4), "com_offset_y_m": round(s["com_offset_y_m"], 4),
                         "vx_tracking_error": r[n].get("vx_tracking_error"),
                         "rms_ankle_torque_nm": round(s["rms_ankle_torque_nm"], 3),
                         "min_stability_margin_m": r[n].get("min_stability_margin_m")})
    return rows


def line(name: str, r: dict) -> str:
    return (f"{name:<26} fell={r['fell']!s:<5} {r['seconds']:5.1f} s  dist {r['distance_m']:.2f} m  "
            f"vx {r.get('mean_vx') or 0:.3f} vy {r.get('mean_vy') or 0:.3f} yaw {r.get('mean_yaw_rate') or 0:.3f}  "
            f"err {r.get('vx_tracking_error') if r.get('vx_tracking_error') is not None else '-'}  "
            f"qp_fail {r['qp_failures']}  rtf {r['real_time_factor']}  ({r['wall_s']} s)")


def arms_rows(results: dict) -> dict:
    rows = arms_table(results)
    for row in rows:
        print("  arms:", row)
    return {"arms_study": rows}


def main() -> int:
    return acceptance_main("controller_humanoid", __doc__, RUNS, run, line, check, extra=arms_rows)


if __name__ == "__main__":
    sys.exit(main())
