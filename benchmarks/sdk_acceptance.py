"""SDK acceptance: 20 s through `stridelab bridge` + `stridelab deploy` over CycloneDDS as two
real processes, against the same controller run directly in `stridelab walk`.

    python benchmarks/sdk_acceptance.py [--seconds 20] [--out benchmarks/results/sdk_acceptance.json]
                                        [--figure docs/sdk_littledog_compare.png]
                                        [--t1-figure docs/sdk_t1_compare.png] [--work DIR] [--only littledog|t1]

Per robot:
- `walk`: `stridelab walk` (ground truth into the controller, no SDK), the reference JSON, run for
  as long as the bridge's Custom-mode window lasted in simulated time (S unless the bridge had to
  let simulated time slip on a busy CPU; `bridge_run.slipped_s` says);
- `dds`: `stridelab bridge --transport dds --json` (paced to the wall clock, standing in its home
  pose until the first LowCmd) and
  `stridelab deploy --transport dds --seconds (prepare + S) --log --json` as two processes on a
  random DDS domain (loopback). Distances are compared on the bridge's ground truth over the
  Custom-mode window (the honest measurement; the deploy JSON's own numbers are the estimator's
  and are recorded next to it);
- `sim`: `stridelab deploy --sim` (the same runner against an in-process bridge, lock-step on
  simulated time), whose log is the "direct" log for `stridelab compare-logs` (`stridelab walk`
  writes no joint log).
Targets: no fall; |distance_dds - distance_walk| <= 15% of distance_walk. `--t1-repeats N` (10)
then runs the DDS pair N more times per T1 config (rested and retracted) and counts the runs that
end without a safety trip or a fall (target: all of them).

LittleDog trots at 0.3 m/s (sdk/configs/littledog.yaml); the T1 (arms rested) walks at 0.3 m/s
(sdk/configs/t1_rested.yaml, gait walk). Each row's gait and speed come from its config; `walk`
runs the same gait and speed from the home keyframe at rest, the deploy run from the PD-held
prepare pose (the T1's controller first re-centres its CoM there, see control/reference.py).
The CPU is shared: the load average is recorded with every row, and `--nice -10` raises the two
processes' priority (recorded as `nice`) where the other load would starve a 500 Hz loop.
"""
from __future__ import annotations

import argparse
import json
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from machine import machine_info  # noqa: E402

from stridelab.sdk.deploy import load_deploy_config  # noqa: E402

PY = sys.executable
NICE: list[str] = []       # --nice N: prefix for the bridge and deploy processes
KEYS = ("seconds", "fell", "fall_reason", "distance_m", "mean_vx", "mean_vy", "mean_yaw_rate", "velocity_rmse",
        "vx_tracking_error", "min_stability_margin_m", "qp_failures")


def pick(d: dict, keys=KEYS) -> dict:
    return {k: d.get(k) for k in keys if k in d}


def load() -> list[float]:
    return [round(x, 2) for x in os.getloadavg()]


def run(cmd: list[str], timeout: float = 900) -> subprocess.CompletedProcess:
    print("$", " ".join(cmd), flush=True)
    return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)


def walk(robot: str, variant: str | None, gait: str, vx: float, seconds: float, out: Path) -> dict:
    cmd = [PY, "-m", "stridelab", "walk", "--robot", robot, "--gait", gait, "--vx", str(vx),
           "--seconds", str(seconds), "--json", str(out)]
    if variant:
        cmd[6:6] = ["--variant", variant]
    t0, l0 = time.monotonic(), load()
    p = run(cmd)
    if not out.exists():
        raise RuntimeError(f"walk failed: {p.stderr[-800:]}")
    return {"command": " ".join(cmd[2:]), "load_before": l0, "wall_s": round(time.monotonic() - t0, 1),
            **pick(json.loads(out.read_text()))}


def bridge_and_deploy(bridge_cmd: list[str], deploy_cmd: list[str], prefix=(), settle_s: float = 0.0):
    """Start the bridge, run deploy to its end (after `settle_s`), then stop the bridge, which
    writes its --json on SIGTERM: (deploy's CompletedProcess, the bridge's Popen)."""
    bridge = subprocess.Popen([*prefix, PY, "-m", *bridge_cmd], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                              text=True)
    try:
        time.sleep(settle_s)
        p = run([*prefix, PY, "-m", *deploy_cmd])
    finally:
        bridge.send_signal(signal.SIGTERM)
        try:
            bridge.wait(timeout=30)
        except subprocess.TimeoutExpired:
            bridge.kill()
    return p, bridge


def dds(config: str, seconds: float, work: Path, tag: str) -> dict:
    cfg = load_deploy_config(config)
    domain = random.randint(20, 200)
    truth, dep, log = work / f"{tag}_bridge.json", work / f"{tag}_deploy.json", work / f"{tag}_deploy.npz"
    for f in (truth, dep, log):
        f.unlink(missing_ok=True)
    bridge_cmd = ["stridelab", "bridge", "--robot", cfg.robot_name] + (["--variant", cfg.variant] if cfg.variant else []) + [
        "--transport", "dds", "--domain", str(domain),
        "--seconds", str(seconds + cfg.prepare_duration_s + 30), "--json", str(truth)]
    deploy_cmd = ["stridelab", "deploy", "--config", config, "--transport", "dds", "--domain", str(domain),
                  "--seconds", str(seconds + cfg.prepare_duration_s), "--log", str(log), "--json", str(dep)]
    l0 = load()
    print("$", " ".join(bridge_cmd), "&", flush=True)
    p, bridge = bridge_and_deploy(bridge_cmd, deploy_cmd, prefix=NICE)
    l1 = load()
    if not dep.exists() or not truth.exists():
        raise RuntimeError(f"dds run failed: deploy rc {p.returncode} {p.stderr[-800:]}; bridge {bridge.stderr.read()[-800:]}")
    d, t = json.loads(dep.read_text()), json.loads(truth.read_text())
    return {"bridge_command": " ".join(NICE + bridge_cmd), "nice": NICE[-1] if NICE else 0, "deploy_command": " ".join(deploy_cmd), "deploy_rc": p.returncode,
            "load_before": l0, "load_after": l1, "log": str(log),
            "ground_truth": pick(t, KEYS + ("scored_seconds",)), "bridge_run": t.get("bridge_run"),
            "deploy_estimator": pick(d, KEYS + ("metrics_source",)),
            "safety_trips": d.get("safety_trips"), "command_rate_hz": d.get("command_rate_hz"),
            "clip_events": d.get("clip_events"), "mpc_solve_ms_p99": d.get("mpc_solve_ms_p99"),
            "wbc_solve_ms_p99": d.get("wbc_solve_ms_p99")}


def sim(config: str, seconds: float, work: Path, tag: str) -> dict:
    cfg = load_deploy_config(config)
    out, log = work / f"{tag}_sim.json", work / f"{tag}_sim.npz"
    cmd = [PY, "-m", "stridelab", "deploy", "--config", config, "--sim", "--seconds",
           str(seconds + cfg.prepare_duration_s), "--log", str(log), "--json", str(out)]
    l0 = load()
    p = run(cmd)
    if not out.exists():
        raise RuntimeError(f"sim run failed: {p.stderr[-800:]}")
    d = json.loads(out.read_text())
    return {"command": " ".join(cmd[2:]), "load_before": l0, "log": str(log),
            "ground_truth": pick(d["ground_truth"]), "deploy_estimator": pick(d), "safety_trips": d["safety_trips"]}


def custom_seconds(dds_row: dict, fallback: float) -> float:
    s = dds_row["ground_truth"].get("seconds") or 0.0
    return round(s, 3) if s > 1.0 else fallback


def verdict(walk_row: dict, dds_row: dict) -> dict:
    dw, dd = walk_row["distance_m"], dds_row["ground_truth"]["distance_m"]
    rel = abs(dd - dw) / dw if dw > 1e-3 else None
    return {"distance_walk_m": dw, "distance_dds_m": dd, "relative_gap": rel,
            "custom_seconds_dds": dds_row["ground_truth"].get("seconds"), "walk_seconds": walk_row.get("seconds"),
            # the bridge's truth covers custom mode only; the deploy's IMU check covers its whole run
            # (a safety trip to damping that ends in a fall is a fall)
            "no_fall": not dds_row["ground_truth"]["fell"] and not walk_row["fell"]
                       and not dds_row.get("deploy_estimator", {}).get("fell", False),
            "within_15pct": (rel is not None and rel <= 0.15),
            "no_safety_trips": not dds_row["safety_trips"]}


def robot_row(config: str, S: float, work: Path, tag: str, fig: Path, root: Path) -> dict:
    """dds, walk (the config's gait and speed, for the DDS run's custom-mode time), sim, the
    verdict and compare-logs of the DDS log against the sim log (figure `fig`)."""
    cfg = load_deploy_config(config)
    row = {"machine": machine_info(), "dds": dds(config, S, work, tag)}
    # the same duration of controller time as the bridge's Custom-mode window (simulated time:
    # on a busy CPU the bridge lets simulated time slip rather than burst, see bridge.run)
    row["walk"] = walk(cfg.robot_name, cfg.variant, cfg.gait, cfg.command.vx, custom_seconds(row["dds"], S),
                       work / f"{tag}_walk.json")
    row["sim"] = sim(config, S, work, tag)
    row["verdict"] = verdict(row["walk"], row["dds"])
    # the lock-step deploy path (deploy --sim: S s of custom mode) against `walk` for S s
    walk_s = row["walk"] if abs((row["walk"].get("seconds") or 0) - S) < 1e-6 else \
        walk(cfg.robot_name, cfg.variant, cfg.gait, cfg.command.vx, S, work / f"{tag}_walk_full.json")
    row["verdict_sim"] = {**verdict(walk_s, row["sim"]), "walk_command": walk_s["command"]}
    cmp = run([PY, "-m", "stridelab", "compare-logs", row["dds"]["log"], row["sim"]["log"], "--out", str(fig),
               "--labels", "bridge + deploy over DDS (real time),deploy --sim (lock-step)"])
    print(cmp.stdout)
    if cmp.returncode == 0:
        row["compare_logs"] = {k: v for k, v in json.loads(fig.with_suffix(".json").read_text()).items()
                               if k in ("window_s", "period_s", "overall", "cycle")}
        for part in ("overall", "cycle"):
            if part in row["compare_logs"]:
                row["compare_logs"][part].pop("per_joint", None)
        row["compare_logs"]["figure"] = str(fig.relative_to(root)) if fig.is_relative_to(root) else str(fig)
    return row


def repeats(configs: tuple[str, ...], S: float, n: int, work: Path) -> dict:
    """`n` DDS runs of each T1 config (bridge + deploy, real time), each on a fresh random domain:
    how many end without a safety trip and without a fall. One run says little about a walk whose
    real-time delays decide when it fails; ten say how often it does."""
    out = {"runs_per_config": n, "seconds": S}
    for config in configs:
        runs = []
        for k in range(n):
            row = dds(config, S, work, f"repeat_{config}_{k}")
            runs.append({"safety_trips": [t["reason"] for t in row["safety_trips"] or []],
                         "fell": row["ground_truth"]["fell"] or bool(row["deploy_estimator"].get("fell")),
                         "custom_seconds": row["ground_truth"].get("seconds"),
                         "distance_m": row["ground_truth"].get("distance_m"),
                         "command_rate_hz": row["command_rate_hz"], "load_before": row["load_before"]})
            print(f"  {config} run {k + 1}/{n}: trips {runs[-1]['safety_trips']} fell {runs[-1]['fell']} "
                  f"{runs[-1]['distance_m']:.2f} m, {runs[-1]['command_rate_hz']:.0f} Hz", flush=True)
        out[config] = {"clean": sum(not r["safety_trips"] and not r["fell"] for r in runs), "of": n, "runs": runs}
    return out


def main() -> int:
    here = Path(__file__).resolve().parent
    p = argparse.ArgumentParser()
    p.add_argument("--seconds", type=float, default=20.0)
    p.add_argument("--out", default=str(here / "results" / "sdk_acceptance.json"))
    p.add_argument("--figure", default=str(here.parent / "docs" / "sdk_littledog_compare.png"))
    p.add_argument("--t1-figure", default=str(here.parent / "docs" / "sdk_t1_compare.png"))
    p.add_argument("--work", default="/tmp/stridelab_sdk_acceptance")
    p.add_argument("--only", choices=("littledog", "t1"), default=None)
    p.add_argument("--t1-repeats", type=int, default=10,
                   help="DDS runs of each T1 config (rested, retracted) counted for trips and falls; 0: none")
    p.add_argument("--nice", type=int, default=0,
                   help="run bridge and deploy at this niceness (negative: raised priority, as a robot's control "
                        "processes run; needs root) when the machine is shared")
    args = p.parse_args()
    if not args.seconds > 0:
        p.error(f"--seconds {args.seconds}: give a positive number of custom-mode seconds")
    if args.t1_repeats < 0:
        p.error(f"--t1-repeats {args.t1_repeats}: give 0 (none) or more")
    if args.nice:
        NICE[:] = ["nice", "-n", str(args.nice)]
    work = Path(args.work)
    work.mkdir(parents=True, exist_ok=True)
    S = args.seconds
    out = Path(args.out)
    result = json.loads(out.read_text()) if out.exists() and args.only else {}
    for row in result.get("robots", {}).values():   # rows kept from an earlier run keep its machine and date
        row.setdefault("machine", result.get("machine"))
    result.update({"benchmark": "sdk_acceptance", "machine": machine_info(), "seconds": S})
    rows = result.setdefault("robots", {})

    if args.only in (None, "littledog"):
        rows["littledog_trot"] = robot_row("littledog", S, work, "littledog", Path(args.figure), here.parent)
    if args.only in (None, "t1"):
        # the T1 rows of the runs before the T1 walked through the deploy path (PD stand; the
        # reference controller falling after the prepare pose) are replaced by the walk row
        rows.pop("t1_rested_stand", None)
        rows.pop("t1_rested_reference_stand_4s", None)
        rows["t1_rested_walk"] = robot_row("t1_rested", S, work, "t1", Path(args.t1_figure), here.parent)
        if args.t1_repeats > 0:
            result["t1_repeats"] = repeats(("t1_rested", "t1_retracted"), S, args.t1_repeats, work)

    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=2) + "\n")
    for name, row in rows.items():
        print(name, json.dumps(row.get("verdict", {k: row.get(k) for k in ("ground_truth", "safety_trips")})))
    for config, row in result.get("t1_repeats", {}).items():
        if isinstance(row, dict):
            print(f"{config}: {row['clean']} of {row['of']} DDS runs without a safety trip or a fall")
    return 0


if __name__ == "__main__":
    sys.exit(main())
