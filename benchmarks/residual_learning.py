"""The headline learning result: does a residual policy beat the bare reference, and pure RL?

    python benchmarks/residual_learning.py [--budget-s 900] [--episodes 20] [--only reference,residual_td3]

Scenario (fixed, stated in the JSON; SCENARIOS below): LittleDog trots at 0.25 m/s with its torso
60% heavier, the torso's centre of mass moved 20 mm forward and 8 mm left, and ground friction 0.5. The reference
controller keeps its nominal model, so it over-runs the command and drifts sideways; its trot also
rocks in yaw at the step frequency, the largest part of velocity_rmse.

Two baselines are evaluated, not trained: `reference` (the MPC + WBC as it is) and
`reference_integral` (the same with an integral of the velocity error on its command,
control/integral.py), the classical answer to a steady bias. Each learner trains for the same
wall-clock budget (2 env worker processes), then every controller is evaluated on the same held-out
seeds (100000 + i; training uses small seeds) with the metrics of `stridelab walk`; each learner's
velocity_rmse gain is quoted against both baselines (`gain_vs`). `--only` runs a subset (names
separated by commas or spaces) and keeps the other entries of an existing JSON, so a long run can
be done in parts. Writes benchmarks/results/residual_learning.json (layout: docs/benchmarks.md) and
docs/residual_learning.png (learning curves), and the checkpoints under runs/residual_learning/.

`--robot t1` runs the same learners on the T1 instead (the longer run of the T1 residual
and direct training): the retracted T1 walks at 0.25 m/s with its torso 25% heavier, the torso's
centre of mass 30 mm forward and 10 mm left, and ground friction 0.6, into
benchmarks/results/residual_learning_t1.json, docs/residual_learning_t1.png and
runs/residual_learning_t1/.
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

from stridelab.envs import EnvConfig, LocomotionEnv  # noqa: E402
from stridelab.studies.training import JOINT_RESIDUAL_TD3, evaluate, policy_from_checkpoint, train_policy  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
# dense tracking: the squared velocity error is what velocity_rmse measures. Survival 1 (the
# set's 0.25 left every step of a walking robot negative, so a policy without the reference
# underneath was paid to fall early, and both pure learners did): surviving now pays for every
# learner alike; for the residuals, which do not fall, it is a constant
DENSE_TRACKING = {"tracking_vx": 0.0, "tracking_vy": 0.0, "tracking_yaw": 0.0, "tracking_error_sq": -10.0,
                  "survival": 1.0}
SCENARIOS = {   # robot -> what is perturbed, stated in the JSON, and the env table
    "littledog": {
        "perturbation": {"base_mass_scale": 1.6, "com_offset": [0.02, 0.008, 0.0], "friction": 0.5},
        "scenario": ("LittleDog trot at vx = 0.25 m/s; torso mass x1.6, torso CoM offset (+20 mm x, +8 mm y), "
                     "ground friction 0.5; the reference keeps the nominal model"),
        "title": "LittleDog trot 0.25 m/s, perturbed: learning curves",
        "env": {"gait": "trot", "command": [0.25, 0.0, 0.0], "episode_s": 10.0, "init_joint_noise": 0.05,
                "reward_weights": DENSE_TRACKING},
    },
    "t1": {
        "perturbation": {"base_mass_scale": 1.25, "com_offset": [0.03, 0.01, 0.0], "friction": 0.6},
        "scenario": ("T1 (retracted arms) walk at vx = 0.25 m/s; torso mass x1.25, torso CoM offset (+30 mm x, "
                     "+10 mm y), ground friction 0.6; the reference keeps the nominal model"),
        "title": "T1 walk 0.25 m/s, perturbed: learning curves",
        # on top of the T1's own reward set (the thesis's table A.2). Survival 5: the set's
        # penalties charge the walking reference itself about 3.4 a step (2.2 of it on its
        # ankle-pitch stops, see the README's humanoid section), so below ~4 an episode that
        # ends in an early fall scores higher than a full one
        "env": {"variant": "retracted", "gait": "walk", "command": [0.25, 0.0, 0.0], "episode_s": 10.0,
                "init_joint_noise": 0.02, "reward_weights": {**DENSE_TRACKING, "survival": 5.0}},
    },
}
# the residual corrects the reference's own command (velocity, yaw rate, body height): the MPC keeps
# planning feasible steps whatever the policy does, so exploration never knocks the robot over
# bounds: +-0.15 m/s on vx and vy, +-0.1 rad/s yaw rate, +-5% body height (the biases to undo are
# ~0.08-0.09 m/s; wider bounds only let an untrained actor's saturated outputs do more harm)
RESIDUAL = {"action_kind": "reference", "action_reference_scales": [0.15, 0.15, 0.1, 0.05]}
# the joint-level residual: the default kind, torques added to the WBC's (0.15 of each motor's effort)
JOINT_RESIDUAL = {"action_kind": "torques"}
RESIDUAL_TD3 = {"learning_starts": 0, "noise_max": 0.3, "batch_size": 256, "updates_per_step": 4,
                "actor_hidden": (128, 128), "critic_hidden": (256, 256), "buffer_size": 300_000,
                "log_every": 1000, "checkpoint_every": 10000}
BASELINES = {"reference": {}, "reference_integral": {"base_controller": "reference_integral"}}
METHODS = {   # name -> (mode, algo, env overrides, algorithm overrides)
    # the residual explores from the start around the zero action (the actor starts near zero), one
    # update per transition (4 per vector step of 4 envs), small networks for a 4-D action
    "residual_td3": ("residual", "td3", RESIDUAL, RESIDUAL_TD3),
    # the same learner on the joint-level residual (the actor's output gate starts at 0: rl/networks.py),
    # exploring at a third of the noise: LittleDog's perturbed trot under uniform torque noise of
    # +-0.3 of the residual's range (+-4.5% of each motor's effort) falls within 5 s, under +-0.1 it
    # walks the 10 s (measured), and a TD3 exploring at noise_max 0.3 spent its episodes falling.
    # The critic trains alone for the first 10k env steps (Silver et al.'s burn-in): with the actor
    # learning from the first transitions its 12 torques turned harmful within 3k steps and the
    # episodes shrank from 500 steps to ~40 (measured), though the reference under that noise earns
    # +0.23 to +0.45 a step. The burn-in alone did not hold it: 3k steps after the actor started the
    # episodes fell to ~40 steps again (returns -200 against the reference's +210; measured), the
    # actor following the critic's slope out of the narrow band of actions its data covers. So the
    # actor's loss also pays for leaving the reference (action_l2, TD3+BC's form and weight 1/2.5).
    # These three are train_policy's defaults for a joint-level residual (JOINT_RESIDUAL_TD3:
    # noise_max 0.1, actor_starts 10k, action_l2 0.4); named here because RESIDUAL_TD3 sets its own noise
    "residual_td3_joint": ("residual", "td3", JOINT_RESIDUAL, {**RESIDUAL_TD3, **JOINT_RESIDUAL_TD3}),
    "residual_ppo": ("residual", "ppo", RESIDUAL, {"rollout_steps": 128, "init_log_std": -1.0, "hidden": (128, 128)}),
    "direct_td3": ("direct", "td3", {}, {"learning_starts": 5000, "buffer_size": 300_000, "log_every": 2000,
                                         "checkpoint_every": 20000}),
    "direct_ppo": ("direct", "ppo", {}, {"rollout_steps": 256, "hidden": (128, 128)}),
}
# envs per learner where it differs from --envs: a direct PPO step is cheap, and 32 envs stepped
# together (envs/vector_env.py) give it 3.4x the env steps per second of 4 (measured: 2640 against
# 780); the residual envs' reference controller is the cost there, so more envs add nothing
TRAIN_ENVS = {"direct_ppo": 32, "direct_td3": 32}
KEYS = ("velocity_rmse", "vx_rmse", "vy_rmse", "yaw_rate_rmse", "fall_rate", "return_mean", "mean_vx", "mean_vy",
        "mean_yaw_rate", "vx_tracking_error")
ALL = [*BASELINES, *METHODS]


def parse_only(values: list[str] | None) -> list[str] | None:
    """--only's names, separated by commas or spaces; an unknown one is an error naming the known."""
    if values is None:
        return None
    names = [n for v in values for n in v.split(",") if n]
    unknown = [n for n in names if n not in ALL]
    if unknown:
        raise SystemExit(f"--only: unknown name(s) {', '.join(unknown)}; choose from {', '.join(ALL)}")
    return names


def gains(result: dict) -> None:
    """Each learner's velocity_rmse gain (share lower, positive = better) against each baseline."""
    for name in METHODS:
        entry = result.get(name)
        if not entry or entry.get("velocity_rmse") is None:
            continue
        entry["gain_vs"] = {b: (round(1.0 - entry["velocity_rmse"] / result[b]["velocity_rmse"], 4)
                                if result.get(b, {}).get("velocity_rmse") else None) for b in BASELINES}


def env_table(robot: str, extra: dict) -> dict:
    sc = SCENARIOS[robot]
    d = {**sc["env"], "perturbation": sc["perturbation"]}
    d.update(extra)
    return d


def env_config(robot: str, mode: str, extra: dict) -> EnvConfig:
    return EnvConfig.from_dict({"robot": robot, "mode": mode, **env_table(robot, extra)})


def physics_step(config: EnvConfig) -> float:
    """The physics step (s) an env of `config` runs at."""
    env = LocomotionEnv(config)
    dt = env.sim.dt
    env.close()
    return dt


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--budget-s", type=float, default=900.0, help="training wall time per learner (s)")
    ap.add_argument("--episodes", type=int, default=20)
    ap.add_argument("--envs", type=int, default=4, help="envs per learner (over 2 worker processes; TRAIN_ENVS "
                                                        "overrides it per learner)")
    ap.add_argument("--only", nargs="*", default=None, help="subset of: " + ",".join(ALL))
    ap.add_argument("--robot", default="littledog", choices=sorted(SCENARIOS))
    ap.add_argument("--out", default=None, help="default benchmarks/results/residual_learning[_ROBOT].json")
    ap.add_argument("--runs", default=None, help="default runs/residual_learning[_ROBOT]")
    ap.add_argument("--plot", default=None, help="default docs/residual_learning[_ROBOT].png")
    ap.add_argument("--eval-only", action="store_true",
                    help="no training: evaluate the reference and the kept checkpoints in --runs on the current "
                         "code, into the JSON's 'reevaluated' table (the training rows stay as they were)")
    args = ap.parse_args()
    suffix = "" if args.robot == "littledog" else f"_{args.robot}"
    args.out = args.out or str(REPO / f"benchmarks/results/residual_learning{suffix}.json")
    args.runs = args.runs or str(REPO / f"runs/residual_learning{suffix}")
    args.plot = args.plot or str(REPO / f"docs/residual_learning{suffix}.png")
    args.only = parse_only(args.only)
    names = args.only or ALL
    if args.eval_only:
        return reevaluate(args, names)
    out = Path(args.out)
    result = json.loads(out.read_text()) if out.exists() and args.only else {}
    sc = SCENARIOS[args.robot]
    info = machine_info()
    commit = _commit()
    result.update({"robot": args.robot, "scenario": sc["scenario"], "perturbation": sc["perturbation"],
                   "budget_s": args.budget_s,
                   "eval_episodes": args.episodes, "eval_seeds": f"100000..{100000 + args.episodes - 1}",
                   "train_envs": args.envs, "machine": info, "load_before": os.getloadavg()})
    curves = result.setdefault("curves", {})

    for name in names:
        t0 = time.perf_counter()
        if name in BASELINES:
            mode, env_extra = "residual", BASELINES[name]
            ev = evaluate(env_config(args.robot, mode, env_extra), None, episodes=args.episodes)
            entry = {"env_steps": 0, "wall_s": 0.0}
        else:
            mode, algo, env_extra, algo_extra = METHODS[name]
            table = {"env": env_table(args.robot, env_extra), algo: algo_extra}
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

            n_envs = TRAIN_ENVS.get(name, args.envs)
            history = train_policy(args.robot, mode, algo, steps=10**8, envs=n_envs, config=table,
                                   out=run_dir, budget_s=args.budget_s, seed=1, on_log=on_log)
            curves[name] = {"steps": history["steps"], "wall_s": history["wall_s"], "return": history["return"]}
            ev = evaluate(env_config(args.robot, mode, env_extra), policy_from_checkpoint(run_dir),
                          episodes=args.episodes)
            entry = {"env_steps": int(history.final_step), "wall_s": float(history["wall_s"][-1]), "train_envs": n_envs}
        entry.update({k: ev.get(k) for k in KEYS})
        entry["physics_dt"] = physics_step(env_config(args.robot, mode, env_extra))   # direct and residual differ
        entry["eval_wall_s"] = round(time.perf_counter() - t0 - entry["wall_s"], 1)
        # each learner's own run: with --only, the rows of one JSON come from different runs
        entry["run"] = {"date": info["date"], "python_loop_10M_s": info["python_loop_10M_s"], "commit": commit}
        result[name] = entry
        gains(result)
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
        integral = result.get("reference_integral", {})
        if integral.get("velocity_rmse"):
            gain_i = 1.0 - td3["velocity_rmse"] / integral["velocity_rmse"]
            result["targets"].append({
                "target": "residual TD3 lowers velocity_rmse vs reference_integral, fall rate no higher",
                "measured": f"{100 * gain_i:.1f}% lower; fall_rate {td3['fall_rate']} vs {integral['fall_rate']}",
                "pass": bool(gain_i > 0 and td3["fall_rate"] <= integral["fall_rate"]),
            })
    result["load_after"] = os.getloadavg()
    out.write_text(json.dumps(result, indent=2) + "\n")
    plot(result, args.plot, SCENARIOS[args.robot]["title"])
    return 0


def _commit() -> str:
    import subprocess
    return subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                          cwd=REPO).stdout.strip()


def reevaluate(args, names) -> int:
    """Evaluate without training: did the code since the training run change the result?"""
    out = Path(args.out)
    result = json.loads(out.read_text()) if out.exists() else {}
    commit = _commit()
    table = result.setdefault("reevaluated", {})
    table.update({"note": "kept checkpoints evaluated on later code, no training; same scenario and seeds",
                  "machine": machine_info(), "commit": commit})
    for name in names:
        if name in BASELINES:
            ev = evaluate(env_config(args.robot, "residual", BASELINES[name]), None, episodes=args.episodes)
        else:
            mode, algo, env_extra, _ = METHODS[name]
            run_dir = Path(args.runs) / name
            if not (run_dir / "checkpoint.pt").exists():
                print(f"{name}: no checkpoint in {run_dir}; skipped", flush=True)
                continue
            ev = evaluate(env_config(args.robot, mode, env_extra), policy_from_checkpoint(run_dir),
                          episodes=args.episodes)
        table[name] = {k: ev.get(k) for k in KEYS}
        print(name, json.dumps(table[name]), flush=True)
        out.write_text(json.dumps(result, indent=2) + "\n")
    return 0


def plot(result: dict, path: str, title: str) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(6.4, 3.6))
    for name, c in result.get("curves", {}).items():
        pts = [(w, r) for w, r in zip(c["wall_s"], c["return"]) if r is not None and r == r]
        if pts:
            ax.plot([p[0] / 60 for p in pts], [p[1] for p in pts], label=name)
    for name, style in (("reference", "--"), ("reference_integral", ":")):
        ref = result.get(name, {}).get("return_mean")
        if ref is not None:
            ax.axhline(ref, color="k", ls=style, lw=1, label=f"{name} (eval)")
    ax.set_xlabel("training wall time (min)")
    ax.set_ylabel("episode return (training envs)")
    ax.set_title(title, fontsize=10)
    ax.legend(fontsize=8)
    fig.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    sys.exit(main())
