"""The T1 on the official Booster SDK's wire: `stridelab deploy --transport booster` (the SDK's own
publisher, subscriber and mode calls) against `stridelab bridge --transport booster`, two processes
on loopback, against `stridelab walk` with the same controller for the same simulated time; and,
on the same machine at the same time, the same pair over the dds transport (stridelab's own wire),
so that what the transport costs is told apart from what the machine's load costs.

    python benchmarks/sdk_booster.py [--config t1_retracted] [--seconds 20] [--no-dds]

Targets (the booster row): no safety trip and no fall over `--seconds` of custom mode; distance
(bridge ground truth) within 15% of `walk`'s; command_rate_hz >= 490. Writes
benchmarks/results/sdk_booster.json with the machine it ran on and the load average around each run.
"""
from __future__ import annotations

import argparse
import json
import random
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from machine import machine_info  # noqa: E402
from sdk_acceptance import (KEYS, bridge_and_deploy, custom_seconds, dds, load, pick, verdict,  # noqa: E402
                            walk)

from stridelab.models import UserError  # noqa: E402
from stridelab.sdk.deploy import load_deploy_config  # noqa: E402


def booster(config: str, seconds: float, work: Path, tag: str) -> dict:
    cfg = load_deploy_config(config)
    domain = random.randint(60, 200)
    truth, dep = work / f"{tag}_bridge.json", work / f"{tag}_deploy.json"
    for f in (truth, dep):
        f.unlink(missing_ok=True)
    bridge_cmd = ["stridelab", "bridge", "--robot", cfg.robot_name] + (["--variant", cfg.variant] if cfg.variant else []) + [
        "--transport", "booster", "--domain", str(domain),
        "--seconds", str(seconds + cfg.prepare_duration_s + 30), "--json", str(truth)]
    deploy_cmd = ["stridelab", "deploy", "--config", config, "--transport", "booster", "--domain", str(domain),
                  "--seconds", str(seconds + cfg.prepare_duration_s), "--json", str(dep)]
    l0 = load()
    print("$", " ".join(bridge_cmd), "&", flush=True)
    p, bridge = bridge_and_deploy(bridge_cmd, deploy_cmd, settle_s=1.0)
    l1 = load()
    if not dep.exists() or not truth.exists():
        raise RuntimeError(f"booster run failed: deploy rc {p.returncode} {p.stderr[-800:]}; "
                           f"bridge {bridge.stderr.read()[-800:]}")
    d, t = json.loads(dep.read_text()), json.loads(truth.read_text())
    return {"bridge_command": " ".join(bridge_cmd), "deploy_command": " ".join(deploy_cmd), "deploy_rc": p.returncode,
            "load_before": l0, "load_after": l1,
            "ground_truth": pick(t, KEYS + ("custom_window_s",)), "bridge_run": t.get("bridge_run"),
            "deploy_estimator": pick(d, KEYS + ("metrics_source",)), "safety_trips": d.get("safety_trips"),
            "command_rate_hz": d.get("command_rate_hz"), "low_states_received": d.get("low_states_received"),
            "ticks": d.get("ticks"), "wall_s": d.get("wall_s"), "clip_events": d.get("clip_events"),
            "robot_mode_calls": d.get("robot_mode_calls")}


def targets(row: dict, walk_row: dict) -> dict:
    v = verdict(walk_row, row)
    trips = row["safety_trips"] or []
    rate = row["command_rate_hz"] or 0.0
    return {**v, "no_safety_trip": not trips, "command_rate_hz": rate, "rate_ok": rate >= 490.0,
            "met": bool(not trips and v["no_fall"] and v["within_15pct"] and rate >= 490.0)}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--config", default="t1_retracted")
    ap.add_argument("--seconds", type=float, default=20.0, help="custom-mode seconds to walk")
    ap.add_argument("--no-dds", action="store_true", help="skip the dds-transport comparison run")
    ap.add_argument("--out", default=str(Path(__file__).resolve().parent / "results" / "sdk_booster.json"))
    args = ap.parse_args()
    if not args.seconds > 0:
        ap.error(f"--seconds {args.seconds}: give a positive number of custom-mode seconds")
    try:
        cfg = load_deploy_config(args.config)
    except UserError as exc:
        ap.error(str(exc))
    S = args.seconds
    result = {"benchmark": "sdk_booster", "machine": machine_info(), "config": args.config, "seconds": S}
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        result["booster"] = booster(args.config, S, work, "booster")
        if not args.no_dds:
            result["dds"] = dds(args.config, S, work, "dds")
        # `walk` runs as long as the deploy's controller did. On the booster wire the bridge's
        # custom window starts at the SDK's mode change, before the deploy's 2 s prepare ramp
        # (the robot stands through it), so the window's length would credit `walk` with 2 s of
        # walking the deploy never had; the dds bridge's window starts after the ramp.
        for kind in ("booster", "dds"):
            if kind in result:
                row = result[kind]
                seconds = row["deploy_estimator"].get("seconds") or custom_seconds(row, S)
                result[f"walk_{kind}"] = walk(cfg.robot_name, cfg.variant, cfg.gait, cfg.command.vx,
                                              round(seconds, 3), work / f"walk_{kind}.json")
                result[f"targets_{kind}"] = targets(row, result[f"walk_{kind}"])
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=2) + "\n")
    print(json.dumps({k: result[k] for k in result if k.startswith("targets")}, indent=2))
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
