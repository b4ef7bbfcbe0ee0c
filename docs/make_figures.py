"""Regenerate the README's pictures: every robot at home, and a LittleDog trot (a still, the plot,
the summary). Run from the repository root: python docs/make_figures.py"""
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

    (DOCS / "robots").mkdir(exist_ok=True)
    for name, variant in ROBOTS:
        out = DOCS / "robots" / (name + (f"_{variant}" if variant else "") + ".png")
        subprocess.run([sys.executable, "-m", "stridelab", "show", "--robot", name, *(["--variant", variant] if variant else []),
                        "--out", str(out), "--width", "400", "--height", "300"], check=True)

    robot = load_robot("littledog")
    sim = Simulator(robot)
    controller = make_reference_controller(robot, "trot")
    video = DOCS / "littledog_trot.mp4"
    result = run_controller(sim, controller, CommandSchedule.constant_command(Command(vx=0.3, gait="trot")),
                            RunOptions(seconds=10.0, video=str(video), plot=str(DOCS / "littledog_trot_plot.png")))
    frames = iio.imread(video, index=None)
    save_image(frames[len(frames) * 2 // 3], DOCS / "littledog_trot.png")
    (DOCS / "littledog_trot.json").write_text(json.dumps(result, indent=2) + "\n")
    print(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
