"""Regenerate the README's pictures: every robot at home, a LittleDog trot and a T1 walk (a still,
the plot, the summary). Run from the repository root: python docs/make_figures.py [t1_walk]
(with `t1_walk`: only the T1 walk)."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

DOCS = Path(__file__).resolve().parent
ROBOTS = [("littledog", None), ("jidog4", None), ("jidog8", None), ("t1", "retracted"), ("t1", "rested"),
          ("t1_manip", None)]


def main() -> int:
    import imageio.v3 as iio

    from stridelab.control import make_reference_controller
    from stridelab.envs import Simulator
    from stridelab.envs.render import save_image
    from stridelab.models import Command, load_robot
    from stridelab.studies import CommandSchedule, RunOptions, run_controller

    def walk_figure(name, variant, gait, vx, seconds, stem):
        robot = load_robot(name, variant)
        sim = Simulator(robot)
        controller = make_reference_controller(robot, gait)
        video = DOCS / f"{stem}.mp4"
        result = run_controller(sim, controller, CommandSchedule.constant_command(Command(vx=vx, gait=gait)),
                                RunOptions(seconds=seconds, video=str(video), plot=str(DOCS / f"{stem}_plot.png")))
        frames = iio.imread(video, index=None)
        save_image(frames[len(frames) * 2 // 3], DOCS / f"{stem}.png")
        (DOCS / f"{stem}.json").write_text(json.dumps(result, indent=2) + "\n")
        print(json.dumps(result, indent=2))

    if sys.argv[1:] == ["t1_walk"]:
        walk_figure("t1", "retracted", "walk", 0.3, 12.0, "t1_walk")
        return 0
    (DOCS / "robots").mkdir(exist_ok=True)
    for name, variant in ROBOTS:
        out = DOCS / "robots" / (name + (f"_{variant}" if variant else "") + ".png")
        subprocess.run([sys.executable, "-m", "stridelab", "show", "--robot", name, *(["--variant", variant] if variant else []),
                        "--out", str(out), "--width", "400", "--height", "300"], check=True)

    walk_figure("littledog", None, "trot", 0.3, 10.0, "littledog_trot")
    walk_figure("t1", "retracted", "walk", 0.3, 12.0, "t1_walk")
    return 0


if __name__ == "__main__":
    sys.exit(main())
