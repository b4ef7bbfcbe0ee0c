"""How often the walking T1 survives a lateral kick, over the phases of its gait.

    python benchmarks/kick_sweep.py [--variant retracted] [--out benchmarks/results/kick_sweep.json]

The humanoid acceptance run (controller_humanoid.py) kicks the T1 once, at t = 5 s; whether one kick is survived depends on
where in its step it lands (the controller is deterministic, the outcome is not smooth in the
kick time). This sweep walks the T1 at 0.2 m/s and kicks it with +-0.3 m/s sideways at 20 times
between 4.0 and 5.9 s (0.1 s apart, more than one 1.2 s gait period), 40 runs of 10 s each, and
reports the share survived and which kicks fell. One core, about 5 minutes.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
from tqdm import tqdm

sys.path.insert(0, str(Path(__file__).resolve().parent))
from machine import machine_info, pin_to_one_core, write_results  # noqa: E402

from stridelab.control import make_reference_controller  # noqa: E402
from stridelab.envs import Simulator  # noqa: E402
from stridelab.models import Command, load_robot  # noqa: E402
from stridelab.studies import CommandSchedule, RunOptions, run_controller  # noqa: E402

KICK_TIMES = np.round(np.arange(4.0, 6.0, 0.1), 2).tolist()
KICK_VY = (0.3, -0.3)


def main(argv=None) -> int:
    here = Path(__file__).resolve().parent
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--variant", default="retracted", choices=("retracted", "rested"))
    p.add_argument("--out", default=str(here / "results" / "kick_sweep.json"))
    args = p.parse_args(argv)
    pin_to_one_core()
    runs, t0 = [], time.perf_counter()
    cases = [(t, vy) for vy in KICK_VY for t in KICK_TIMES]
    for t_push, vy in tqdm(cases, desc=f"T1 {args.variant} kicks"):
        robot = load_robot("t1", args.variant)
        sim = Simulator(robot)
        controller = make_reference_controller(robot, "walk")
        options = RunOptions(seconds=10.0, push_at=t_push, push_vel=(0.0, vy))
        r = run_controller(sim, controller, CommandSchedule.constant_command(Command(vx=0.2, gait="walk")), options)
        runs.append({"kick_t_s": t_push, "kick_vy": vy, "fell": bool(r["fell"]),
                     "fell_at_s": r["seconds"] if r["fell"] else None})
    falls = [r for r in runs if r["fell"]]
    result = {"benchmark": "kick_sweep", "robot": "t1", "variant": args.variant, "gait": "walk", "vx": 0.2,
              "kicks": len(runs), "survived": len(runs) - len(falls),
              "survival_rate": round((len(runs) - len(falls)) / len(runs), 3),
              "falls": [(r["kick_t_s"], r["kick_vy"]) for r in falls], "runs": runs,
              "wall_s": round(time.perf_counter() - t0, 1), "machine": machine_info()}
    print(f"T1 {args.variant}: survived {result['survived']} of {result['kicks']} kicks; fell at {result['falls']}")
    write_results(args.out, result)
    return 0


if __name__ == "__main__":
    sys.exit(main())
