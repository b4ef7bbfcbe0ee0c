"""Which QP solver the centroidal MPC should use (proxqp or osqp, and by
how much one wins), measured on the MPC's own QPs.

    python benchmarks/mpc_solvers.py [--seconds 4] [--out benchmarks/results/mpc_solvers.json]

Each robot walks with its reference controller (LittleDog trot 0.25 m/s, T1 retracted walk
0.3 m/s) while every horizon QP the MPC builds is recorded. Each recorded QP is then solved by
every candidate, one after another, on one core: proxqp (proxsuite's dense solver, called
directly as ConvexMPC does), and DAQP and OSQP through qpsolvers. Reported per robot and solver:
median and p99 solve time, the objective's excess over the best candidate's on the same QP
(relative to |best|), the largest constraint violation, and how many QPs it failed.
"""
from __future__ import annotations

import argparse
import copy
import sys
import time
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from machine import machine_info, pin_to_one_core, write_results  # noqa: E402

from stridelab.control import make_reference_controller  # noqa: E402
from stridelab.envs import Simulator  # noqa: E402
from stridelab.models import Command, load_robot  # noqa: E402
from stridelab.mpc.convex_mpc import ConvexMPC  # noqa: E402
from stridelab.studies import CommandSchedule, RunOptions, run_controller  # noqa: E402

SOLVERS = ("proxqp", "daqp", "osqp")
RUNS = (("littledog", None, "trot", 0.25), ("t1", "retracted", "walk", 0.3))


def record_qps(robot_name, variant, gait, vx, seconds):
    """The horizon QPs (H, g, G, h, lb, ub, warm start) of one closed-loop run."""
    robot = load_robot(robot_name, variant)
    controller = make_reference_controller(robot, gait)
    mpc = controller.mpc
    qps = []
    real = mpc._solve_qp

    def recording(H, g, G, h, lb, ub, init):
        qps.append(tuple(None if a is None else np.array(a, copy=True) for a in (H, g, G, h, lb, ub, init)))
        return real(H, g, G, h, lb, ub, init)
    mpc._solve_qp = recording
    run_controller(Simulator(robot), controller, CommandSchedule.constant_command(Command(vx=vx, gait=gait)),
                   RunOptions(seconds=seconds))
    return mpc, qps


def compare(mpc: ConvexMPC, qps: list) -> dict:
    solvers = {}
    for name in SOLVERS:
        config = copy.deepcopy(mpc.config)
        config.solver = name
        solvers[name] = ConvexMPC(mpc.mass, config)
    times = {n: [] for n in SOLVERS}
    objective = {n: [] for n in SOLVERS}
    violation = {n: 0.0 for n in SOLVERS}
    failed = {n: 0 for n in SOLVERS}
    for H, g, G, h, lb, ub, init in qps:
        bounded = (lb > -1e5) | (ub < 1e5)
        for name, solver in solvers.items():
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                t0 = time.perf_counter()
                U = solver._solve_qp(H, g, G, h, lb, ub, init)
                times[name].append((time.perf_counter() - t0) * 1e3)
            if U is None or not np.all(np.isfinite(U)):
                failed[name] += 1
                objective[name].append(np.nan)
                continue
            objective[name].append(0.5 * U @ H @ U + g @ U)
            violation[name] = max(violation[name], float(np.max(G @ U - h)), float(np.max((lb - U)[bounded])),
                                  float(np.max((U - ub)[bounded])))
    best = np.nanmin(np.array([objective[n] for n in SOLVERS]), axis=0)
    out = {}
    for name in SOLVERS:
        excess = (np.array(objective[name]) - best) / np.maximum(np.abs(best), 1e-12)
        out[name] = {"solve_ms_median": float(np.median(times[name])), "solve_ms_p99": float(np.percentile(times[name], 99)),
                     "objective_excess_median": float(np.nanmedian(excess)), "objective_excess_max": float(np.nanmax(excess)),
                     "max_violation": violation[name], "failed": failed[name]}
    fastest = min(SOLVERS, key=lambda n: out[n]["solve_ms_median"])
    return {"qps": len(qps), "variables_median": int(np.median([q[0].shape[0] for q in qps])),
            "rows_median": int(np.median([q[2].shape[0] for q in qps])), "solvers": out, "fastest": fastest,
            "speedup_over_proxqp": out["proxqp"]["solve_ms_median"] / out[fastest]["solve_ms_median"]}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=4.0)
    parser.add_argument("--out", default=str(Path(__file__).resolve().parent / "results" / "mpc_solvers.json"))
    args = parser.parse_args()
    pin_to_one_core()
    results = {}
    for robot_name, variant, gait, vx in RUNS:
        mpc, qps = record_qps(robot_name, variant, gait, vx, args.seconds)
        key = robot_name if variant is None else f"{robot_name}_{variant}"
        results[key] = compare(mpc, qps) | {"gait": gait, "vx": vx}
        r = results[key]
        print(f"{key}: {r['qps']} QPs, {r['variables_median']} variables, {r['rows_median']} rows")
        for name, s in r["solvers"].items():
            print(f"  {name:7s} median {s['solve_ms_median']:.3f} ms  p99 {s['solve_ms_p99']:.3f} ms  "
                  f"objective excess median {s['objective_excess_median']:.1e} max {s['objective_excess_max']:.1e}  "
                  f"violation {s['max_violation']:.1e}  failed {s['failed']}")
        print(f"  fastest: {r['fastest']}, {r['speedup_over_proxqp']:.2f}x proxqp")
    payload = {"benchmark": "mpc_solvers", "machine": machine_info(), "one_core": True, "runs": results}
    write_results(args.out, payload)
    return 0


if __name__ == "__main__":
    sys.exit(main())
