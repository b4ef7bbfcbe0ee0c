"""Evaluate exported pure-RL policies in their benchmark env, without the training folder.

    python benchmarks/pure_rl_exported.py t1_retracted_ppo=studies/standard/policies/t1_retracted_ppo_2h.pt2 \
        t1_rested_ppo=studies/standard/policies/t1_rested_ppo_2h.pt2 --episodes 10

Each NAME is a run of benchmarks/pure_rl.py: its env (robot, variant, randomisation, clock,
rewards) is rebuilt from that run's settings with the nominal command fixed, and the policy runs
`--episodes` held-out episodes (the seeds of pure_rl's own evaluation) with the env's observation
noise, and as many without it (the study's run loop sees no noise). The results go into
benchmarks/results/pure_rl.json under NAME -> "exported_eval", beside the run's own entry; a
training folder (runs/) need not exist, so a policy whose run was lost can still be measured.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "benchmarks"))

from pure_rl import RUNS, _commit, metrics, noise_free_env  # noqa: E402

from stridelab.envs import EnvConfig  # noqa: E402
from stridelab.models import UserError  # noqa: E402
from stridelab.rl.export import load_exported_policy  # noqa: E402
from stridelab.studies.training import env_config, evaluate  # noqa: E402


def evaluate_exported(name: str, path: Path, episodes: int) -> dict:
    spec = RUNS[name]
    if spec["command"] is None:
        raise UserError(f"{name} is a goal task; this script evaluates velocity-command runs")
    try:
        policy = load_exported_policy(path)
    except ValueError as exc:
        raise UserError(f"{exc}; give a policy written by `stridelab export`") from None
    meta = policy.layout.get("metadata", {})
    if meta.get("robot") != spec["robot"]:
        raise UserError(f"{path} holds a {meta.get('robot')} policy, but {name} trains {spec['robot']}")
    base = env_config(spec["robot"], "direct", spec["env"]).to_dict()
    base["command"] = list(spec["command"])
    t0 = time.time()
    noisy = metrics(evaluate(EnvConfig.from_dict(base), policy, episodes=episodes))
    quiet = metrics(evaluate(EnvConfig.from_dict(noise_free_env(base)), policy, episodes=episodes))
    return {"policy": str(path.relative_to(REPO) if path.is_absolute() and REPO in path.parents else path),
            "command": list(spec["command"]), **noisy, "noise_free": quiet,
            "eval_wall_s": round(time.time() - t0, 1), "commit": _commit(),
            "date": time.strftime("%Y-%m-%dT%H:%M:%S%z")}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("policies", nargs="+", metavar="NAME=PATH", help="a pure_rl run name and its exported policy")
    ap.add_argument("--episodes", type=int, default=10)
    ap.add_argument("--out", default=str(REPO / "benchmarks/results/pure_rl.json"))
    args = ap.parse_args()
    try:
        if args.episodes < 1:
            raise UserError(f"--episodes {args.episodes}: give 1 or more")
        pairs = []
        for item in args.policies:
            name, sep, path = item.partition("=")
            if not sep or name not in RUNS:
                raise UserError(f"'{item}': give NAME=PATH with NAME one of {', '.join(RUNS)}")
            if not Path(path).is_file():
                raise UserError(f"'{path}' not found; export a policy with `stridelab export`")
            pairs.append((name, Path(path)))
        out = Path(args.out)
        result = json.loads(out.read_text()) if out.exists() else {}
        for name, path in pairs:
            entry = evaluate_exported(name, path, args.episodes)
            print(name, json.dumps(entry), flush=True)
            result.setdefault(name, {})["exported_eval"] = entry
            out.write_text(json.dumps(result, indent=1) + "\n")
    except UserError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
