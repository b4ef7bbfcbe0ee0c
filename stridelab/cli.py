"""The `stridelab` command line.

Every mistake a user can make ends in one line on stderr that says how to fix it, and exit code 2
(argparse does the same for malformed flags). A non-zero exit for another reason (a fall: 1, a
stopped run: 3) also comes with one line on stderr that says why. Long runs show a progress bar on
stderr when it is a terminal and log a progress line there every few seconds otherwise. Files
go where the flags say; `train` without --out writes into runs/ROBOT_MODE_ALGO.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

from stridelab.models import UserError

EXIT_USER_ERROR = 2
PROGRESS_EVERY_S = 5.0       # between progress lines when stderr is not a terminal


# --- argument types: bad values are refused by argparse with exit code 2 -------------------------
def _parse(text: str, kind, check, requirement: str):
    """One argparse type for every numeric flag: parse, then check, with one clear message."""
    try:
        value = kind(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not a {'whole ' if kind is int else ''}number") from None
    if not check(value):
        raise argparse.ArgumentTypeError(f"'{text}' must be {requirement}")
    return value


def positive_float(text: str) -> float:
    return _parse(text, float, lambda v: 0 < v < float("inf"), "a positive number")


def positive_int(text: str) -> int:
    return _parse(text, int, lambda v: v > 0, "a positive whole number")


def _finite(text: str) -> float:
    return _parse(text, float, lambda v: abs(v) < float("inf"), "finite")


def write_json(path: str | None, payload: dict) -> None:
    if path is None:
        return
    out = Path(path)
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(json.dumps(payload, indent=2) + "\n")
    except OSError as exc:
        raise UserError(f"cannot write '{path}': {exc.strerror}; choose a writable path") from None


class ProgressLines:
    """The progress of a run on stderr when it is not a terminal: one line every PROGRESS_EVERY_S
    (done/total, rate, ETA), so a piped or logged run shows it is alive. Same calls as tqdm's."""

    def __init__(self, total: float, desc: str, unit: str):
        self.total, self.desc, self.unit = total, desc, unit
        self.n = 0.0
        self.start = self.last = time.perf_counter()

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def update(self, amount: float) -> None:
        self.n += amount
        now = time.perf_counter()
        if now - self.last >= PROGRESS_EVERY_S:
            self.last = now
            print(self.line(now), file=sys.stderr, flush=True)

    def line(self, now: float) -> str:
        elapsed = now - self.start
        rate = self.n / elapsed if elapsed > 0 else 0.0
        eta = _duration((self.total - self.n) / rate) if rate > 0 else "-"
        speed = f"{rate:.2f}x real time" if self.unit == "s" else f"{rate:.2f} {self.unit}/s"
        return (f"{self.desc}: {self.n:.1f}/{self.total:.1f} {self.unit} ({100 * self.n / self.total:.0f}%), "
                f"{speed}, ETA {eta}")

    def close(self) -> None:
        pass


def progress(total: float, desc: str, unit: str = "s"):
    """A tqdm bar on stderr when it is a terminal, else ProgressLines."""
    if not sys.stderr.isatty():
        return ProgressLines(total, desc, unit)
    import shutil

    from tqdm import tqdm

    # a terminal that reports 0 columns (some pseudo-terminals) would get an empty bar from tqdm
    return tqdm(total=total, desc=desc, unit=unit, file=sys.stderr, leave=False,
                ncols=shutil.get_terminal_size().columns, nrows=shutil.get_terminal_size().lines,
                bar_format="{desc}: {percentage:3.0f}%|{bar}| {n:.1f}/{total:.1f} {unit} [{elapsed}<{remaining}]")


# --- commands ----------------------------------------------------------------------------------
def cmd_robots(args) -> int:
    from stridelab.models import list_robots, load_robot

    rows = []
    for name, variant in list_robots():
        robot = load_robot(name, variant)
        rows.append({
            "name": name, "variant": variant, "dof": robot.spec.n_joints, "mass_kg": round(robot.mass, 4),
            "base_height_m": robot.spec.nominal_base_height, "feet": robot.spec.foot_names,
            "foot_type": robot.spec.feet[0].type, "kind": robot.spec.kind,
            "description": robot.spec.description,
        })
    if args.json:
        print(json.dumps(rows, indent=2))
        return 0
    print(f"{'robot':<11} {'variant':<10} {'kind':<10} {'dof':>3} {'mass kg':>8} {'height m':>8}  feet")
    for r in rows:
        print(f"{r['name']:<11} {r['variant'] or '-':<10} {r['kind']:<10} {r['dof']:>3} {r['mass_kg']:>8.3f} "
              f"{r['base_height_m']:>8.3f}  {', '.join(r['feet'])} ({r['foot_type']})")
    return 0


def cmd_show(args) -> int:
    from stridelab.envs import Simulator
    from stridelab.envs.render import SceneRenderer, save_image
    from stridelab.models import load_robot

    if not str(args.out).lower().endswith((".png", ".jpg", ".jpeg")):
        raise UserError(f"--out '{args.out}' must end in .png or .jpg")
    robot = load_robot(args.robot, args.variant)
    sim = Simulator(robot, terrain=args.terrain)
    renderer = SceneRenderer(sim, width=args.width, height=args.height)
    save_image(renderer.render(), args.out)
    renderer.close()
    print(f"wrote {args.out} ({robot.spec.label}, home pose)")
    return 0


def cmd_stand(args) -> int:
    import numpy as np

    from stridelab.envs import Simulator
    from stridelab.models import JointCommand, load_robot

    robot = load_robot(args.robot, args.variant)
    sim = Simulator(robot, terrain=args.terrain)
    spec = robot.spec
    hold = JointCommand.hold(spec.home, spec.kp, spec.kd)
    h0 = sim.base_height()
    heights = [h0]
    steps = int(round(args.seconds / sim.dt))
    chunk = max(1, int(round(0.02 / sim.dt)))
    wall = time.perf_counter()
    with progress(args.seconds, f"stand {spec.label}") as bar:
        done = 0
        while done < steps and sim.fell() is None:
            n = min(chunk, steps - done)
            sim.step(hold, n)
            done += n
            heights.append(sim.base_height())
            bar.update(n * sim.dt)
    wall = time.perf_counter() - wall
    heights = np.array(heights)
    result = {
        "robot": spec.name, "variant": spec.variant, "seconds": round(done * sim.dt, 6),
        "fell": sim.fell() is not None, "fall_reason": sim.fell(),
        "base_height_start_m": round(float(h0), 5), "base_height_end_m": round(float(heights[-1]), 5),
        "base_height_drift_m": round(float(heights[-1] - h0), 5),
        "max_base_height_deviation_m": round(float(np.max(np.abs(heights - h0))), 5),
        "nominal_base_height_m": spec.nominal_base_height,
        "real_time_factor": round(done * sim.dt / wall, 2),
    }
    write_json(args.json, result)
    verdict = "FELL: " + result["fall_reason"] if result["fell"] else "stayed up"
    print(f"{spec.label}: {verdict}; base height {h0:.4f} -> {heights[-1]:.4f} m "
          f"(drift {result['base_height_drift_m'] * 1000:+.1f} mm, max deviation "
          f"{result['max_base_height_deviation_m'] * 1000:.1f} mm) over {result['seconds']:.1f} s, "
          f"real-time factor {result['real_time_factor']}")
    return 1 if result["fell"] else 0


def _vector2(text: str) -> tuple[float, float]:
    parts = text.split(",")
    try:
        values = tuple(float(p) for p in parts)
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' must be two numbers VX,VY (m/s)") from None
    if len(values) != 2:
        raise argparse.ArgumentTypeError(f"'{text}' must be two numbers VX,VY (m/s)")
    return values


TERRAIN_HELP = "flat | rough[:A[,SCALE[,SEED]]] | steps[:H,L] | slope[:ANGLE] | board[:SEED]"
WALK_KEYS = ("robot", "variant", "gait", "vx", "vy", "yaw_rate", "seconds", "commands", "push_at", "push_vel",
             "video", "plot", "json", "terrain", "controller", "mpc", "estimator")


def _apply_config(args, keys) -> None:
    """`--config FILE.toml`: every flag has a key of the same name (dashes as underscores);
    flags given on the command line win."""
    if not getattr(args, "config", None):
        return
    from stridelab.models import read_toml
    raw = read_toml(args.config, "config file")
    unknown = set(raw) - set(keys)
    if unknown:
        raise UserError(f"config file '{path}': unknown key(s) {sorted(unknown)}; valid: {', '.join(keys)}")
    for key, value in raw.items():
        if getattr(args, key, None) in (None, False):
            if key == "push_vel" and isinstance(value, list):
                value = tuple(float(v) for v in value)
            setattr(args, key, value)


def cmd_walk(args) -> int:
    from stridelab.control import ControllerFault, make_reference_controller
    from stridelab.control.in_loop import check_estimator, with_estimator
    from stridelab.envs import Simulator
    from stridelab.models import Command, load_robot
    from stridelab.mpc import make_gait
    from stridelab.studies import CommandSchedule, RunOptions, check_command, load_commands, run_controller

    _apply_config(args, WALK_KEYS)
    if not args.robot:
        raise UserError("walk needs --robot NAME (or 'robot' in --config)")
    args.estimator = check_estimator(args.estimator)
    robot = load_robot(args.robot, args.variant)
    spec = robot.spec
    gait_name = args.gait or ("trot" if spec.kind == "quadruped" else "walk")
    gait = make_gait(gait_name, spec)
    vx = gait.nominal_vx if args.vx is None else float(args.vx)
    command = Command(vx=vx, vy=float(args.vy or 0.0), yaw_rate=float(args.yaw_rate or 0.0), gait=gait_name)
    check_command(command, spec, "command")
    if args.commands:
        schedule = load_commands(args.commands, spec, command)
    else:
        schedule = CommandSchedule.constant_command(command)
    seconds = float(args.seconds or 10.0)
    if seconds <= 0:
        raise UserError("--seconds must be positive")
    if (args.push_at is None) != (args.push_vel is None):
        raise UserError("a push needs both --push-at T and --push-vel VX,VY")
    for flag, path, ends in (("--video", args.video, (".mp4", ".gif")), ("--plot", args.plot, (".png",))):
        if path and not str(path).lower().endswith(ends):
            raise UserError(f"{flag} '{path}' must end in {' or '.join(ends)}")
    sim = Simulator(robot, terrain=args.terrain)
    first = schedule.at(0.0)
    controller = make_reference_controller(robot, first.gait or gait_name, terrain=sim.terrain,
                                           kind=args.controller or "reference", mpc=args.mpc or "convex")
    controller = with_estimator(controller, robot, args.estimator, terrain=sim.terrain)
    with progress(seconds, f"walk {spec.label} {gait_name}") as bar:
        done = [0.0]

        def on_progress(t):
            bar.update(t - done[0])
            done[0] = t

        options = RunOptions(seconds=seconds, push_at=args.push_at, push_vel=args.push_vel, video=args.video,
                             plot=args.plot, on_progress=on_progress)
        try:
            result = run_controller(sim, controller, schedule, options)
        except ControllerFault as exc:
            print(f"stridelab: run stopped: {exc}", file=sys.stderr)
            return 3
    result["gait"] = gait_name
    result["controller"] = args.controller or "reference"
    result["mpc"] = args.mpc or "convex"
    result["estimator"] = args.estimator or "truth"
    result["command"] = {"vx": command.vx, "vy": command.vy, "yaw_rate": command.yaw_rate}
    write_json(args.json, result)
    _print_summary(result)
    if result.get("stopped"):
        print(f"stridelab: run stopped: {result['stopped']}", file=sys.stderr)
        return 3
    if result["fell"]:
        print(f"stridelab walk: exit code 1: the robot fell at {result['seconds']:.2f} s ({result['fall_reason']})",
              file=sys.stderr)
        return 1
    return 0


def _print_summary(result: dict) -> None:
    def fmt(v, unit=""):
        if v is None:
            return "-"
        if isinstance(v, bool):
            return str(v).lower()
        return f"{v:.4g}{unit}"
    keys = [("fell", ""), ("distance_m", " m"), ("mean_vx", " m/s"), ("mean_vy", " m/s"),
            ("mean_yaw_rate", " rad/s"), ("vx_tracking_error", ""), ("velocity_rmse", ""),
            ("min_stability_margin_m", " m"), ("mpc_solve_ms_median", " ms"), ("mpc_solve_ms_p99", " ms"),
            ("wbc_solve_ms_median", " ms"), ("wbc_solve_ms_p99", " ms"), ("real_time_factor", ""),
            ("qp_failures", "")]
    title = result["robot"] + (f" ({result['variant']})" if result.get("variant") else "")
    print(f"{title}, {result.get('gait')}, {result['seconds']:.1f} s" +
          (f" - FELL: {result['fall_reason']}" if result["fell"] else ""))
    for key, unit in keys:
        if key in result:
            print(f"  {key:<24} {fmt(result[key], unit)}")


def cmd_build(args) -> int:
    from stridelab.models import compiled

    if args.jobs is not None and args.jobs < 1:
        raise UserError("--jobs must be at least 1")
    if not compiled.enabled():
        raise UserError("STRIDELAB_NATIVE=0 turns the compiled cores off; unset it to build them")
    code = compiled.main([] if args.jobs is None else ["--jobs", str(args.jobs)])
    if code:
        print("stridelab build: exit code 1: a core did not build (its reason is above); the runs use its "
              "Python path", file=sys.stderr)
    return code


# --- learning: train, eval, export -------------------------------------------------------------
class TrainProgress:
    """`train`'s progress on stderr: a tqdm bar on a terminal, else one line every PROGRESS_EVERY_S
    (steps, steps/s, mean return, ETA), so that a piped or logged run shows it is alive."""

    def __init__(self, total: int, desc: str, budget_s: float | None = None, header: str | None = None):
        self.total, self.desc, self.budget_s, self.header = total, desc, budget_s, header
        self.ret = float("nan")
        self.start = time.perf_counter()
        self.mark: tuple[int, float] | None = None      # (step, time) at the previous line
        self.step, self.last_line = 0, self.start
        self.bar = None

    def begin(self, step: int, now: float) -> None:
        """At the first step: setup errors (one line each) have had their chance to end the run."""
        self.mark, self.step, self.start, self.last_line = (step, now), step, now, now
        if self.header:
            print(self.header, file=sys.stderr, flush=True)
        if sys.stderr.isatty():
            from tqdm import tqdm
            self.bar = tqdm(total=self.total, initial=step, desc=self.desc, unit="step", file=sys.stderr,
                            dynamic_ncols=True)

    def rate(self, now: float) -> float:
        """Steps per second since the previous line (since the first step for the first line)."""
        step0, t0 = self.mark or (0, now)
        return (self.step - step0) / (now - t0) if now > t0 else 0.0

    def on_progress(self, step: int) -> None:
        now = time.perf_counter()
        if self.mark is None:
            self.begin(step, now)
        if self.bar is not None:
            self.bar.update(step - self.step)
        self.step = step
        if self.bar is None and now - self.last_line >= PROGRESS_EVERY_S:
            print(self.line(now), file=sys.stderr, flush=True)
            self.last_line, self.mark = now, (step, now)

    def on_log(self, step: int, scalars: dict, wall: float) -> None:
        ret = scalars.get("return")
        self.ret = float(ret) if ret is not None else float("nan")
        if self.bar is not None and self.ret == self.ret:
            self.bar.set_postfix_str(f"return {self.ret:.2f}")

    def line(self, now: float) -> str:
        rate = self.rate(now)
        eta = (self.total - self.step) / rate if rate > 0 else float("inf")
        if self.budget_s is not None:
            eta = min(eta, max(0.0, self.budget_s - (now - self.start)))
        ret = f"{self.ret:.3g}" if self.ret == self.ret else "- (no episode finished yet)"
        eta_text = _duration(eta) if eta != float("inf") else "-"
        return (f"{self.desc}: {self.step}/{self.total} steps ({100 * self.step / self.total:.0f}%), "
                f"{rate:.0f} steps/s, mean return {ret}, ETA {eta_text}")

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def _duration(seconds: float) -> str:
    seconds = int(round(seconds))
    if seconds < 60:
        return f"{seconds} s"
    if seconds < 3600:
        return f"{seconds // 60} min {seconds % 60:02d} s"
    return f"{seconds // 3600} h {seconds % 3600 // 60:02d} min"


def cmd_train(args) -> int:
    from stridelab.rl import NonFiniteError
    from stridelab.rl.checkpoint import CHECKPOINT_NAME, RESUME_NAME
    from stridelab.studies.training import load_train_config, train_policy

    config = load_train_config(args.config)
    out = Path(args.out or f"runs/{Path(args.robot).stem}_{args.mode}_{args.algo}")
    existing = [n for n in (CHECKPOINT_NAME, RESUME_NAME) if (out / n).exists()]
    if existing and not args.resume:
        raise UserError(f"'{out}' already holds a training run ({', '.join(existing)}); add --resume to continue "
                        f"it, or give another --out folder")
    header = (f"stridelab train: {'resuming the run in' if args.resume and existing else 'writing to'} {out}/ "
              f"({CHECKPOINT_NAME}: the policy for eval and export; {RESUME_NAME}: the state --resume reads; "
              f"scalars.csv, tensorboard/)")
    bar = TrainProgress(args.steps, f"train {args.robot} {args.mode} {args.algo}", args.budget_s, header)
    try:
        history = train_policy(args.robot, args.mode, args.algo, args.steps, envs=args.envs, config=config,
                               out=out, resume=args.resume, budget_s=args.budget_s, seed=args.seed,
                               variant=args.variant, on_log=bar.on_log, on_progress=bar.on_progress)
    except NonFiniteError as exc:
        print(f"stridelab train: stopped: {exc} (the last good checkpoint: {out / CHECKPOINT_NAME})",
              file=sys.stderr)
        return 3
    finally:
        bar.close()
    returns = [r for r in history.get("return", []) if r == r]
    summary = {"robot": args.robot, "mode": args.mode, "algo": args.algo, "env_steps": history.final_step,
               "wall_s": history["wall_s"][-1] if history.get("wall_s") else 0.0,
               "return_last": returns[-1] if returns else None, "out": str(out),
               "checkpoint": history.checkpoint, "resume_state": str(out / RESUME_NAME)}
    print(json.dumps(summary, indent=2))
    return 0


def eval_verdict(result: dict) -> tuple[int, str | None]:
    """Exit code and, when it is not 0, the one line that says why."""
    episodes = result["episodes"]
    fell = [e for e in episodes if e["fell"]]
    if not fell:
        return 0, None
    first = min(fell, key=lambda e: e["seconds"])
    where = f"first at {first['seconds']:.1f} s: {first['fall_reason']}"
    if len(fell) < len(episodes):
        return 1, f"{len(fell)} of {len(episodes)} episodes fell ({where}); exit code 1 marks a policy that falls"
    why = f"all {len(episodes)} episodes fell ({where})"
    if result.get("mean_vx") is None:
        why += ("; the walk metrics are null: they need an episode that stays up past the first "
                f"{_settle_s():g} s")
    return 1, why


def _settle_s() -> float:
    from stridelab.studies.metrics import SETTLE_AFTER_START_S
    return SETTLE_AFTER_START_S


def cmd_eval(args) -> int:
    from stridelab.studies.training import checkpoint_env_config, evaluate, policy_from_checkpoint

    config, _ = checkpoint_env_config(args.checkpoint)
    if args.seconds is not None:
        config.episode_s = args.seconds
    policy = policy_from_checkpoint(args.checkpoint)
    with progress(args.episodes, f"eval {config.robot} {config.mode}", unit="episodes") as bar:
        result = evaluate(config, policy, episodes=args.episodes, seed=args.seed, video=args.video,
                          on_episode=lambda ep: bar.update(1))
    result["checkpoint"] = str(args.checkpoint)
    code, why = eval_verdict(result)
    result["exit_code"], result["exit_reason"] = code, why
    write_json(args.json, result)
    shown = {k: v for k, v in result.items() if k != "episodes"}
    print(json.dumps(shown, indent=2))
    if why:
        print(f"stridelab eval: exit code {code}: {why}", file=sys.stderr)
    return code


def cmd_export(args) -> int:
    from stridelab.rl.export import SUFFIX, export
    from stridelab.studies.training import checkpoint_env_config, checkpoint_file

    path = checkpoint_file(args.checkpoint)
    out = Path(args.out) if args.out else path.parent / f"policy{SUFFIX}"
    if out.suffix != SUFFIX:
        raise UserError(f"--out '{args.out}' must end in {SUFFIX}: the export is a torch.export program "
                        f"(TorchScript, deprecated by torch, is no longer written); e.g. --out {out.with_suffix(SUFFIX)}")
    _, state = checkpoint_env_config(path)    # refuses files that are not our checkpoints
    try:
        out = export(path, out)
    except OSError as exc:
        raise UserError(f"cannot write '{out}': {exc.strerror}; choose a writable --out") from None
    print(f"exported {state['algo']} actor + observation normaliser to {out} (torch.export program; load it with "
          f"torch.export.load or stridelab.rl.export.load_exported_policy)")
    return 0


# --- parser ------------------------------------------------------------------------------------
def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="stridelab", description="A lab for legged locomotion: robots, simulator, controllers.")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser("robots", help="list every robot and variant")
    p.add_argument("--json", action="store_true", help="print a JSON list")
    p.set_defaults(func=cmd_robots)

    def robot_args(p):
        p.add_argument("--robot", required=True, help="robot name (see `stridelab robots`) or a spec .toml path")
        p.add_argument("--variant", default=None, help="robot variant (default: the spec's default)")
        p.add_argument("--terrain", default="flat", help=TERRAIN_HELP)

    p = sub.add_parser("show", help="render a robot in its home pose to an image")
    robot_args(p)
    p.add_argument("--out", required=True, help="image file (.png)")
    p.add_argument("--width", type=positive_int, default=640)
    p.add_argument("--height", type=positive_int, default=480)
    p.set_defaults(func=cmd_show)

    p = sub.add_parser("stand", help="hold the home pose with the joint law only; report height drift")
    robot_args(p)
    p.add_argument("--seconds", type=positive_float, default=5.0)
    p.add_argument("--json", default=None, metavar="FILE", help="write the summary as JSON")
    p.set_defaults(func=cmd_stand)

    p = sub.add_parser("walk", help="walk a robot with its reference controller and report the metrics")
    p.add_argument("--config", default=None, metavar="FILE.toml", help="defaults for every flag below")
    p.add_argument("--robot", default=None, help="robot name (see `stridelab robots`) or a spec .toml path")
    p.add_argument("--variant", default=None, help="robot variant (default: the spec's default)")
    p.add_argument("--terrain", default="flat", help=TERRAIN_HELP)
    p.add_argument("--gait", default=None, help="stand, crawl, walk, trot, pace, bound (quadrupeds); stand, step, walk (bipeds)")
    p.add_argument("--controller", default=None, choices=("reference", "reference_integral"),
                   help="reference (default): MPC + WBC; reference_integral: the same with an integral of the "
                        "velocity error on its command (offset-free tracking)")
    p.add_argument("--estimator", default=None, metavar="KIND",
                   help="what the controller sees: truth (default; the simulator's state), kf (IMU + leg "
                        "kinematics Kalman filter) or mocap (the filter with Locap body-marker motion capture)")
    p.add_argument("--mpc", default=None, metavar="KIND",
                   help="the stack's MPC: convex (default) or nonlinear (exact rotation dynamics, real-time SQP; "
                        "needs casadi)")
    p.add_argument("--vx", type=_finite, default=None, help="forward speed (m/s); default: the gait's nominal speed")
    p.add_argument("--vy", type=_finite, default=None, help="lateral speed (m/s); default 0")
    p.add_argument("--yaw-rate", dest="yaw_rate", type=_finite, default=None, help="yaw rate (rad/s); default 0")
    p.add_argument("--seconds", type=positive_float, default=None, help="simulated seconds (default 10)")
    p.add_argument("--commands", default=None, metavar="FILE.toml", help="timed command changes (see README)")
    p.add_argument("--push-at", dest="push_at", type=positive_float, default=None, metavar="T", help="kick time (s)")
    p.add_argument("--push-vel", dest="push_vel", type=_vector2, default=None, metavar="VX,VY",
                   help="velocity kick added to the base (m/s, world frame)")
    p.add_argument("--video", default=None, metavar="FILE.mp4")
    p.add_argument("--plot", default=None, metavar="FILE.png")
    p.add_argument("--json", default=None, metavar="FILE")
    p.set_defaults(func=cmd_walk)

    p = sub.add_parser("train", help="train a residual or pure-RL policy (TD3 or PPO)")
    p.add_argument("--robot", required=True, help="robot name (see `stridelab robots`)")
    p.add_argument("--variant", default=None)
    p.add_argument("--mode", choices=("residual", "direct"), required=True)
    p.add_argument("--algo", choices=("td3", "ppo"), required=True)
    p.add_argument("--steps", type=positive_int, required=True, help="env steps, all envs together")
    p.add_argument("--envs", type=positive_int, default=2, help="parallel envs, default 2 (stepped over one "
                   "worker process per core; a direct policy's step is cheap: 32 or more use the cores better)")
    p.add_argument("--config", default=None, metavar="FILE.toml", help="[env] and [td3]/[ppo] settings")
    p.add_argument("--out", default=None, metavar="DIR", help="folder for checkpoint.pt (the policy), resume.pt "
                   "(the training state), scalars.csv, tensorboard/; default runs/ROBOT_MODE_ALGO")
    p.add_argument("--resume", action="store_true", help="continue the run in DIR (reads DIR/resume.pt)")
    p.add_argument("--budget-s", dest="budget_s", type=positive_float, default=None, help="stop after this wall time")
    p.add_argument("--seed", type=int, default=None)
    p.set_defaults(func=cmd_train)

    p = sub.add_parser("eval", help="evaluate a checkpoint on held-out seeds with the walk metrics")
    p.add_argument("--checkpoint", required=True, metavar="PATH", help="checkpoint.pt or its training folder")
    p.add_argument("--episodes", type=positive_int, default=10)
    p.add_argument("--seconds", type=positive_float, default=None, help="episode length (default: as trained)")
    p.add_argument("--seed", type=int, default=100_000, help="first episode seed (training uses small seeds)")
    p.add_argument("--video", default=None, metavar="FILE.mp4", help="video of the first episode")
    p.add_argument("--json", default=None, metavar="FILE")
    p.set_defaults(func=cmd_eval)

    p = sub.add_parser("export", help="export a checkpoint's actor + normaliser as a torch.export program (.pt2)")
    p.add_argument("--checkpoint", required=True, metavar="PATH", help="checkpoint.pt or its training folder")
    p.add_argument("--out", default=None, metavar="policy.pt2", help="default: policy.pt2 next to the checkpoint")
    p.set_defaults(func=cmd_export)

    p = sub.add_parser("build", help="compile the C++ cores now, in the foreground (otherwise the first run starts "
                                     "a background build)")
    p.add_argument("--jobs", type=int, default=None, help="compilers at a time (default: one per CPU)")
    p.set_defaults(func=cmd_build)

    sub.add_parser("bridge", help="run the simulator as a robot on LowState/LowCmd (see `stridelab bridge -h`)",
                   add_help=False)
    sub.add_parser("deploy", help="run a controller through LowState/LowCmd (see `stridelab deploy -h`)",
                   add_help=False)
    sub.add_parser("study", help="run controllers x scenarios x seeds and report them (see `stridelab study -h`)",
                   add_help=False)
    sub.add_parser("compare-logs", help="compare the joints of two deploy logs (see `stridelab compare-logs -h`)",
                   add_help=False)
    return parser


# Commands whose parsers live with their layer (the SDK's bridge and deploy runner also run as
# `python -m stridelab.sdk.bridge` / `... .deploy`, which is how tests start them as processes).
DELEGATED = {"bridge": "stridelab.sdk.bridge", "deploy": "stridelab.sdk.deploy",
             "compare-logs": "stridelab.sdk.compare_logs", "study": "stridelab.studies.study"}


def main(argv: list[str] | None = None) -> int:
    try:
        return _main(argv)
    except BrokenPipeError:
        # the reader stopped reading (`stridelab robots --json | head`): not an error of the run.
        # Point stdout at /dev/null so the interpreter's final flush does not raise again.
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 0


def _main(argv: list[str] | None) -> int:
    from_command_line = argv is None
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv and argv[0] in DELEGATED:
        import importlib
        try:
            code = int(importlib.import_module(DELEGATED[argv[0]]).main(argv[1:]) or 0)
            if from_command_line:   # the process's own entry: Booster's SDK must not see it finalise
                from stridelab.sdk.booster import leave_process
                return leave_process(code)
            return code
        except UserError as exc:
            print(f"stridelab: error: {exc}", file=sys.stderr)
            return EXIT_USER_ERROR
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except UserError as exc:
        print(f"stridelab: error: {exc}", file=sys.stderr)
        return EXIT_USER_ERROR
    except KeyboardInterrupt:
        print("stridelab: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
