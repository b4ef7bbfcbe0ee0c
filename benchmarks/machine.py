"""What every benchmark JSON records about the machine it ran on (docs/metrics.md, "Speed figures")."""
from __future__ import annotations

import json
import os
import platform
import time
from datetime import datetime, timezone
from importlib import metadata
from pathlib import Path

# a benchmark times the compiled cores: a missing one is built before the run goes on (with
# progress lines), not in the background while the run times the Python paths
os.environ.setdefault("STRIDELAB_NATIVE_BUILD", "wait")


def cpu_model() -> str:
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def python_loop_s(n: int = 10_000_000) -> float:
    """Seconds for a fixed pure-Python loop (n additions in a function): how fast this machine
    runs Python at the moment. On this project's shared 2-core machines that speed moves by up to
    40% from one hour to the next with the code unchanged, and every speed figure here (all bound
    by Python overhead) moves with it: compare figures across runs only next to this number."""
    t0 = time.perf_counter()
    total = 0
    for i in range(n):
        total += i
    return round(time.perf_counter() - t0, 3)


def machine_info() -> dict:
    versions = {}
    for pkg in ("numpy", "mujoco", "pin", "proxsuite", "qpsolvers", "daqp", "osqp", "torch", "gymnasium"):
        try:
            versions[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            versions[pkg] = None
    return {
        "cpu": cpu_model(),
        "cores": os.cpu_count(),
        "python": platform.python_version(),
        "platform": platform.platform(),
        "packages": versions,
        "date": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "python_loop_10M_s": python_loop_s(),
    }


def write_results(out, payload: dict) -> None:
    """Write a benchmark's JSON (creating its folder) and say where."""
    path = Path(out)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(payload, indent=2, default=str) + "\n")
    print(f"wrote {path}")


def pin_to_one_core() -> None:
    """Run this process on one core, as the controller issues' speed targets ask."""
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
