"""The nonlinear MPC beside the convex one, on one core: where linearisation hurts, and what it costs.

    python benchmarks/mpc_compare.py [--out benchmarks/results/mpc_compare.json] [--seeds 0,1,2]
                                     [--only acceptance,compare,t1]

Three parts (docs/mpc.md reads them):

- acceptance: benchmarks/controller_quadruped.py's runs and targets with the nonlinear MPC in the
  stack (its speed rows are the convex MPC's targets; this benchmark's own are below);
- compare: both MPCs on the same seeds (a seed perturbs the initial joint angles, as the study
  tool's cells do), LittleDog: trot 0.3 m/s turning 1.5 rad/s; trot 0.2 m/s kicked sideways by 0.8
  and by 1.0 m/s at t = 5 s; the residual benchmark's payload (torso x1.6, its CoM +20 mm x, +8 mm
  y, friction 0.5) at 0.25 m/s; trot 0.3 m/s on `slope:0.25` and on `steps:0.05,0.3`. Each
  scenario lists falls per MPC, the tracking keys over the seeds, and which MPC wins (fewer falls,
  then the lower velocity_rmse by more than 5%);
- t1: the Booster T1's walk with each MPC (its biped MPC, flat soles, 10 x 60 ms).

Speed: mpc_solve_ms_median and _p99 (docs/metrics.md: the whole MPC update) at horizon 10 over
every LittleDog run of a part, and real_time_factor of the timed flat trot. The load average of
the machine before and after is stored: the figures are worst-case on a loaded machine.
"""
from __future__ import annotations

import argparse
import functools
import os
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import controller_quadruped  # noqa: E402
from machine import machine_info, pin_to_one_core, write_results  # noqa: E402

import numpy as np  # noqa: E402

from stridelab.control import make_reference_controller  # noqa: E402
from stridelab.envs import Simulator  # noqa: E402
from stridelab.envs.randomization import Perturbation  # noqa: E402
from stridelab.models import Command, load_robot  # noqa: E402
from stridelab.studies import CommandSchedule, RunOptions, run_controller  # noqa: E402

KINDS = ("convex", "nonlinear")
INIT_PERTURB_RAD = 0.03          # as the study tool's cells (studies/cells.py)
KEYS = ("fell", "fall_reason", "seconds", "distance_m", "mean_vx", "mean_vy", "mean_yaw_rate", "vx_tracking_error",
        "velocity_rmse", "vx_rmse", "vy_rmse", "yaw_rate_rmse", "min_stability_margin_m", "mpc_solve_ms_median",
        "mpc_solve_ms_p99", "wbc_solve_ms_median", "real_time_factor", "qp_failures")

# name -> robot, terrain, (vx, vy, yaw_rate), seconds, push (t, (vx, vy)) or None, perturbation or None
SCENARIOS = {
    "turn_1.5": ("littledog", "flat", (0.3, 0.0, 1.5), 10.0, None, None),
    "kick_0.8": ("littledog", "flat", (0.2, 0.0, 0.0), 10.0, (5.0, (0.0, 0.8)), None),
    "kick_1.0": ("littledog", "flat", (0.2, 0.0, 0.0), 10.0, (5.0, (0.0, 1.0)), None),
    "payload": ("littledog", "flat", (0.25, 0.0, 0.0), 10.0, None,
                {"base_mass_scale": 1.6, "com_offset": (0.02, 0.008, 0.0), "friction": 0.5}),
    "slope_0.25": ("littledog", "slope:0.25", (0.3, 0.0, 0.0), 10.0, None, None),
    "steps_0.05_0.3": ("littledog", "steps:0.05,0.3", (0.3, 0.0, 0.0), 10.0, None, None),
}
TARGET_MEDIAN_MS, TARGET_P99_MS, TARGET_RTF = 3.0, 6.0, 2.0


def one_run(robot_name, terrain, command, seconds, push, perturbation, mpc, seed, gait=None):
    robot = load_robot(robot_name)
    sim = Simulator(robot, terrain=terrain, seed=seed)
    sim.reset(perturb=INIT_PERTURB_RAD, seed=seed)
    if perturbation:
        Perturbation(**perturbation).apply(sim)
    gait = gait or ("trot" if robot.spec.kind == "quadruped" else "walk")
    controller = make_reference_controller(robot, gait, terrain=sim.terrain, mpc=mpc)
    options = RunOptions(seconds=seconds)
    if push:
        options.push_at, options.push_vel = push
    vx, vy, wz = command
    t0 = time.perf_counter()
    result = run_controller(sim, controller, CommandSchedule.constant_command(Command(vx=vx, vy=vy, yaw_rate=wz,
                                                                                      gait=gait)), options)
    out = {k: result.get(k) for k in KEYS}
    out["wall_s"] = round(time.perf_counter() - t0, 2)
    out["compiled_model"] = bool(getattr(controller.mpc, "native", False))
    out["solve_ms"] = [float(t) for t in controller.mpc_times if t > 0]
    return out


def _stats(times: list) -> dict:
    return {"mpc_solve_ms_median": float(np.median(times)) if times else None,
            "mpc_solve_ms_p99": float(np.percentile(times, 99)) if times else None, "solves": len(times)}


def _mean(runs, key):
    vals = [r[key] for r in runs if r.get(key) is not None and not r["fell"]]
    return float(np.mean(vals)) if vals else None


def compare(seeds: list[int]) -> dict:
    out = {}
    for name, (robot, terrain, command, seconds, push, pert) in SCENARIOS.items():
        row = {"robot": robot, "terrain": terrain, "command": command, "seconds": seconds, "push": push,
               "perturbation": pert, "seeds": seeds}
        for kind in KINDS:
            runs = [one_run(robot, terrain, command, seconds, push, pert, kind, seed) for seed in seeds]
            row[kind] = {"falls": sum(r["fell"] for r in runs),
                         **{f"mean_{k}": _mean(runs, k) for k in ("velocity_rmse", "yaw_rate_rmse", "mean_vx",
                                                                  "mean_yaw_rate", "vx_tracking_error")},
                         "runs": runs}
            print(f"{name:<16} {kind:<9} falls {row[kind]['falls']}/{len(seeds)}  "
                  f"velocity_rmse {row[kind]['mean_velocity_rmse']}  yaw_rate {row[kind]['mean_mean_yaw_rate']}  "
                  f"({sum(r['wall_s'] for r in runs):.0f} s)", flush=True)
        a, b = row["convex"], row["nonlinear"]
        if a["falls"] != b["falls"]:
            row["winner"] = "convex" if a["falls"] < b["falls"] else "nonlinear"
            row["why"] = "fewer falls"
        elif a["mean_velocity_rmse"] is None or b["mean_velocity_rmse"] is None:
            row["winner"], row["why"] = "tie", "both fell on every seed"
        else:
            ra, rb = a["mean_velocity_rmse"], b["mean_velocity_rmse"]
            if abs(ra - rb) <= 0.05 * max(ra, rb):
                row["winner"], row["why"] = "tie", "same falls, velocity_rmse within 5%"
            else:
                row["winner"] = "convex" if ra < rb else "nonlinear"
                row["why"] = "same falls, lower velocity_rmse"
        out[name] = row
    return out


def acceptance() -> dict:
    """controller_quadruped's runs, with the nonlinear MPC in every MPC + WBC stack."""
    controller_quadruped.make_reference_controller = functools.partial(make_reference_controller, mpc="nonlinear")
    runs = {}
    for spec in controller_quadruped.RUNS:
        runs[spec[0]] = controller_quadruped.run(*spec)
        print("acceptance " + controller_quadruped.line(spec[0], runs[spec[0]]), flush=True)
    targets = controller_quadruped.check(runs)
    for t in targets:
        if t["target"].startswith("speed"):
            t["note"] = "the convex MPC's speed target; the nonlinear MPC's are in `targets`"
    return {"runs": runs, "targets": targets}


def t1(seeds: list[int]) -> dict:
    out = {}
    for kind in KINDS:
        runs = [one_run("t1", "flat", (0.3, 0.0, 0.0), 10.0, None, None, kind, seed) for seed in seeds]
        out[kind] = {"falls": sum(r["fell"] for r in runs), "mean_vx_tracking_error": _mean(runs, "vx_tracking_error"),
                     **_stats([t for r in runs for t in r["solve_ms"]]), "runs": runs}
        print(f"t1 walk 0.3 m/s  {kind:<9} falls {out[kind]['falls']}/{len(seeds)}  "
              f"vx err {out[kind]['mean_vx_tracking_error']}  solve median {out[kind]['mpc_solve_ms_median']}", flush=True)
    return out


def prebuild() -> None:
    """Build (or load) the nonlinear MPC's compiled models before any run is timed."""
    for name in ("littledog", "jidog8", "t1"):
        robot = load_robot(name)
        controller = make_reference_controller(robot, "trot" if robot.spec.kind == "quadruped" else "walk",
                                               mpc="nonlinear")
        controller.mpc.model_for(tuple(f.type == "flat" for f in robot.spec.feet))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(Path(__file__).resolve().parent / "results" / "mpc_compare.json"))
    ap.add_argument("--seeds", default="0,1,2")
    ap.add_argument("--only", default="acceptance,compare,t1")
    args = ap.parse_args()
    try:
        seeds = [int(s) for s in args.seeds.split(",")]
    except ValueError:
        ap.error(f"--seeds {args.seeds!r}: give whole numbers separated by commas, e.g. 0,1,2")
    parts = args.only.split(",")
    unknown = sorted(set(parts) - {"acceptance", "compare", "t1"})
    if unknown:
        ap.error(f"--only {args.only!r}: {', '.join(unknown)} is not a part; choose from acceptance, compare, t1")
    pin_to_one_core()
    prebuild()
    import casadi
    payload = {"benchmark": "mpc_compare", "machine": machine_info(), "casadi": casadi.__version__, "one_core": True,
               "load_average_before": os.getloadavg(), "horizon": 10}
    if "compare" in parts:
        payload["compare"] = compare(seeds)
    if "acceptance" in parts:
        payload["acceptance"] = acceptance()
    if "t1" in parts:
        payload["t1"] = t1(seeds)
    payload["load_average_after"] = os.getloadavg()

    # the speed targets, over the nonlinear MPC's LittleDog runs
    targets, speed = [], {}
    if "compare" in parts:
        for kind in KINDS:
            times = [t for row in payload["compare"].values() for r in row[kind]["runs"] for t in r["solve_ms"]]
            speed[kind] = _stats(times)
    if "acceptance" in parts:
        acc = payload["acceptance"]["runs"]
        trot = acc["littledog_trot"]
        speed["nonlinear_acceptance_trot"] = {"mpc_solve_ms_median": trot["mpc_solve_ms_median"],
                                              "mpc_solve_ms_p99": trot["mpc_solve_ms_p99"]}
        timed = ["littledog_trot"] + [n for n in controller_quadruped.SPEED_REPEATS if n in acc]
        rtf = [acc[n]["real_time_factor"] for n in timed]
        targets.append({"target": f"closed loop with the nonlinear MPC: real_time_factor >= {TARGET_RTF} "
                                  f"(LittleDog trot 0.3 m/s, lowest of {len(rtf)} runs: {rtf})",
                        "measured": min(rtf), "pass": min(rtf) >= TARGET_RTF})
        walks = [t for t in payload["acceptance"]["targets"] if not t["target"].startswith("speed")]
        targets.append({"target": "every quadruped acceptance walk passes with the nonlinear MPC",
                        "measured": f"{sum(t['pass'] for t in walks)} of {len(walks)}",
                        "misses": [t["target"] for t in walks if not t["pass"]],
                        "pass": all(t["pass"] for t in walks)})
    if "nonlinear" in speed:
        s = speed["nonlinear"]
        targets.append({"target": f"nonlinear MPC median solve <= {TARGET_MEDIAN_MS} ms (horizon 10, one core, "
                                  f"every LittleDog comparison run)", "measured": s["mpc_solve_ms_median"],
                        "pass": s["mpc_solve_ms_median"] <= TARGET_MEDIAN_MS})
        targets.append({"target": f"nonlinear MPC p99 solve <= {TARGET_P99_MS} ms", "measured": s["mpc_solve_ms_p99"],
                        "pass": s["mpc_solve_ms_p99"] <= TARGET_P99_MS})
    payload["speed"] = speed
    payload["targets"] = targets
    # one core is this benchmark's; a 1-minute load over 1.5 means something else shared the other
    busy = max(payload["load_average_before"][0], payload["load_average_after"][0]) > 1.5
    payload["note"] = ("timed on a shared 2-core machine while other processes ran (see the load averages): the "
                       "solve times and real-time factors are pessimistic; rerun this script on a quiet machine"
                       if busy else "timed on one core of a 2-core machine with little else running (see the "
                       "load averages)")
    for row in targets:
        print(f"  [{'PASS' if row['pass'] else 'MISS'}] {row['target']}: {row['measured']}")
    if "compare" in parts:
        for name, row in payload["compare"].items():
            print(f"  {name:<16} winner: {row['winner']} ({row['why']})")
    # the per-solve times are summarised above; the JSON keeps the summaries only
    for part in ("compare",):
        for row in payload.get(part, {}).values():
            for kind in KINDS:
                for r in row[kind]["runs"]:
                    r.update(_stats(r.pop("solve_ms")))
    for kind in KINDS:
        for r in payload.get("t1", {}).get(kind, {}).get("runs", []):
            r.update(_stats(r.pop("solve_ms")))
    write_results(args.out, payload)
    return 0


if __name__ == "__main__":
    sys.exit(main())
