"""The headline learning result: does a residual policy beat the bare reference, and pure RL?

    python benchmarks/residual_learning.py [--budget-s 900] [--episodes 20] [--only residual_td3 ...]

Scenario (fixed, stated in the JSON): LittleDog trots at 0.25 m/s with its torso 40% heavier, the
torso's centre of mass moved 15 mm forward and 5 mm left, and ground friction 0.5. The reference
controller keeps its nominal model, so it over-runs the command and drifts sideways; its trot also
rocks in yaw at the step frequency, the largest part of velocity_rmse.

Each learner trains for the same wall-clock budget (2 env worker processes), then every controller
is evaluated on the same held-out seeds (100000 + i; training uses small seeds) with the metrics of
`stridelab walk`. Writes benchmarks/results/residual_learning.json (layout in issue 5) and
docs/residual_learning.png (learning curves), and the checkpoints under runs/residual_learning/.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from machine import machine_info  # noqa: E402

from stridelab.envs import EnvConfig  # noqa: E402
from stridelab.studies.training import evaluate, policy_from_checkpoint, train_policy  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
PERTURBATION = {"base_mass_scale": 1.6, "com_offset": [0.02, 0.008, 0.0], "friction": 0.5}
SCENARIO = ("LittleDog trot at vx = 0.25 m/s; torso mass x1.6, torso CoM offset (+20 mm x, +8 mm y), "
            "ground friction 0.5; the reference keeps the nominal model")
ENV = {
    "robot": "littledog", "gait": "trot", "command": [0.25, 0.0, 0.0], "episode_s": 10.0,
    "perturbation": PERTURBATION, "init_joint_noise": 0.05,
    # dense tracking: the squared velocity error is what velocity_rmse measures. Survival 1 (the
    # set's 0.25 left every step of a walking robot negative, so a policy without the reference
    # underneath was paid to fall early, and both pure learners did): surviving now pays for
    # every learner alike; for the residuals, which do not fall, it is a constant
    "reward_weights": {"tracking_vx": 0.0, "tracking_vy": 0.0, "tracking_yaw": 0.0, "tracking_error_sq": -10.0,
                       "survival": 1.0},
}
# the residual corrects the reference's own command (velocity, yaw rate, body height): the MPC keeps
# planning feasible steps whatever the policy does, so exploration never knocks the robot over
# bounds: +-0.15 m/s on vx and vy, +-0.1 rad/s yaw rate, +-5% body height (the biases to undo are
# ~0.08-0.09 m/s; wider bounds only let an untrained actor's saturated outputs do more harm)
RESIDUAL = {"action_kind": "reference", "action_reference_scales": [0.15, 0.15, 0.1, 0.05]}
METHODS = {   # name -> (mode, algo, env overrides, algorithm overrides)
    # the residual explores from the start around the zero action (the actor starts near zero), one
    # update per transition (4 per vector step of 4 envs), small networks for a 4-D action
    "residual_td3": ("residual", "td3", RESIDUAL, {"learning_starts": 0, "noise_max": 0.3, "batch_size": 256,
                                                   "updates_per_step": 4, "actor_hidden": (128, 128),
                                                   "critic_hidden": (256, 256), "buffer_size": 300_000,
                                                   "log_every": 1000, "checkpoint_every": 10000}),
    "residual_ppo": ("residual", "ppo", RESIDUAL, {"rollout_steps": 128, "init_log_std": -1.0, "hidden": (128, 128)}),
    "direct_td3": ("direct", "td3", {}, {"learning_starts": 5000, "buffer_size": 300_000, "log_every": 2000,
                                         "checkpoint_every": 20000}),
    "direct_ppo": ("direct", "ppo", {}, {"rollout_steps": 256, "hidden": (128, 128)}),
}
KEYS = ("velocity_rmse", "fall_rate", "return_mean", "mean_vx", "mean_vy", "mean_yaw_rate", "vx_tracking_error")


def env_table(mode: str, extra: dict) -> dict:
    d = {k: v for k, v in ENV.items() if k != "robot"}
    d.update(extra)
    return d


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--budget-s", type=float, default=900.0, help="training wall time per learner (s)")
    ap.add_argument("--episodes", type=int, default=20)
    ap.add_argument("--envs", type=int, default=4, help="env worker processes per learner")
    ap.add_argument("--only", nargs="*", default=None, help="subset of: reference " + " ".join(METHODS))
    ap.add_argument("--out", default=str(REPO / "benchmarks/results/residual_learning.json"))
    ap.add_argument("--runs", default=str(REPO / "runs/residual_learning"))
    ap.add_argument("--plot", default=str(REPO / "docs/residual_learning.png"))
    ap.add_argument("--eval-only", action="store_true",
                    help="no training: evaluate the reference and the kept checkpoints in --runs on the current "
                         "code, into the JSON's 'reevaluated' table (the training rows stay as they were)")
    args = ap.parse_args()
    names = args.only or ["reference", *METHODS]
    if args.eval_only:
        return reevaluate(args, names)
    out = Path(args.out)
    result = json.loads(out.read_text()) if out.exists() and args.only else {}
    result.update({"scenario": SCENARIO, "perturbation": PERTURBATION, "budget_s": args.budget_s,
                   "eval_episodes": args.episodes, "eval_seeds": f"100000..{100000 + args.episodes - 1}",
                   "train_envs": args.envs, "machine": machine_info(), "load_before": os.getloadavg()})
    curves = result.setdefault("curves", {})

    for name in names:
        t0 = time.perf_counter()
        if name == "reference":
            cfg = EnvConfig.from_dict({"robot": "littledog", "mode": "residual", **env_table("residual", {})})
            ev = evaluate(cfg, None, episodes=args.episodes)
            entry = {"env_steps": 0, "wall_s": 0.0}
        else:
            mode, algo, env_extra, algo_extra = METHODS[name]
            table = {"env": env_table(mode, env_extra), algo: algo_extra}
            run_dir = Path(args.runs) / name
            if run_dir.exists():
                for f in run_dir.glob("*"):
                    if f.is_file():
                        f.unlink()
            log = []

            def on_log(step, scalars, wall, log=log, name=name):
                log.append((step, wall, scalars.get("return")))
                if len(log) % 10 == 0:
                    print(f"  {name}: {step} steps, {wall:.0f} s, return {scalars.get('return')}", flush=True)

            history = train_policy("littledog", mode, algo, steps=10**8, envs=args.envs, config=table,
                                   out=run_dir, budget_s=args.budget_s, seed=1, on_log=on_log)
            curves[name] = {"steps": history["steps"], "wall_s": history["wall_s"], "return": history["return"]}
            cfg = EnvConfig.from_dict({"robot": "littledog", "mode": mode, **table["env"]})
            ev = evaluate(cfg, policy_from_checkpoint(run_dir), episodes=args.episodes)
            entry = {"env_steps": int(history.final_step), "wall_s": float(history["wall_s"][-1])}
        entry.update({k: ev.get(k) for k in KEYS})
        entry["eval_wall_s"] = round(time.perf_counter() - t0 - entry["wall_s"], 1)
        result[name] = entry
        print(name, json.dumps(entry), flush=True)
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(json.dumps(result, indent=2) + "\n")

    ref = result.get("reference", {}).get("velocity_rmse")
    td3 = result.get("residual_td3", {})
    if ref and td3.get("velocity_rmse") is not None:
        gain = 1.0 - td3["velocity_rmse"] / ref
        result["targets"] = [{
            "target": "residual TD3 lowers velocity_rmse by >= 25% vs the reference, fall rate no higher",
            "measured": f"{100 * gain:.1f}% lower; fall_rate {td3['fall_rate']} vs {result['reference']['fall_rate']}",
            "pass": bool(gain >= 0.25 and td3["fall_rate"] <= result["reference"]["fall_rate"]),
        }]
    result["load_after"] = os.getloadavg()
    out.write_text(json.dumps(result, indent=2) + "\n")
    plot(result, args.plot)
    return 0


def reevaluate(args, names) -> int:
    """Evaluate without training: did the code since the training run change the result?"""
    import subprocess
    out = Path(args.out)
    result = json.loads(out.read_text()) if out.exists() else {}
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                            cwd=REPO).stdout.strip()
    table = result.setdefault("reevaluated", {})
    table.update({"note": "kept checkpoints evaluated on later code, no training; same scenario and seeds",
                  "machine": machine_info(), "commit": commit})
    for name in names:
        if name == "reference":
            cfg = EnvConfig.from_dict({"robot": "littledog", "mode": "residual", **env_table("residual", {})})
            ev = evaluate(cfg, None, episodes=args.episodes)
        else:
            mode, algo, env_extra, _ = METHODS[name]
            run_dir = Path(args.runs) / name
            if not (run_dir / "checkpoint.pt").exists():
                print(f"{name}: no checkpoint in {run_dir}; skipped", flush=True)
                continue
            cfg = EnvConfig.from_dict({"robot": "littledog", "mode": mode, **env_table(mode, env_extra)})
            ev = evaluate(cfg, policy_from_checkpoint(run_dir), episodes=args.episodes)
        table[name] = {k: ev.get(k) for k in KEYS}
        print(name, json.dumps(table[name]), flush=True)
        out.write_text(json.dumps(result, indent=2) + "\n")
    return 0


def plot(result: dict, path: str) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(6.4, 3.6))
    for name, c in result.get("curves", {}).items():
        pts = [(w, r) for w, r in zip(c["wall_s"], c["return"]) if r is not None and r == r]
        if pts:
            ax.plot([p[0] / 60 for p in pts], [p[1] for p in pts], label=name)
    ref = result.get("reference", {}).get("return_mean")
    if ref is not None:
        ax.axhline(ref, color="k", ls="--", lw=1, label="reference (eval)")
    ax.set_xlabel("training wall time (min)")
    ax.set_ylabel("episode return (training envs)")
    ax.set_title("LittleDog trot 0.25 m/s, perturbed: learning curves", fontsize=10)
    ax.legend(fontsize=8)
    fig.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    sys.exit(main())
