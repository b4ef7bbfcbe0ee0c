"""Raw simulator speed for every robot, and the cost of Pinocchio's dynamics terms.

    python benchmarks/sim_speed.py [--seconds-per-robot 2] [--out benchmarks/results/sim_speed.json]

Per robot and variant:
- `mj_step_per_s`: bare `mujoco.mj_step` with the motors off (no Python in the loop), the robot
  reset to home every 0.5 s of simulated time;
- `simulator_step_per_s`: `Simulator.step` holding home with the joint law (Python PD, clipping
  and fall detection each physics step): the floor any controller adds to;
- `pin_all_terms_us`: `computeAllTerms` + `updateFramePlacements` + every foot's Jacobian at the
  home pose (median of repeated calls).
One process on one core; medians over 5 repeats.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import mujoco
import numpy as np
import pinocchio as pin

sys.path.insert(0, str(Path(__file__).resolve().parent))
from machine import machine_info, write_results  # noqa: E402

from stridelab.envs import Simulator  # noqa: E402
from stridelab.models import JointCommand, list_robots, load_robot  # noqa: E402


def bench_mj_step(robot, sim, seconds):
    m, d = sim.model, sim.data
    reset_every = int(0.5 / sim.dt)
    rates = []
    for _ in range(5):
        n = int(seconds / 5 / sim.dt)
        sim.reset()
        d.ctrl[:] = 0.0
        t0 = time.perf_counter()
        for i in range(n):
            if i % reset_every == reset_every - 1:
                mujoco.mj_resetDataKeyframe(m, d, 0)
            mujoco.mj_step(m, d)
        rates.append(n / (time.perf_counter() - t0))
    return float(np.median(rates))


def bench_simulator(robot, sim, seconds):
    hold = JointCommand.hold(robot.spec.home, robot.spec.kp, robot.spec.kd)
    rates = []
    for _ in range(5):
        n = int(seconds / 5 / sim.dt)
        sim.reset()
        t0 = time.perf_counter()
        sim.step(hold, n)
        rates.append(n / (time.perf_counter() - t0))
    return float(np.median(rates))


def bench_pinocchio(robot, repeats=2000):
    pm = robot.pin_model
    pd = pm.createData()
    q, v = robot.mj_to_pin(robot.home_qpos(), np.zeros(robot.nv))
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        pin.computeAllTerms(pm, pd, q, v)
        pin.updateFramePlacements(pm, pd)
        for fid in robot.foot_frame_ids:
            pin.getFrameJacobian(pm, pd, fid, pin.LOCAL_WORLD_ALIGNED)
        times.append(time.perf_counter() - t0)
    return float(np.median(times) * 1e6)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds-per-robot", type=float, default=2.0, help="simulated seconds per measurement")
    parser.add_argument("--out", default=str(Path(__file__).resolve().parent / "results" / "sim_speed.json"))
    args = parser.parse_args()
    results = {}
    for name, variant in list_robots():
        robot = load_robot(name, variant)
        sim = Simulator(robot)
        key = name if variant is None else f"{name}_{variant}"
        results[key] = {
            "dof": robot.spec.n_joints, "dt_s": sim.dt,
            "mj_step_per_s": round(bench_mj_step(robot, sim, args.seconds_per_robot)),
            "simulator_step_per_s": round(bench_simulator(robot, sim, args.seconds_per_robot)),
            "pin_all_terms_us": round(bench_pinocchio(robot), 2),
        }
        r = results[key]
        print(f"{key:<18} mj_step {r['mj_step_per_s']:>8}/s  Simulator.step {r['simulator_step_per_s']:>7}/s  "
              f"pinocchio {r['pin_all_terms_us']:>6.1f} us", flush=True)
    payload = {"benchmark": "sim_speed", "machine": machine_info(), "results": results}
    write_results(args.out, payload)
    return 0


if __name__ == "__main__":
    sys.exit(main())
