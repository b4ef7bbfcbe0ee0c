"""Pure RL from scratch: how long PPO and TD3 take to learn to walk on this machine's CPUs.

    python benchmarks/pure_rl.py [--only littledog_ppo] [--budget-s S] [--resume] [--episodes 20]

Each entry trains one learner in direct mode (the policy gives the joint position targets, no
reference controller underneath) under the default reward for learning from scratch
(envs/rewards.py "locomotion", Ji-Dog: its proposal's goal-reaching set) with velocity commands
resampled over the robot's limits, for `--budget-s` seconds of training wall time. Training runs
in segments of `--eval-every-s`; after each, the deterministic policy is evaluated on held-out
seeds (100000 + i) at the nominal command, and `time_to_walk_s` is the training wall time at the
first evaluation with fall_rate 0 and vx_tracking_error <= 0.15. The last policy is then
evaluated on `--episodes` held-out 10 s episodes at the nominal command and on each command of
COMMANDS (`--command-episodes` each), and once more without observation noise from starts
0.03 rad off home (`noise_free`: what the study's run loop gives the policy).

Resumable: each run's folder (runs/pure_rl/NAME) keeps the checkpoint and the benchmark's own
progress (bench.json: evaluations, training wall time so far); `--resume` continues an
interrupted run from them, with the wall time summed over its parts. Without `--resume` a run
starts afresh. `--only` runs a subset and keeps the other entries of an existing JSON.

Writes benchmarks/results/pure_rl.json (one entry per run; layout in docs/benchmarks.md) and the
learning-curve plot docs/pure_rl_<robot>.png (wall time and env steps on x).
"""
from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from machine import machine_info  # noqa: E402

from stridelab.envs import EnvConfig  # noqa: E402
from stridelab.models import UserError  # noqa: E402
from stridelab.studies.training import checkpoint_env_config, evaluate, policy_from_checkpoint, train_policy  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
COMMANDS = {"vx0.1": (0.1, 0.0, 0.0), "vx0.3": (0.3, 0.0, 0.0), "vy0.15": (0.0, 0.15, 0.0),
            "vx0.2_yaw0.5": (0.2, 0.0, 0.5), "stand": (0.0, 0.0, 0.0)}
DEFAULT_BUDGET_S = 2700.0
WALK_FALL_RATE, WALK_VX_ERROR = 0.0, 0.15      # what counts as walking for time_to_walk_s

T1_TRACKING = {"tracking_vx": 0.0, "tracking_vy": 0.0, "tracking_yaw": 0.0,
               "tracking_lin_vel": 2.0, "tracking_ang_vel": 2.0}
# name -> robot, algo, train envs, nominal command (None: the goal task), [env] and [algo] tables.
# PPO: 128 envs x 24 steps a rollout (3072 samples, 4 minibatches of 768). TD3: 32 envs, a
# quarter of an update per env step at batch 256: on the shared 2 cores an update took ~33 ms, so
# an update-to-data ratio of 1 held TD3 to ~30 env steps/s (80k in 45 min) while the envs alone
# step ~2000/s; the update compute, not the samples, is what a CPU run is short of
RUNS = {
    "littledog_ppo": dict(robot="littledog", algo="ppo", envs=128, command=(0.3, 0.0, 0.0), env={}, algo_cfg={}),
    # TD3's policy is deterministic: it follows the critic's gradient in the action, and under the
    # default kernels (width a quarter of the command limit) that gradient is flat at a standstill
    # (0.003 of the vx kernel at 0 m/s, 0.02 at 0.05 m/s): a 45-minute run learned to stand and never
    # moved. Here the kernels are twice as wide (standing earns 0.24, 0.05 m/s 0.37) and feet_phase,
    # the gait clock's contact match, weighs 1.5 (Playground's T1: 1.0) so that stepping in place pays
    # on the way to walking: standing ~1.5 a second, stepping 2.2, walking 3.0. Measured: it still
    # stands after 45 minutes (751k env steps; docs/rl.md), so the flat gradient was not all of it.
    "littledog_td3": dict(robot="littledog", algo="td3", envs=32, command=(0.3, 0.0, 0.0),
                          env={"tracking_sigma_share": 0.5, "reward_weights": {"feet_phase": 1.5}},
                          algo_cfg={"updates_per_env_step": 0.25, "batch_size": 256, "learning_starts": 5000,
                                    "actor_output_gate": False,
                                    "noise_max": 0.3, "buffer_size": 300_000, "checkpoint_every": 50_000}),
    # The T1 as its thesis trains it: the 12 leg joints driven, arms, waist and head held by PD at the
    # variant's pose (EnvConfig.action_joints "legs", the biped default), velocity commands over the
    # spec's limits, the gait clock, actor noise and the privileged critic, table A.1's randomisation,
    # table A.2's rewards scaled per second and clipped at 0 as legged_gym (and booster_gym after it)
    # shape them. Its three tracking kernels have legged_gym's fixed width 0.25 (m/s)^2, which pays a
    # T1 standing still under the 0.3 m/s command 93% of a perfect walk's tracking and survival
    # (0.70 + 1 + 2 + 0.25 of 4.25): a policy trained under it for an hour stood still. They are
    # replaced by the default set's kernels, widths from the T1's command limits, at the table's
    # weights (vx and vy together 2, yaw 2): standing still then earns 64% (0.47 + 2 + 0.25).
    # The clock steps at 1.25 Hz with 40% swing, where published T1 policies step at
    # 1-2 Hz (the model-based walk's 0.83 Hz is slower than any of them). Both variants from the same
    # budget and seed, for the thesis's question: do rested arms converge faster?
    **{f"t1_{variant}_ppo": dict(robot="t1", algo="ppo", envs=128, command=(0.3, 0.0, 0.0), budget_s=10800.0,
                                 env={"variant": variant, "action_joints": "legs", "clock_period": 0.8,
                                      "clock_duty": 0.6, "randomization": {"preset": "thesis"},
                                      "reward_per_second": True, "reward_clip_min": 0.0,
                                      "reward_weights": T1_TRACKING},
                                 algo_cfg={"checkpoint_every": 20})
       for variant in ("retracted", "rested")},
    "jidog4_ppo": dict(robot="jidog4", algo="ppo", envs=128, command=None,
                       env={"task": "goal", "action_kind": "position"}, algo_cfg={}),
    "jidog4_ppo_velocity": dict(robot="jidog4", algo="ppo", envs=128, command=None, init_from="jidog4_ppo",
                                env={"task": "goal", "action_kind": "velocity"}, algo_cfg={}),
    "jidog4_ppo_torque": dict(robot="jidog4", algo="ppo", envs=128, command=None, init_from="jidog4_ppo_velocity",
                              env={"task": "goal", "action_kind": "torque"}, algo_cfg={}),
}
METRIC_KEYS = ("fall_rate", "vx_tracking_error", "velocity_rmse", "vx_rmse", "vy_rmse", "yaw_rate_rmse",
               "mean_vx", "mean_vy", "mean_yaw_rate", "return_mean")


def _commit() -> str:
    return subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                          cwd=REPO).stdout.strip()


def eval_config(run_dir: Path, command) -> EnvConfig:
    """The trained env's config with a fixed command (the goal task keeps its goals)."""
    cfg, _ = checkpoint_env_config(run_dir)
    d = cfg.to_dict()
    if command is not None:
        d["command"] = list(command)
    return EnvConfig.from_dict(d)


def noise_free_env(d: dict) -> dict:
    """An env config as the study's run loop sees it: no observation noise, the joints started
    +-0.03 rad off home (training's noise can hide a fall that a noise-free start meets; docs/rl.md)."""
    return {**d, "obs_noise": {}, "init_joint_noise": 0.03}


def metrics(result: dict) -> dict:
    out = {k: result.get(k) for k in METRIC_KEYS}
    out["episodes"] = len(result["episodes"])
    if "mean_goal_speed" in result:
        out["mean_goal_speed"] = result["mean_goal_speed"]
    return out


def goal_speed(config: EnvConfig, policy, episodes: int) -> dict:
    """The goal task: falls and the mean speed toward the goal (distance to the goal closed per
    second, each step measured to the goal it began with: a reached goal is replaced at once)."""
    import numpy as np
    import torch
    from stridelab.envs import LocomotionEnv
    env = LocomotionEnv(config)
    speeds, falls, returns = [], [], []
    for ep in range(episodes):
        obs, _ = env.reset(seed=100_000 + ep)
        closed, ret, done, info = 0.0, 0.0, False, {}
        while not done:
            with torch.no_grad():
                a = policy(torch.as_tensor(obs["actor"]).unsqueeze(0)).squeeze(0).numpy()
            goal = env.goal.copy()
            before = float(np.linalg.norm(goal - env.state.base_pos[:2]))
            obs, r, term, trunc, info = env.step(a)
            closed += before - float(np.linalg.norm(goal - env.state.base_pos[:2]))
            ret += r
            done = term or trunc
        speeds.append(closed / env.sim.t)
        falls.append(bool(info.get("fell")))
        returns.append(ret)
    env.close()
    return {"fall_rate": float(np.mean(falls)), "mean_goal_speed": float(np.mean(speeds)),
            "return_mean": float(np.mean(returns)), "episodes": [{}] * episodes}


def evaluate_run(spec: dict, run_dir: Path, episodes: int) -> dict:
    policy = policy_from_checkpoint(run_dir)
    cfg = eval_config(run_dir, spec["command"])
    if spec["command"] is None:
        return goal_speed(cfg, policy, episodes)
    return evaluate(cfg, policy, episodes=episodes)


def walks(m: dict) -> bool:
    err = m.get("vx_tracking_error")
    if "mean_goal_speed" in m:
        return m["fall_rate"] <= WALK_FALL_RATE and m["mean_goal_speed"] >= 0.2
    return m["fall_rate"] <= WALK_FALL_RATE and err is not None and err <= WALK_VX_ERROR


def read_curve(run_dir: Path) -> dict:
    import csv
    path = run_dir / "scalars.csv"
    curve = {"steps": [], "wall_s": [], "return": [], "episode_length": []}
    if not path.is_file():
        return curve
    for row in csv.DictReader(open(path)):
        for k in curve:
            v = row.get("step" if k == "steps" else k)
            curve[k].append(float(v) if v not in (None, "", "nan") else None)
    return curve


def run_one(name: str, args, log) -> dict:
    spec = RUNS[name]
    run_dir = Path(args.runs) / name
    state_path = run_dir / "bench.json"
    if args.resume and state_path.is_file():
        state = json.loads(state_path.read_text())
        log(f"{name}: resuming at {state['wall_s']:.0f} s of training, {state['env_steps']} env steps")
    else:
        if run_dir.exists():
            shutil.rmtree(run_dir)
        state = {"wall_s": 0.0, "env_steps": 0, "evals": [], "time_to_walk_s": None, "segments": 0,
                 "eval_wall_s": 0.0}
    config = {"env": dict(spec["env"]), spec["algo"]: dict(spec["algo_cfg"])}
    if spec.get("init_from") and state["segments"] == 0:
        src = Path(args.runs) / spec["init_from"]
        if not (src / "resume.pt").is_file():
            raise UserError(f"{name} starts from {spec['init_from']}'s policy, which has no checkpoint in {src}; "
                            f"run --only {spec['init_from']} first")
        config[spec["algo"]]["init_checkpoint"] = str(src / "resume.pt")   # with the critic
    budget = budget_of(name, args)
    while state["wall_s"] < budget - 1.0:
        segment = min(args.eval_every_s, budget - state["wall_s"])
        t_seg = time.time()

        def on_log(step, scalars, wall, t_seg=t_seg):
            log(f"{name}: {step:>9d} steps  {state['wall_s'] + wall:7.0f} s  return {scalars.get('return', float('nan')):7.3f}"
                f"  episode length {scalars.get('episode_length', float('nan')):5.0f}")

        h = train_policy(spec["robot"], "direct", spec["algo"], steps=10**12, envs=spec["envs"], config=config,
                         out=run_dir, resume=state["segments"] > 0, budget_s=segment, seed=0, on_log=on_log)
        state["segments"] += 1
        state["env_steps"] = int(h.final_step)
        state["wall_s"] = float(h["wall_s"][-1]) if h.get("wall_s") else state["wall_s"] + segment
        config[spec["algo"]].pop("init_checkpoint", None)
        t_eval = time.time()
        m = metrics(evaluate_run(spec, run_dir, args.check_episodes))
        state["eval_wall_s"] += time.time() - t_eval
        state["evals"].append({"wall_s": state["wall_s"], "env_steps": state["env_steps"], **m})
        if state["time_to_walk_s"] is None and walks(m):
            state["time_to_walk_s"] = state["wall_s"]
        log(f"{name}: check at {state['wall_s']:.0f} s: fall_rate {m['fall_rate']:.2f}, "
            f"vx_tracking_error {m.get('vx_tracking_error')}, mean_vx {m.get('mean_vx')}"
            + (f", goal speed {m['mean_goal_speed']:.3f}" if "mean_goal_speed" in m else ""))
        state_path.write_text(json.dumps(state, indent=1))
    t_eval = time.time()
    final = metrics(evaluate_run(spec, run_dir, args.episodes))
    commands = {}
    if spec["command"] is not None:
        policy = policy_from_checkpoint(run_dir)
        for key, cmd in COMMANDS.items():
            commands[key] = metrics(evaluate(eval_config(run_dir, cmd), policy, episodes=args.command_episodes))
            log(f"{name}: {key}: fall_rate {commands[key]['fall_rate']:.2f}, mean_vx {commands[key]['mean_vx']}")
    noise_free = None
    if spec["command"] is not None:
        d = noise_free_env(eval_config(run_dir, spec["command"]).to_dict())
        noise_free = metrics(evaluate(EnvConfig.from_dict(d), policy_from_checkpoint(run_dir), episodes=args.episodes))
        log(f"{name}: noise-free: fall_rate {noise_free['fall_rate']:.2f}, mean_vx {noise_free['mean_vx']}")
    state["eval_wall_s"] += time.time() - t_eval
    state_path.write_text(json.dumps(state, indent=1))
    entry = {"robot": spec["robot"], "algo": spec["algo"], "train_envs": spec["envs"], "wall_s": round(state["wall_s"], 1),
             "env_steps": state["env_steps"], "budget_s": budget, "time_to_walk_s": state["time_to_walk_s"],
             "nominal_command": list(spec["command"]) if spec["command"] is not None else "goal",
             **final, "commands": commands, "noise_free": noise_free, "checks": state["evals"], "curve": read_curve(run_dir),
             "eval_wall_s": round(state["eval_wall_s"], 1), "segments": state["segments"],
             "env": spec["env"], "config": spec["algo_cfg"], "run": str(run_dir)}
    return entry


def partial_entry(name: str, args) -> dict | None:
    """What an unfinished run has reached (its bench.json and training log), marked partial: the
    metrics are its last check's, over --check-episodes."""
    spec, run_dir = RUNS[name], Path(args.runs) / name
    path = run_dir / "bench.json"
    if not path.is_file():
        return None
    state = json.loads(path.read_text())
    last = state["evals"][-1] if state["evals"] else {}
    return {"robot": spec["robot"], "algo": spec["algo"], "train_envs": spec["envs"], "partial": True,
            "wall_s": round(state["wall_s"], 1), "env_steps": state["env_steps"], "budget_s": budget_of(name, args),
            "time_to_walk_s": state["time_to_walk_s"],
            "nominal_command": list(spec["command"]) if spec["command"] is not None else "goal",
            **{k: v for k, v in last.items() if k not in ("wall_s", "env_steps")}, "commands": {},
            "checks": state["evals"], "curve": read_curve(run_dir), "eval_wall_s": round(state["eval_wall_s"], 1),
            "segments": state["segments"], "env": spec["env"], "config": spec["algo_cfg"], "run": str(run_dir)}


def budget_of(name: str, args) -> float:
    return args.budget_s or RUNS[name].get("budget_s", DEFAULT_BUDGET_S)


BASELINE_SECONDS = 10.0


def baselines(robot: str, command, variants=(None,)) -> dict:
    """The model-based baselines at a run's nominal command, as the learners are judged: a 10 s
    episode from the home pose (docs/metrics.md's keys; the first 2 s not scored). The reference
    controllers are deterministic from a given start, so one episode is their value."""
    from stridelab.control import make_reference_controller
    from stridelab.envs import Simulator
    from stridelab.models import Command, load_robot
    from stridelab.studies import CommandSchedule, RunOptions, run_controller
    out = {}
    for kind in ("reference", "reference_integral"):
        for variant in variants:
            rob = load_robot(robot, variant)
            gait = "walk" if rob.spec.kind == "biped" else "trot"
            ctrl = make_reference_controller(rob, gait, kind=kind)
            sched = CommandSchedule.constant_command(Command(vx=command[0], vy=command[1], yaw_rate=command[2], gait=gait))
            r = run_controller(Simulator(rob), ctrl, sched, RunOptions(seconds=BASELINE_SECONDS))
            key = kind if variant is None else f"{kind}_{variant}"
            out[key] = {"fall_rate": float(bool(r["fell"])), **{k: r.get(k) for k in METRIC_KEYS[1:] if k in r}}
    return out


def add_baselines(result: dict, names, log) -> None:
    """result["baselines"][robot]: the reference controllers at the nominal command of the named
    runs' robots (the T1 in each variant its runs train), computed once per robot."""
    table = result.setdefault("baselines", {})
    for name in names:
        spec = RUNS[name]
        if spec["command"] is None or spec["robot"] in table:
            continue
        variants = sorted({RUNS[n]["env"].get("variant") for n in RUNS if RUNS[n]["robot"] == spec["robot"]
                           and RUNS[n]["command"] is not None}, key=str)
        table[spec["robot"]] = baselines(spec["robot"], spec["command"], variants)
        log(f"baselines for {spec['robot']}: " + ", ".join(f"{k} vx error {v.get('vx_tracking_error')}"
                                                          for k, v in table[spec["robot"]].items()))


def plot(result: dict, robot: str, path: Path) -> None:
    """Per robot: training return against wall time and env steps, and the held-out walking
    checks' vx tracking error against wall time with the model-based baselines as lines."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    entries = {k: v for k, v in result.items() if isinstance(v, dict) and v.get("robot") == robot}
    if not entries:
        return
    fig, axes = plt.subplots(1, 3, figsize=(14.0, 3.6))
    axes[1].sharey(axes[0])
    for name, e in entries.items():
        c = e["curve"]
        pts = [(s, w, r) for s, w, r in zip(c["steps"], c["wall_s"], c["return"]) if r is not None]
        if not pts:
            continue
        axes[0].plot([p[1] / 60 for p in pts], [p[2] for p in pts], label=name)
        axes[1].plot([p[0] / 1e6 for p in pts], [p[2] for p in pts], label=name)
        if e.get("time_to_walk_s"):
            axes[0].axvline(e["time_to_walk_s"] / 60, ls=":", lw=1, color=axes[0].lines[-1].get_color())
        checks = [c for c in e.get("checks", []) if c.get("vx_tracking_error") is not None]
        if checks:
            axes[2].plot([c["wall_s"] / 60 for c in checks], [c["vx_tracking_error"] for c in checks], "o-", ms=3,
                         label=name, color=axes[0].lines[-1].get_color() if axes[0].lines else None)
    styles = iter(["--", ":", "-.", (0, (5, 1))])
    for key, b in sorted(result.get("baselines", {}).get(robot, {}).items()):
        if b.get("vx_tracking_error") is not None:
            axes[2].axhline(b["vx_tracking_error"], color="k", lw=1, ls=next(styles, "--"),
                            label=f"{key} ({'falls' if b['fall_rate'] else 'walks'})")
    axes[2].axhline(WALK_VX_ERROR, color="tab:red", lw=0.8, alpha=0.6, label="walking threshold")
    axes[0].set_xlabel("training wall time (min, 2 cores)")
    axes[1].set_xlabel("env steps (millions)")
    axes[2].set_xlabel("training wall time (min, 2 cores)")
    axes[0].set_ylabel("episode return (training envs)")
    axes[2].set_ylabel("vx_tracking_error (held-out checks)")
    axes[2].set_ylim(0, 1.2)
    axes[0].set_title(f"{robot}: pure RL from scratch (dotted: time to walk)", fontsize=9)
    axes[2].set_title("deterministic policy vs the model-based baselines", fontsize=9)
    axes[1].legend(fontsize=8)
    axes[2].legend(fontsize=7)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--only", nargs="*", default=None, help="subset of: " + ",".join(RUNS))
    ap.add_argument("--budget-s", type=float, default=None,
                    help=f"training wall time per run (s); default: the run's own (the T1's 3 h), else {DEFAULT_BUDGET_S:.0f}")
    ap.add_argument("--eval-every-s", type=float, default=300.0, help="training seconds between walking checks")
    ap.add_argument("--episodes", type=int, default=20, help="final held-out episodes at the nominal command")
    ap.add_argument("--check-episodes", type=int, default=5, help="held-out episodes of each walking check")
    ap.add_argument("--command-episodes", type=int, default=10, help="held-out episodes per command of COMMANDS")
    ap.add_argument("--resume", action="store_true", help="continue interrupted runs from runs/pure_rl/NAME")
    ap.add_argument("--partial", action="store_true",
                    help="train nothing: write what the runs have reached so far, marked partial")
    ap.add_argument("--out", default=str(REPO / "benchmarks/results/pure_rl.json"))
    ap.add_argument("--runs", default=str(REPO / "runs/pure_rl"))
    args = ap.parse_args()
    names = list(RUNS)
    if args.only:
        names = [n for v in args.only for n in v.replace(",", " ").split()]
        unknown = [n for n in names if n not in RUNS]
        if unknown:
            print(f"error: unknown run(s) {', '.join(unknown)}; choose from {', '.join(RUNS)}", file=sys.stderr)
            return 2

    def log(msg: str) -> None:
        print(time.strftime("%H:%M:%S"), msg, flush=True)

    out = Path(args.out)
    result = json.loads(out.read_text()) if out.is_file() else {}
    if args.partial:
        for name in names:
            entry = partial_entry(name, args)
            if entry is not None and not (name in result and not result[name].get("partial")):
                result[name] = entry
                log(f"{name}: partial: {entry['wall_s']} s, {entry['env_steps']} steps")
        result["machine"], result["commit"] = machine_info(), _commit()
        out.write_text(json.dumps(result, indent=1) + "\n")
        add_baselines(result, names, log)
        out.write_text(json.dumps(result, indent=1) + "\n")
        for robot in {e["robot"] for e in result.values() if isinstance(e, dict) and "robot" in e}:
            plot(result, robot, REPO / f"docs/pure_rl_{robot}.png")
        return 0
    for name in names:
        try:
            entry = run_one(name, args, log)
        except UserError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
        # read again: another run of this script may have written its entry meanwhile
        result = json.loads(out.read_text()) if out.is_file() else {}
        result[name] = entry
        result["machine"] = machine_info()
        result["commit"] = _commit()
        out.parent.mkdir(parents=True, exist_ok=True)
        add_baselines(result, [name], log)
        out.write_text(json.dumps(result, indent=1) + "\n")
        plot(result, entry["robot"], REPO / f"docs/pure_rl_{entry['robot']}.png")
        log(f"{name}: done: wall_s {entry['wall_s']}, time_to_walk_s {entry['time_to_walk_s']}, "
            f"fall_rate {entry['fall_rate']}, vx_tracking_error {entry.get('vx_tracking_error')}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
