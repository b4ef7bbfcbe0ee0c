"""A new user's first run: the README's main job on a fresh clone, in a fresh virtualenv, with an
empty pip cache and an empty compiled-core cache, in a pseudo-terminal (what a user sees).

    python benchmarks/first_run.py [--out benchmarks/results/first_run.json]

Clones this checkout's HEAD into a temporary folder, makes a virtualenv there and runs the main
job's command line (read from the README's "Set up" section) under `script`, with a 120x40
terminal. It records the wall time of the whole command and of each stage (install, walk), the
longest stretch with no output (tqdm's and pip's bar updates count as output: a user sees them
move), and the peak of the summed resident memory of every process the job starts, the detached
core builder and its compilers included (sampled every 0.2 s, until that builder is done). Targets: <= 150 s in all, no
silent stretch over 10 s, peak memory <= 2.5 GB.
"""
from __future__ import annotations

import argparse
import os
import re
import shlex
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from machine import machine_info, write_results  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
WALK_PREFIX = "stridelab walk"


def main_job_command() -> str:
    """The README's first indented or fenced command line that installs and walks."""
    for line in (REPO / "README.md").read_text().splitlines():
        line = line.strip().strip("`")
        if line.startswith("pip install") and WALK_PREFIX in line:
            return line
    raise SystemExit("first_run: no main-job line (pip install ... && stridelab walk ...) in README.md")


class MemorySampler(threading.Thread):
    """Peak summed RSS of the processes whose environment holds `mark` (every process the job
    starts inherits it, the detached builder and its compilers too)."""

    def __init__(self, mark: str):
        super().__init__(daemon=True)
        self.mark, self.peak_mb, self.peak_at, self.by_process = mark.encode(), 0.0, 0.0, {}
        self.stop, self.t0 = threading.Event(), time.monotonic()

    def run(self) -> None:
        while not self.stop.is_set():
            total, names = 0, {}
            for pid in filter(str.isdigit, os.listdir("/proc")):
                try:
                    if self.mark not in Path(f"/proc/{pid}/environ").read_bytes():
                        continue
                    status = Path(f"/proc/{pid}/status").read_text()
                    kb = int(re.search(r"VmRSS:\s+(\d+)", status).group(1))
                except (OSError, AttributeError):
                    continue
                comm = Path(f"/proc/{pid}/comm").read_text().strip()
                total += kb
                names[comm] = names.get(comm, 0) + kb / 1024
            if total / 1024 > self.peak_mb:
                self.peak_mb, self.peak_at = total / 1024, time.monotonic() - self.t0
                self.by_process = {k: round(v, 1) for k, v in names.items()}
            time.sleep(0.2)


def run(out: Path, command: str) -> dict:
    root = Path(tempfile.mkdtemp(prefix="stridelab-first-run-"))
    try:
        subprocess.run(["git", "clone", "-q", str(REPO), str(root / "stridelab")], check=True)
        subprocess.run([sys.executable, "-m", "venv", str(root / "venv")], check=True)
        mark = f"STRIDELAB_FIRST_RUN={root}"
        env = {k: v for k, v in os.environ.items() if not k.startswith(("VIRTUAL_ENV", "PYTHON", "STRIDELAB_"))}
        env.update(PIP_NO_CACHE_DIR="1", STRIDELAB_NATIVE_CACHE=str(root / "cores"), STRIDELAB_FIRST_RUN=str(root),
                   PATH=f"{root / 'venv' / 'bin'}:{env.get('PATH', '')}", VIRTUAL_ENV=str(root / "venv"))
        sampler = MemorySampler(mark)
        sampler.start()
        inner = f"stty cols 120 rows 40; {command}"
        t0 = time.monotonic()
        proc = subprocess.Popen(["script", "-qfec", f"bash -c {shlex.quote(inner)}", "/dev/null"],
                                cwd=root / "stridelab", env=env, stdout=subprocess.PIPE, stdin=subprocess.DEVNULL)
        lines: list[tuple[float, str]] = []
        while chunk := proc.stdout.read1(4096):
            now = time.monotonic() - t0
            for part in chunk.replace(b"\r", b"\n").split(b"\n"):
                text = re.sub(r"\x1b\[[0-9;?]*[A-Za-z]", "", part.decode(errors="replace")).strip()
                if text:
                    lines.append((now, text))
        code = proc.wait()
        total = time.monotonic() - t0
        # the detached core builder the walk started goes on after it: its compiler's peak counts
        # (it is the largest process of all), so sampling goes on until it is gone
        lock = root / "cores" / "build.lock"
        while lock.exists() and time.monotonic() - t0 < total + 300:
            time.sleep(0.5)
        builder_done = time.monotonic() - t0
        sampler.stop.set()
        sampler.join()
        build_log = (root / "cores" / "build.log").read_text() if (root / "cores" / "build.log").exists() else ""
    finally:
        shutil.rmtree(root, ignore_errors=True)
    times = [0.0] + [t for t, _ in lines] + [total]
    gaps = sorted(((b - a, a) for a, b in zip(times, times[1:])), reverse=True)
    installed = next((t for t, s in lines if s.startswith("Successfully installed") and "stridelab" in s), None)
    summary_at = next((t for t, s in lines if re.match(r"littledog, trot, [\d.]+ s", s)), None)
    fell = next((s.split()[-1] for _, s in lines if s.startswith("fell ")), None)
    result = {
        "command": command,
        "exit_code": code,
        "total_s": round(total, 1),
        "install_s": round(installed, 1) if installed is not None else None,
        "walk_s": round(summary_at - installed, 1) if summary_at and installed else None,
        "longest_silence_s": round(gaps[0][0], 1),
        "longest_silence_at_s": round(gaps[0][1], 1),
        "peak_memory_mb": round(sampler.peak_mb, 1),
        "peak_memory_at_s": round(sampler.peak_at, 1),
        "peak_memory_by_process_mb": sampler.by_process,
        "walk_fell": fell,
        "background_build_done_s": round(builder_done, 1),
        "background_build_log": build_log.splitlines()[-5:],
        "targets": {"total_s": 150, "longest_silence_s": 10, "peak_memory_mb": 2560},
        "stridelab_lines": [f"{t:6.1f} {s}" for t, s in lines if s.startswith(("stridelab", "littledog", "walk "))
                            and "%|" not in s][:20],
        "machine": machine_info(),
    }
    result["met"] = {"total_s": result["total_s"] <= 150, "longest_silence_s": result["longest_silence_s"] <= 10,
                     "peak_memory_mb": result["peak_memory_mb"] <= 2560, "exit_code": code == 0}
    write_results(out, result)
    return result


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--out", default=str(REPO / "benchmarks" / "results" / "first_run.json"))
    p.add_argument("--command", default=None, help="another command line to time (default: the README's main job)")
    args = p.parse_args()
    if shutil.which("script") is None:
        print("first_run: needs `script` (util-linux) for a pseudo-terminal", file=sys.stderr)
        return 2
    r = run(Path(args.out), args.command or main_job_command())
    print(f"total {r['total_s']} s (install {r['install_s']} s, walk {r['walk_s']} s), longest silence "
          f"{r['longest_silence_s']} s at {r['longest_silence_at_s']} s, peak memory {r['peak_memory_mb']} MB; "
          f"met: {r['met']}")
    return 0 if all(r["met"].values()) else 1


if __name__ == "__main__":
    sys.exit(main())
