"""Terrain boards: how often the reference controller crosses a randomised board, with each estimator.

    python benchmarks/terrain_board.py [--robots littledog,jidog8] [--seeds 10] [--gaits crawl,trot]
        [--estimators truth,kf,mocap] [--no-sweep] [--budget-s 1800] [--out benchmarks/results/terrain_board.json]

Crossings: each robot walks each gait over `board:SEED` (envs/terrain.py: a 3 m board from x = 0.5 m,
heights scaled to the robot's standing height) at the gait's board speed, with each estimator
(control/in_loop.py). A crossing succeeds when the base passes x = 3.6 m (past the board's end)
without a fall; `time_to_cross_s` is when it did. Runs stop at the crossing or after
`1.6 x 3.6 m / speed` seconds. Mocap runs report the Locap pose error along the way
(`mocap_position_error_mm_*`, `mocap_angle_error_deg_*`), filter runs the estimate's error against
the simulator's truth (`estimate_xy_error_m_max`, `estimate_z_error_m_max`).

Sweep: the trot at 0.2 m/s (scaled by the standing height for other robots) for 15 s over steps of
rising height (0.3 m deep) and rough ground of rising amplitude, truth estimation: the largest
step and roughness crossed without a fall.

Runs go in a fixed priority order (plan()) and the JSON is rewritten after every run; when the wall-time
budget is spent the file says `partial: true` and lists what is left to run.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from machine import machine_info, write_results  # noqa: E402

from stridelab.control import ControllerFault, make_reference_controller  # noqa: E402
from stridelab.control.in_loop import with_estimator  # noqa: E402
from stridelab.envs import Simulator  # noqa: E402
from stridelab.models import Command, load_robot  # noqa: E402
from stridelab.studies import CommandSchedule, RunOptions, run_controller  # noqa: E402

FINISH_X = 3.6                 # m: past the board's far end (0.5 + 3.0 m)
SPEED = {"crawl": None, "trot": 0.2}      # m/s (None: the gait's nominal speed)
LITTLEDOG_HEIGHT = 0.1457
STEPS = (0.02, 0.03, 0.04, 0.05, 0.06, 0.07, 0.08)       # m on LittleDog, scaled by standing height
ROUGH = (0.02, 0.03, 0.04, 0.05, 0.06)


class _StopAtFinish:
    """Wraps a controller: once the base is past the finish, the next act() stops the run."""

    def __init__(self, inner):
        self.inner, self.control_dt, self.crossed_at = inner, inner.control_dt, None
        self.est_xy, self.est_z = [], []

    def reset(self, state):
        self.inner.reset(state)

    def act(self, state, command):
        if self.crossed_at is None and state.base_pos[0] >= FINISH_X:
            self.crossed_at = float(state.t)
        if self.crossed_at is not None:
            raise ControllerFault("crossed")
        cmd = self.inner.act(state, command)
        est = getattr(self.inner, "last_estimate", None)
        if est is not None:
            self.est_xy.append(float(np.linalg.norm(est.base_pos[:2] - state.base_pos[:2])))
            self.est_z.append(float(abs(est.base_pos[2] - state.base_pos[2])))
        return cmd

    def after_command(self):
        self.inner.after_command()

    def stats(self):
        return self.inner.stats()


def crossing(robot_name: str, gait: str, estimator: str, seed: int) -> dict:
    robot = load_robot(robot_name)
    sim = Simulator(robot, terrain=f"board:{seed}", seed=seed)
    inner = make_reference_controller(robot, gait, terrain=sim.terrain)
    vx = SPEED[gait] or inner.scheduler.gait.nominal_vx
    if gait == "trot":
        vx *= robot.spec.nominal_base_height / LITTLEDOG_HEIGHT
    ctrl = _StopAtFinish(with_estimator(inner, robot, estimator, terrain=sim.terrain, seed=seed))
    seconds = round(1.6 * FINISH_X / vx, 1)
    t0 = time.perf_counter()
    r = run_controller(sim, ctrl, CommandSchedule.constant_command(Command(vx=vx, gait=gait)), RunOptions(seconds=seconds))
    out = {"robot": robot_name, "gait": gait, "estimator": estimator, "seed": seed, "vx": round(vx, 4),
           "crossed": ctrl.crossed_at is not None and not r["fell"], "time_to_cross_s": ctrl.crossed_at,
           "fell": r["fell"], "fall_reason": r["fall_reason"], "x_reached_m": round(float(sim.data.qpos[0]), 3),
           "seconds": r["seconds"], "wall_s": round(time.perf_counter() - t0, 1),
           "min_stability_margin_m": r.get("min_stability_margin_m"), "qp_failures": r.get("qp_failures")}
    out.update({k: v for k, v in r.items() if k.startswith("mocap_") or k.startswith("terrain_")})
    if ctrl.est_xy:
        out["estimate_xy_error_m_max"] = round(max(ctrl.est_xy), 4)
        out["estimate_z_error_m_max"] = round(max(ctrl.est_z), 4)
    return out


def sweep_run(robot_name: str, terrain: str) -> dict:
    robot = load_robot(robot_name)
    scale = robot.spec.nominal_base_height / LITTLEDOG_HEIGHT
    sim = Simulator(robot, terrain=terrain)
    ctrl = make_reference_controller(robot, "trot", terrain=sim.terrain)
    r = run_controller(sim, ctrl, CommandSchedule.constant_command(Command(vx=0.2 * scale, gait="trot")),
                       RunOptions(seconds=15.0))
    return {"robot": robot_name, "terrain": terrain, "fell": r["fell"], "fall_reason": r["fall_reason"],
            "seconds": r["seconds"], "distance_m": r.get("distance_m")}


def plan(robots, seeds, gaits, estimators, sweep: bool) -> list[tuple]:
    """Runs in priority order: the first robot's truth and mocap crossings and its sweep, then the
    other robots' truth crossings and sweeps, then the filter's crossings (and any mocap left)."""
    def crossings(robot, est):
        if est not in estimators or (est == "mocap" and not load_robot(robot).spec.markers):
            return []
        return [("crossing", robot, gait, est, seed) for gait in gaits for seed in range(seeds)]

    def sweeps(robot):
        if not sweep:
            return []
        scale = load_robot(robot).spec.nominal_base_height / LITTLEDOG_HEIGHT
        return ([("sweep", robot, f"steps:{h * scale:.3f},{0.3 * scale:.3f}") for h in STEPS]
                + [("sweep", robot, f"rough:{a * scale:.3f}") for a in ROUGH])

    first, rest = robots[0], robots[1:]
    jobs = crossings(first, "truth") + crossings(first, "mocap") + sweeps(first)
    for robot in rest:
        jobs += crossings(robot, "truth") + sweeps(robot)
    for robot in robots:
        jobs += crossings(robot, "kf")
    for robot in rest:
        jobs += crossings(robot, "mocap")
    return jobs


def summarise(crossings: list[dict], sweeps: list[dict]) -> dict:
    groups: dict = {}
    for c in crossings:
        groups.setdefault(f"{c['robot']}/{c['gait']}/{c['estimator']}", []).append(c)
    out = {}
    for key, runs in groups.items():
        done = [r for r in runs if r["crossed"]]
        out[key] = {"runs": len(runs), "crossed": len(done), "success_rate": round(len(done) / len(runs), 3),
                    "falls": sum(r["fell"] for r in runs),
                    "time_to_cross_s_median": float(np.median([r["time_to_cross_s"] for r in done])) if done else None,
                    "x_reached_m_median": float(np.median([r["x_reached_m"] for r in runs]))}
        mocap = [r["mocap_position_error_mm_max"] for r in runs if r.get("mocap_position_error_mm_max") is not None]
        if mocap:
            out[key]["mocap_position_error_mm_max"] = round(max(mocap), 3)
            out[key]["mocap_angle_error_deg_max"] = round(max(r["mocap_angle_error_deg_max"] for r in runs
                                                              if r.get("mocap_angle_error_deg_max") is not None), 3)
    for robot in sorted({s["robot"] for s in sweeps}):
        mine = [s for s in sweeps if s["robot"] == robot]
        for kind in ("steps", "rough"):
            ok = [float(s["terrain"].split(":")[1].split(",")[0]) for s in mine
                  if s["terrain"].startswith(kind) and not s["fell"]]
            out[f"{robot}/trot/sweep_largest_{kind}_m"] = max(ok) if ok else None
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robots", default="littledog,jidog8")
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--gaits", default="crawl,trot")
    ap.add_argument("--estimators", default="truth,kf,mocap")
    ap.add_argument("--no-sweep", action="store_true")
    ap.add_argument("--budget-s", type=float, default=1800.0, help="stop starting runs after this much wall time")
    ap.add_argument("--out", default="benchmarks/results/terrain_board.json")
    args = ap.parse_args()
    jobs = plan(args.robots.split(","), args.seeds, args.gaits.split(","), args.estimators.split(","),
                not args.no_sweep)
    t0 = time.perf_counter()
    crossings, sweeps = [], []
    machine = machine_info()
    for k, job in enumerate(jobs):
        if time.perf_counter() - t0 > args.budget_s:
            left = jobs[k:]
            break
        if job[0] == "crossing":
            crossings.append(crossing(*job[1:]))
            print(crossings[-1], flush=True)
        else:
            sweeps.append(sweep_run(*job[1:]))
            print(sweeps[-1], flush=True)
        left = jobs[k + 1:]
        payload = {"benchmark": "terrain_board", "partial": bool(left), "left_to_run": [list(j) for j in left],
                   "finish_x_m": FINISH_X, "summary": summarise(crossings, sweeps), "crossings": crossings,
                   "sweep": sweeps, "wall_s": round(time.perf_counter() - t0, 1), "machine": machine}
        write_results(args.out, payload)


if __name__ == "__main__":
    main()
