"""Run a controller in the simulator and measure it (the engine behind `stridelab walk`).

One loop, one process: every control tick the controller reads the simulator's state and the
command in force, its JointCommand is held for the physics steps of that tick, and the metrics
recorder samples what happened. Rendering (video) is kept out of the real-time factor.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from stridelab.control import ControllerFault
from stridelab.models import UserError

from .commands import CommandSchedule
from .metrics import MetricsRecorder


@dataclass
class RunOptions:
    seconds: float
    push_at: float | None = None
    push_vel: tuple | None = None
    video: str | None = None
    video_fps: int = 25
    video_size: tuple = (320, 240)
    plot: str | None = None
    on_progress: object = None          # callable(sim_seconds_done)
    # callable(sim, state, command, compute_s) after every control tick: compute_s is the wall
    # time of the controller's act() on that tick (studies' extra keys, studies/cells.py)
    on_tick: object = None
    trace: dict = field(default_factory=dict)


def run_controller(sim, controller, schedule: CommandSchedule, options: RunOptions) -> dict:
    robot = sim.robot
    n_sub = int(round(controller.control_dt / sim.dt))
    if n_sub < 1 or abs(n_sub * sim.dt - controller.control_dt) > 1e-9:
        raise UserError(f"control period {controller.control_dt} s must be a multiple of the physics step {sim.dt} s")
    state = sim.state()
    controller.reset(state)
    ids = [sim.model.joint(j).id for j in robot.spec.joint_names]
    ranges = np.where(sim.model.jnt_limited[ids, None].astype(bool), sim.model.jnt_range[ids], [-np.inf, np.inf])
    recorder = MetricsRecorder(len(robot.spec.feet), state.base_pos[:2].copy(), q_low=ranges[:, 0],
                               q_high=ranges[:, 1], joint_names=list(robot.spec.joint_names))
    renderer = writer = None
    if options.video:
        from stridelab.envs.render import SceneRenderer, VideoWriter
        writer = VideoWriter(options.video, fps=options.video_fps)
        renderer = SceneRenderer(sim, *options.video_size)
    frame_every = 1.0 / options.video_fps
    next_frame = 0.0
    pushed = False
    previous = schedule.at(0.0)
    stopped = None
    trace = {"t": [], "vx": [], "vy": [], "yaw_rate": [], "vx_cmd": [], "vy_cmd": [], "yaw_rate_cmd": [],
             "height": [], "margin": []}
    wall_render = 0.0          # rendering, metrics and progress: excluded from the real-time factor
    wall0 = time.perf_counter()
    steps = int(round(options.seconds / controller.control_dt))
    biped = robot.spec.kind == "biped"
    for tick in range(steps):
        t = sim.t
        command = schedule.at(t)
        if command != previous:
            recorder.command_changed(t, command.gait != previous.gait,
                                     (command.vx, command.vy, command.yaw_rate) !=
                                     (previous.vx, previous.vy, previous.yaw_rate))
            previous = command
        if options.push_at is not None and not pushed and t >= options.push_at:
            sim.push(velocity=options.push_vel)
            pushed = True
        a0 = time.perf_counter()
        try:
            joint_command = controller.act(state, command)
        except ControllerFault as exc:
            stopped = str(exc)
            break
        compute_s = time.perf_counter() - a0
        sim.step(joint_command, n_sub)
        state = sim.state()
        if not state.is_finite():
            stopped = f"t={sim.t:.3f} s: the simulated state became NaN; stopping"
            break
        m0 = time.perf_counter()   # measuring is not part of the closed loop (docs/metrics.md)
        if options.on_tick is not None:
            options.on_tick(sim, state, command, compute_s)
        support = sim.support_points()
        cop = sim.center_of_pressure() if biped else None
        recorder.record(sim.t, state, command, sim.com()[:2], support, cop)
        if tick % 10 == 0:
            v = state.heading_velocity()
            trace["t"].append(sim.t)
            trace["vx"].append(v[0]), trace["vy"].append(v[1]), trace["yaw_rate"].append(v[2])
            trace["vx_cmd"].append(command.vx), trace["vy_cmd"].append(command.vy)
            trace["yaw_rate_cmd"].append(command.yaw_rate)
            trace["height"].append(float(state.base_pos[2]))
            trace["margin"].append(recorder.margin[-1])
        if renderer is not None and sim.t >= next_frame:
            writer.add(renderer.render())
            next_frame += frame_every
        if options.on_progress is not None and tick % 50 == 0:
            options.on_progress(sim.t)
        wall_render += time.perf_counter() - m0
        if sim.fell() is not None:
            break
    wall = time.perf_counter() - wall0 - wall_render
    if writer is not None:
        writer.close()
        renderer.close()
    result = {
        "robot": robot.spec.name, "variant": robot.spec.variant,
        "seconds": round(sim.t, 4),
        "fell": sim.fell() is not None,
        "fall_reason": sim.fell(),
    }
    result.update(recorder.summary(schedule.constant))
    result.update(controller.stats())
    result["real_time_factor"] = round(sim.t / wall, 3) if wall > 0 else None
    if stopped:
        result["stopped"] = stopped
    options.trace.update(trace)
    if options.plot:
        plot_run(trace, result, options.plot)
    return result


def plot_run(trace: dict, result: dict, path: str) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = np.array(trace["t"])
    fig, axes = plt.subplots(4, 1, figsize=(8, 9), sharex=True)
    for ax, key, label in ((axes[0], "vx", "vx (m/s)"), (axes[1], "vy", "vy (m/s)"),
                           (axes[2], "yaw_rate", "yaw rate (rad/s)")):
        ax.plot(t, trace[key], label="measured")
        ax.plot(t, trace[key + "_cmd"], "--", label="command")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[0].legend(loc="upper right")
    axes[3].plot(t, np.array(trace["margin"]) * 100, ".", ms=2, label="stability margin (cm)")
    axes[3].plot(t, np.array(trace["height"]) * 100, label="base height (cm)")
    axes[3].axhline(0, color="k", lw=0.5)
    axes[3].legend(loc="upper right")
    axes[3].set_xlabel("time (s)")
    axes[3].grid(alpha=0.3)
    title = f"{result['robot']}" + (f" ({result['variant']})" if result.get("variant") else "")
    title += f": fell={result['fell']}, distance {result['distance_m']:.2f} m"
    fig.suptitle(title)
    fig.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)
