"""`stridelab study`: controllers x scenarios x seeds, run as independent cached cells.

    stridelab study run STUDY.toml --out DIR [--workers N] [--ray [ADDRESS]] [--resume]
    stridelab study report DIR [--open]

A study file (TOML) names the controllers, the scenarios (each with its robot) and the seeds; every
(scenario, controller, seed) is one cell (studies/cells.py). Cells are independent: they run in a
local process pool (default, one worker per CPU) or as Ray tasks (`--ray`, on `ray.init()` here or
on a cluster address), and each finished cell is written to DIR/cells/KEY.json at once, KEY a hash
of its definition, so a killed study continued with `--resume` runs only the cells not written yet.
A cell that crashes is recorded with its error and the study goes on.

When every cell is done, DIR holds:
    study.json     the study as run (definitions, policy file hashes, machine, commit)
    results.csv    one row per cell: study, robot, controller, scenario, seed, error, then the metrics
    summary.json   per (scenario, controller) and metric: mean, 95% bootstrap CI over seeds, n; and the
                   paired differences of every controller to the first one on the same seeds
    report.html    written by `stridelab study report DIR` (studies/report.py)

The file format, each scenario kind and the keys: docs/study.md.
"""
from __future__ import annotations

import argparse
import csv
import hashlib
import json
import math
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from stridelab.models import UserError, read_toml

from .cells import cell_key, run_cell

CONTROLLER_KINDS = ("reference", "reference_integral", "policy", "residual")
COMMON_SCENARIO_KEYS = {"name", "kind", "robot", "variant", "command", "gait", "seconds"}
# each scenario kind's own keys: name -> (default, check) where check(value) -> problem or None
_POSITIVE = ("a positive number", lambda v: _is_number(v) and v > 0)
_NONNEG = ("a number >= 0", lambda v: _is_number(v) and v >= 0)
SCENARIO_KINDS = {
    "tracking": {},
    "command_script": {"commands": (None, ("a `walk --commands` TOML file", lambda v: isinstance(v, str)))},
    "push_sweep": {"direction": ([0.0, 1.0], ("two numbers, not both 0",
                                              lambda v: _numbers(v, 2) and math.hypot(*v) > 0)),
                   "max_speed": (1.5, _POSITIVE),
                   "phases": (4, ("a whole number from 1 to 12", lambda v: isinstance(v, int) and 1 <= v <= 12)),
                   "iterations": (5, ("a whole number from 1 to 10", lambda v: isinstance(v, int) and 1 <= v <= 10)),
                   "push_at": (3.0, ("a time >= 2 s (after the start's settling)", lambda v: _is_number(v) and v >= 2))},
    "payload": {"mass_factor": (1.5, _POSITIVE),
                "com_offset": ([0.0, 0.0, 0.0], ("three numbers (m)", lambda v: _numbers(v, 3)))},
    "friction": {"friction": (0.4, _POSITIVE)},
    "motor_strength": {"factor": (0.8, _POSITIVE)},
    "latency": {"delay_s": (0.01, ("a delay from 0 to 0.1 s", lambda v: _is_number(v) and 0 <= v <= 0.1))},
    "sensor_noise": {"joint_pos_std": (0.01, _NONNEG), "joint_vel_std": (0.2, _NONNEG),
                     "gyro_std": (0.05, _NONNEG), "base_vel_std": (0.05, _NONNEG)},
    "estimator": {"estimator": ("kf", ("kf or mocap (control/in_loop.py)", lambda v: v in ("kf", "mocap")))},
    "terrain": {"terrain": ("rough", ("a --terrain string (flat, rough[:A[,SCALE[,SEED]]], steps[:H,L], "
                                      "slope[:ANGLE], board[:SEED])", lambda v: isinstance(v, str))),
                "estimator": ("truth", ("truth, kf or mocap (control/in_loop.py)",
                                        lambda v: v in ("truth", "kf", "mocap")))},
}
# the keys the report leads with, and which way is better
HEADLINE = {"fell": "lower", "velocity_rmse": "lower", "vx_rmse": "lower", "vy_rmse": "lower",
            "yaw_rate_rmse": "lower", "vx_tracking_error": "lower", "largest_push_mps": "higher",
            "cost_of_transport": "lower", "torque_rms_nm": "lower", "foot_slip_mps": "lower",
            "compute_ms_per_tick": "lower", "distance_m": "higher"}
TIMING_KEYS = {"real_time_factor", "compute_ms_per_tick", "mpc_solve_ms_median", "mpc_solve_ms_p99",
               "wbc_solve_ms_median", "wbc_solve_ms_p99"}
NOT_METRICS = {"robot", "variant", "fall_reason", "stopped"}     # run keys that describe, not measure
BOOTSTRAP_RESAMPLES = 10_000
PROGRESS_EVERY_S = 5.0


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _numbers(v, n: int) -> bool:
    return isinstance(v, list) and len(v) == n and all(_is_number(x) for x in v)


# --- the study file ----------------------------------------------------------------------------
def _unknown(table: dict, allowed: set, where: str) -> None:
    extra = sorted(set(table) - allowed)
    if extra:
        raise UserError(f"{where}: unknown key(s) {', '.join(extra)}; allowed: {', '.join(sorted(allowed))}")


def _unique_name(entry: dict, where: str, seen: set, what: str) -> str:
    name = entry.get("name")
    if not isinstance(name, str) or not name.strip():
        raise UserError(f"{where}: needs a name (the {what}'s label in the report)")
    if name in seen:
        raise UserError(f"{where}: the name '{name}' is used twice; {what} names must differ")
    seen.add(name)
    return name


def load_study(path: str | Path) -> dict:
    """Read and check a study file; every mistake is one UserError naming the entry and the fix.
    Returns the study with defaults filled in and paths made absolute."""
    from stridelab.envs.terrain import Terrain
    from stridelab.models import list_robots, load_robot
    from stridelab.mpc import make_gait
    from stridelab.studies import check_command, load_commands
    from stridelab.models import Command

    path = Path(path)
    raw = read_toml(path, "study file")
    _unknown(raw, {"study", "controllers", "scenarios"}, str(path))
    head = raw.get("study")
    if not isinstance(head, dict):
        raise UserError(f"{path}: needs a [study] table with name, seeds and seconds")
    _unknown(head, {"name", "seeds", "seconds", "description"}, "[study]")
    name = head.get("name")
    if not isinstance(name, str) or not name.strip():
        raise UserError("[study] name must be a non-empty string")
    seeds = head.get("seeds", [0, 1, 2])
    if not (isinstance(seeds, list) and seeds and all(isinstance(s, int) and not isinstance(s, bool) and s >= 0
                                                      for s in seeds)) or len(set(seeds)) != len(seeds):
        raise UserError(f"[study] seeds must be a list of distinct whole numbers >= 0, got {seeds!r}")
    seconds = head.get("seconds", 10.0)
    if not (_is_number(seconds) and 3.0 <= seconds <= 600.0):
        raise UserError(f"[study] seconds must be a number from 3 to 600 (the first 2 s settle), got {seconds!r}")

    controllers = raw.get("controllers")
    if not (isinstance(controllers, list) and controllers):
        raise UserError(f"{path}: needs at least one [[controllers]] entry (name, kind)")
    seen = set()
    out_ctrl = []
    for i, c in enumerate(controllers):
        where = f"[[controllers]] #{i + 1}"
        _unknown(c, {"name", "kind", "checkpoint", "gait", "robots", "mpc"}, where)
        cname = _unique_name(c, where, seen, "controller")
        kind = c.get("kind")
        if kind not in CONTROLLER_KINDS:
            raise UserError(f"controller '{cname}': kind must be one of {', '.join(CONTROLLER_KINDS)}, got {kind!r}")
        only = c.get("robots")
        if only is not None and not (isinstance(only, list) and only and all(isinstance(r, str) for r in only)):
            raise UserError(f"controller '{cname}': robots must be a list of robot names, got {only!r}")
        entry = {"name": cname, "kind": kind, "gait": c.get("gait"), "checkpoint": None, "robots": only}
        if c.get("mpc") is not None:       # the reference stack's MPC (control/factory.py)
            from stridelab.mpc import MPC_KINDS
            if kind not in ("reference", "reference_integral") or c["mpc"] not in MPC_KINDS:
                raise UserError(f"controller '{cname}': mpc must be one of {', '.join(MPC_KINDS)}, on a reference "
                                f"controller; got {c['mpc']!r} on {kind}")
            entry["mpc"] = c["mpc"]
        if kind in ("policy", "residual"):
            ck = c.get("checkpoint")
            if not isinstance(ck, str):
                raise UserError(f"controller '{cname}': kind {kind} needs checkpoint = \"PATH\" (a `stridelab train` "
                                f"folder or checkpoint.pt, or a `stridelab export` .pt2)")
            ckp = (path.parent / ck).resolve() if not Path(ck).is_absolute() else Path(ck)
            if not ckp.exists():
                raise UserError(f"controller '{cname}': checkpoint '{ck}' not found (relative paths start at the "
                                f"study file's folder)")
            entry["checkpoint"] = str(ckp)
        elif c.get("checkpoint") is not None:
            raise UserError(f"controller '{cname}': kind {kind} takes no checkpoint")
        out_ctrl.append(entry)

    scenarios = raw.get("scenarios")
    if not (isinstance(scenarios, list) and scenarios):
        raise UserError(f"{path}: needs at least one [[scenarios]] entry (name, kind, robot)")
    robots = {name for name, _ in list_robots()}
    seen = set()
    out_sc = []
    for i, s in enumerate(scenarios):
        where = f"[[scenarios]] #{i + 1}"
        sname = _unique_name(s, where, seen, "scenario")
        kind = s.get("kind")
        if kind not in SCENARIO_KINDS:
            raise UserError(f"scenario '{sname}': kind must be one of {', '.join(SCENARIO_KINDS)}, got {kind!r}")
        own = SCENARIO_KINDS[kind]
        _unknown(s, COMMON_SCENARIO_KEYS | set(own), f"scenario '{sname}' ({kind})")
        robot_name = s.get("robot")
        if robot_name not in robots:
            raise UserError(f"scenario '{sname}': robot must be one of {', '.join(sorted(robots))}, got {robot_name!r}")
        try:
            robot = load_robot(robot_name, s.get("variant"))
        except UserError as exc:
            raise UserError(f"scenario '{sname}': {exc}") from None
        command = s.get("command", [0.0, 0.0, 0.0])
        if not _numbers(command, 3):
            raise UserError(f"scenario '{sname}': command must be [vx, vy, yaw_rate] (three numbers), got {command!r}")
        gait = s.get("gait") or ("trot" if robot.spec.kind == "quadruped" else "walk")
        try:
            make_gait(gait, robot.spec)
            check_command(Command(vx=command[0], vy=command[1], yaw_rate=command[2], gait=gait), robot.spec,
                          f"scenario '{sname}' command")
        except UserError as exc:
            raise UserError(f"scenario '{sname}': {exc}") from None
        sc_seconds = s.get("seconds", seconds)
        if not (_is_number(sc_seconds) and 3.0 <= sc_seconds <= 600.0):
            raise UserError(f"scenario '{sname}': seconds must be a number from 3 to 600, got {sc_seconds!r}")
        entry = {"name": sname, "kind": kind, "robot": robot_name, "variant": robot.spec.variant,
                 "command": [float(x) for x in command], "gait": gait, "seconds": float(sc_seconds)}
        for key, (default, (what, ok)) in own.items():
            value = s.get(key, default)
            if value is None or not ok(value):
                raise UserError(f"scenario '{sname}': {key} must be {what}, got {value!r}")
            entry[key] = value
        if kind == "command_script":
            cp = (path.parent / entry["commands"]).resolve()
            load_commands(str(cp), robot.spec, Command(gait=gait))     # its own UserErrors name the problem
            entry["commands"] = str(cp)
        if kind == "terrain":
            try:
                Terrain.parse(entry["terrain"])
            except (UserError, ValueError) as exc:
                raise UserError(f"scenario '{sname}': {exc}") from None
        if kind == "push_sweep" and entry["push_at"] + 2.5 > 600:
            raise UserError(f"scenario '{sname}': push_at must leave 2.5 s to recover")
        out_sc.append(entry)
    used = {sc["robot"] for sc in out_sc}
    for c in out_ctrl:
        if c["robots"] is not None and not set(c["robots"]) & used:
            raise UserError(f"controller '{c['name']}': robots {c['robots']} match no scenario's robot "
                            f"({', '.join(sorted(used))})")
    return {"name": name.strip(), "description": head.get("description", ""), "seeds": list(seeds),
            "seconds": float(seconds), "controllers": out_ctrl, "scenarios": out_sc, "file": str(path.resolve())}


# --- policies: exported once, checked against every robot they meet --------------------------
def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()[:16]


def prepare_policies(study: dict, out: Path) -> None:
    """Give every policy/residual controller an exported policy file (checkpoints are exported into
    DIR/policies/ once) and check it can run each scenario's robot: a mismatch is a UserError
    before any cell runs."""
    from stridelab.control.policy import PolicyController, ResidualController, load_policy_controller
    from stridelab.models import load_robot
    from stridelab.rl.export import export, is_pt2

    for c in study["controllers"]:
        if c["kind"] not in ("policy", "residual"):
            c["policy"] = None
            continue
        src = Path(c["checkpoint"])
        if src.is_file() and (is_pt2(src) or src.suffix == ".pt" and src.name != "checkpoint.pt"):
            policy = src
        else:
            from stridelab.studies.training import checkpoint_file
            ck = checkpoint_file(src)
            policy = out / "policies" / f"{c['name'].replace('/', '_').replace(' ', '_')}-{_sha256(ck)}.pt2"
            if not policy.exists():
                policy.parent.mkdir(parents=True, exist_ok=True)
                print(f"study: exporting {ck} for controller '{c['name']}'", file=sys.stderr, flush=True)
                export(ck, policy)
        c["policy"], c["policy_sha256"] = str(policy), _sha256(policy)
        for sc in study["scenarios"]:
            if not runs_on(c, sc):
                continue
            try:
                controller = load_policy_controller(policy, load_robot(sc["robot"], sc["variant"]))
            except UserError as exc:
                raise UserError(f"controller '{c['name']}' cannot run scenario '{sc['name']}': {exc}") from None
            want = ResidualController if c["kind"] == "residual" else PolicyController
            if not isinstance(controller, want):
                other = "residual" if c["kind"] == "policy" else "policy"
                raise UserError(f"controller '{c['name']}': its checkpoint holds a {other} policy; set kind = \"{other}\"")


def runs_on(controller: dict, scenario: dict) -> bool:
    """A controller with `robots` runs only the scenarios of those robots (a policy is trained for one)."""
    return controller.get("robots") is None or scenario["robot"] in controller["robots"]


def plan_cells(study: dict) -> list[dict]:
    cells = []
    for sc in study["scenarios"]:
        for c in study["controllers"]:
            if not runs_on(c, sc):
                continue
            scenario = dict(sc)
            if c.get("gait"):
                scenario["gait"] = c["gait"]
            ctrl = {k: c.get(k) for k in ("name", "kind", "policy", "policy_sha256")}
            if c.get("mpc"):
                ctrl["mpc"] = c["mpc"]
            for seed in study["seeds"]:
                cells.append({"study": study["name"], "robot": sc["robot"], "variant": sc["variant"], "seed": seed,
                              "seconds": sc["seconds"], "controller": ctrl, "scenario": scenario})
    return cells


# --- running ------------------------------------------------------------------------------------
def _write_atomic(path: Path, payload: dict) -> None:
    tmp = path.with_suffix(path.suffix + f".tmp{os.getpid()}")
    tmp.write_text(json.dumps(payload, indent=1, default=str) + "\n")
    os.replace(tmp, path)


class _Progress:
    def __init__(self, total: int, name: str):
        self.total, self.name = total, name
        self.done = self.failed = 0
        self.t0 = self.last = time.monotonic()
        self.bar = None
        if sys.stderr.isatty():
            from tqdm import tqdm
            self.bar = tqdm(total=total, desc=f"study {name}", unit="cell", file=sys.stderr)

    def update(self, failed: bool) -> None:
        self.done += 1
        self.failed += failed
        if self.bar is not None:
            self.bar.update(1)
            self.bar.set_postfix_str(f"{self.failed} failed")
            return
        now = time.monotonic()
        if now - self.last >= PROGRESS_EVERY_S or self.done == self.total:
            self.last = now
            rate = self.done / (now - self.t0)
            eta = (self.total - self.done) / rate if rate > 0 else float("inf")
            print(f"study {self.name}: {self.done}/{self.total} cells, {self.failed} failed, "
                  f"ETA {'-' if eta == float('inf') else f'{eta:.0f} s'}", file=sys.stderr, flush=True)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def _worker_init() -> None:
    # one cell per CPU: the numerical libraries must not start threads of their own on top
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ[var] = "1"
    try:
        import torch
        torch.set_num_threads(1)
    except ImportError:
        pass


def run_local(cells: list[dict], workers: int, on_result) -> None:
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor, as_completed

    if workers == 1:
        for cell in cells:
            on_result(cell, run_cell(cell))
        return
    with ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn"),
                             initializer=_worker_init) as pool:
        futures = {pool.submit(run_cell, cell): cell for cell in cells}
        for f in as_completed(futures):
            cell = futures[f]
            try:
                result = f.result()
            except Exception as exc:      # the worker itself died (killed, out of memory)
                result = {"key": cell_key(cell), "error": f"worker failed: {exc.__class__.__name__}: {exc}"}
            on_result(cell, result)


def run_ray(cells: list[dict], address: str | None, on_result) -> None:
    try:
        import ray
    except ImportError:
        raise UserError("--ray needs the ray package: pip install -e \".[distributed]\"") from None
    if not ray.is_initialized():
        ray.init(address=address or None, include_dashboard=False, log_to_driver=False,
                 runtime_env={"env_vars": {"OMP_NUM_THREADS": "1"}})
    remote = ray.remote(num_cpus=1, max_retries=0)(run_cell)
    pending = {remote.remote(cell): cell for cell in cells}
    while pending:
        ready, _ = ray.wait(list(pending), num_returns=1)
        for ref in ready:
            cell = pending.pop(ref)
            try:
                result = ray.get(ref)
            except Exception as exc:
                result = {"key": cell_key(cell), "error": f"ray task failed: {exc.__class__.__name__}: {exc}"}
            on_result(cell, result)


def _commit() -> str | None:
    try:
        root = Path(__file__).resolve().parents[1]
        out = subprocess.run(["git", "-C", str(root), "rev-parse", "--short", "HEAD"], capture_output=True,
                             text=True, timeout=5)
        return out.stdout.strip() or None
    except (OSError, subprocess.SubprocessError):
        return None


def machine() -> dict:
    cpu = platform.processor() or "unknown"
    try:
        cpu = next(line.split(":", 1)[1].strip() for line in open("/proc/cpuinfo") if line.startswith("model name"))
    except (OSError, StopIteration):
        pass
    return {"cpu": cpu, "cores": os.cpu_count(), "python": platform.python_version(), "platform": platform.platform(),
            "commit": _commit(), "date": time.strftime("%Y-%m-%d %H:%M:%S %Z")}


def run_study(study_path: str, out: str, workers: int | None = None, ray_address: str | None = None,
              resume: bool = False) -> dict:
    """Run every cell of a study not yet in OUT/cells; write results.csv and summary.json.
    ray_address None: a local process pool; "": Ray started on this machine; else a cluster address."""
    study = load_study(study_path)
    out_dir = Path(out)
    cells_dir = out_dir / "cells"
    done_before = list(cells_dir.glob("*.json")) if cells_dir.is_dir() else []
    if done_before and not resume:
        raise UserError(f"'{out}' already holds {len(done_before)} cell(s) of a study; add --resume to continue it, "
                        f"or give a new --out")
    if workers is not None and workers < 1:
        raise UserError("--workers must be at least 1")
    cells_dir.mkdir(parents=True, exist_ok=True)
    prepare_policies(study, out_dir)
    cells = plan_cells(study)
    keys = [cell_key(c) for c in cells]
    if len(set(keys)) != len(keys):
        raise UserError("two cells of this study are the same; give the controllers or scenarios different settings")
    cached = {p.stem for p in cells_dir.glob("*.json")}
    todo = [c for c, k in zip(cells, keys) if k not in cached]
    t0 = time.monotonic()
    info = {"study": study, "machine": machine(), "cells": len(cells)}
    _write_atomic(out_dir / "study.json", info)
    where = (f"Ray at {ray_address}" if ray_address else "Ray on this machine") if ray_address is not None \
        else f"{min(workers or os.cpu_count() or 1, max(1, len(todo)))} local worker(s)"
    print(f"study {study['name']}: {len(cells)} cells, {len(cells) - len(todo)} already done, {len(todo)} to run "
          f"on {where}", file=sys.stderr, flush=True)
    progress = _Progress(len(todo), study["name"])

    def on_result(cell: dict, result: dict) -> None:
        _write_atomic(cells_dir / f"{result['key']}.json", {"cell": cell, **result})
        progress.update("error" in result)

    try:
        if todo:
            if ray_address is not None:
                run_ray(todo, ray_address or None, on_result)
            else:
                run_local(todo, min(workers or os.cpu_count() or 1, len(todo)), on_result)
    finally:
        progress.close()
    wall = time.monotonic() - t0
    rows = collect(out_dir, keys)
    summary = summarise(study, rows)
    summary["wall_s_this_run"] = round(wall, 1)
    summary["cell_wall_s_total"] = round(sum(r.get("_wall_s") or 0.0 for r in rows), 1)
    summary["machine"] = info["machine"]
    _write_atomic(out_dir / "summary.json", summary)
    failed = [r for r in rows if r.get("error")]
    print(f"study {study['name']}: {len(rows) - len(failed)} of {len(rows)} cells ok in {wall:.0f} s; "
          f"{out_dir / 'results.csv'}, {out_dir / 'summary.json'}; `stridelab study report {out}` writes the report",
          file=sys.stderr, flush=True)
    return summary


def collect(out_dir: Path, keys: list[str]) -> list[dict]:
    """One row per cell of the study (in plan order), written to results.csv."""
    rows, metric_names = [], []
    for key in keys:
        p = out_dir / "cells" / f"{key}.json"
        if not p.exists():
            continue
        rec = json.loads(p.read_text())
        cell = rec["cell"]
        row = {"study": cell["study"], "robot": cell["robot"] + (f" ({cell['variant']})" if cell.get("variant") else ""),
               "controller": cell["controller"]["name"], "scenario": cell["scenario"]["name"], "seed": cell["seed"],
               "error": rec.get("error", "")}
        for k, v in (rec.get("metrics") or {}).items():
            if k in NOT_METRICS:
                continue
            if isinstance(v, bool):
                v = int(v)
            if isinstance(v, (int, float)) or v is None:
                row[k] = v
                if k not in metric_names:
                    metric_names.append(k)
        row["_wall_s"] = rec.get("wall_s")
        row["_trace"] = rec.get("trace")
        rows.append(row)
    head = ["study", "robot", "controller", "scenario", "seed", "error"] + metric_names
    with open(out_dir / "results.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=head, extrasaction="ignore")
        w.writeheader()
        for r in rows:
            w.writerow({k: ("" if r.get(k) is None else r.get(k)) for k in head})
    return rows


# --- statistics ---------------------------------------------------------------------------------
def bootstrap_ci(values, resamples: int = BOOTSTRAP_RESAMPLES, level: float = 0.95, seed: int = 0):
    """Mean and percentile bootstrap CI of the mean; (mean, lo, hi). One value: its CI is itself."""
    x = np.asarray([v for v in values if v is not None and np.isfinite(v)], dtype=float)
    if x.size == 0:
        return None, None, None
    if x.size == 1:
        return float(x[0]), float(x[0]), float(x[0])
    rng = np.random.default_rng(seed)
    means = x[rng.integers(0, x.size, (resamples, x.size))].mean(axis=1)
    a = (1.0 - level) / 2.0
    return float(x.mean()), float(np.quantile(means, a)), float(np.quantile(means, 1.0 - a))


def summarise(study: dict, rows: list[dict]) -> dict:
    metrics = sorted({k for r in rows for k, v in r.items() if not k.startswith("_") and isinstance(v, (int, float))
                      and k not in ("seed",)})
    controllers = [c["name"] for c in study["controllers"]]
    cells, paired = {}, {}
    for sc in study["scenarios"]:
        per_ctrl = {}
        for name in controllers:
            mine = [r for r in rows if r["scenario"] == sc["name"] and r["controller"] == name and not r["error"]]
            stats = {}
            for m in metrics:
                mean, lo, hi = bootstrap_ci([r.get(m) for r in mine])
                if mean is not None:
                    stats[m] = {"mean": mean, "ci95": [lo, hi], "n": sum(r.get(m) is not None for r in mine)}
            per_ctrl[name] = {"cells_ok": len(mine), "metrics": stats,
                              "failed": sum(1 for r in rows if r["scenario"] == sc["name"] and r["controller"] == name
                                            and r["error"])}
        cells[sc["name"]] = per_ctrl
        base = controllers[0]
        diffs = {}
        for name in controllers[1:]:
            d = {}
            for m in metrics:
                by_seed = {r["seed"]: r.get(m) for r in rows if r["scenario"] == sc["name"] and r["controller"] == base
                           and not r["error"] and r.get(m) is not None}
                pairs = [r.get(m) - by_seed[r["seed"]] for r in rows if r["scenario"] == sc["name"]
                         and r["controller"] == name and not r["error"] and r.get(m) is not None
                         and r["seed"] in by_seed]
                mean, lo, hi = bootstrap_ci(pairs)
                if mean is not None:
                    d[m] = {"mean": mean, "ci95": [lo, hi], "n": len(pairs),
                            "significant": bool(len(pairs) > 1 and (lo > 0 or hi < 0))}
            diffs[f"{name} - {base}"] = d
        paired[sc["name"]] = diffs
    best = {}
    for sc in study["scenarios"]:
        best[sc["name"]] = {}
        for m, better in HEADLINE.items():
            scored = [(cells[sc["name"]][c]["metrics"][m]["mean"], c) for c in controllers
                      if m in cells[sc["name"]][c]["metrics"]]
            if len(scored) > 1 and len({v for v, _ in scored}) > 1:
                best[sc["name"]][m] = (min if better == "lower" else max)(scored)[1]
    return {"study": study["name"], "seeds": study["seeds"], "controllers": controllers,
            "scenarios": [s["name"] for s in study["scenarios"]], "metrics": metrics, "cells": cells,
            "paired_differences": paired, "best": best, "headline_direction": HEADLINE,
            "timing_keys": sorted(TIMING_KEYS), "bootstrap": {"resamples": BOOTSTRAP_RESAMPLES, "level": 0.95}}


# --- command line -------------------------------------------------------------------------------
def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="stridelab study",
                                description="Run controllers x scenarios x seeds and report them (docs/study.md).")
    sub = p.add_subparsers(dest="action", required=True, metavar="ACTION")
    r = sub.add_parser("run", help="run a study file's cells (cached: --resume continues)")
    r.add_argument("study", metavar="STUDY.toml")
    r.add_argument("--out", required=True, metavar="DIR", help="where the cells, results.csv and summary.json go")
    r.add_argument("--workers", type=int, default=None, help="local worker processes (default: one per CPU)")
    r.add_argument("--ray", nargs="?", const="", default=None, metavar="ADDRESS",
                   help="run the cells as Ray tasks: on a local Ray started here, or on the cluster at ADDRESS")
    r.add_argument("--resume", action="store_true", help="continue a study in DIR: run only its missing cells")
    rep = sub.add_parser("report", help="write DIR/report.html from a study's results")
    rep.add_argument("dir", metavar="DIR")
    rep.add_argument("--open", action="store_true", help="open the report in a browser")
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if args.action == "run":
        summary = run_study(args.study, args.out, workers=args.workers, ray_address=args.ray, resume=args.resume)
        failed = sum(v["failed"] for per in summary["cells"].values() for v in per.values())
        if failed:
            print(f"stridelab study: exit code 1: {failed} cell(s) failed; their errors are in "
                  f"{Path(args.out) / 'results.csv'} (column error)", file=sys.stderr)
            return 1
        return 0
    from .report import write_report
    path = write_report(Path(args.dir))
    print(f"wrote {path}")
    if args.open:
        import webbrowser
        webbrowser.open(path.resolve().as_uri())
    return 0


if __name__ == "__main__":
    sys.exit(main())
