"""Compiled cores: C++ sources built into a cache, loaded as Python extensions.

Three layers keep their per-tick arithmetic in C++: the whole-body QP (wbc/wbc_core.cpp, loaded by
wbc/native.py), the centroidal MPC's condensed QP (mpc/mpc_core.cpp, loaded by mpc/native.py) and
the direct envs' batched servo steps (envs/servo_core.cpp, loaded by envs/servo_batch.py). Each
layer's Python stays the reference, and a test holds the two to one answer. This module is what
they share: it compiles a source with the machine's C++ compiler against the headers the
installed wheels carry (pybind11, Eigen from `cmeel-eigen`, and MuJoCo's own headers and library
from `mujoco` for a core that calls it), into a cache keyed by the sources, the compiler flags,
those versions and the CPU (-march=native).

When a core is first asked for and is not in the cache yet, it is built in one of two ways
(STRIDELAB_NATIVE_BUILD):

    background (default)  one detached builder process compiles every missing core, one at a time
                          and niced, logging to CACHE/build.log; the asking run goes on with the
                          Python paths (the same numbers, more slowly) and later runs load the cores
    wait                  the asking process compiles every missing core in parallel (one per CPU)
                          and waits, printing a progress line every few seconds and a done line;
                          tests and benchmarks use this, and so does `stridelab build`
                          (or `python -m stridelab.models.compiled`)

All cores together take ~1-2 minutes of CPU and <= ~1.6 GB of memory per compiler. Where a core
cannot be built (no compiler, no headers), its layer runs its Python path, with one warning saying
why. Settings, for every core:

    STRIDELAB_NATIVE=0            never use them (the Python paths)
    STRIDELAB_NATIVE_BUILD=MODE   background | wait (above)
    STRIDELAB_NATIVE_CACHE=DIR    where the built modules go (default ~/.cache/stridelab, or the
                                  temporary folder where that cannot be written)
    CXX                           the compiler (default g++)
"""
from __future__ import annotations

import hashlib
import importlib.machinery
import importlib.util
import logging
import os
import platform
import shlex
import subprocess
import sys
import sysconfig
import tempfile
import time
from pathlib import Path

log = logging.getLogger(__name__)

FLAGS = ["-O3", "-march=native", "-std=c++17", "-shared", "-fPIC", "-fvisibility=hidden", "-w", "-DNDEBUG"]
BUILD_MODES = ("background", "wait")
# every core's module, so that a builder can find them all (each registers itself on import)
CORE_MODULES = ("stridelab.mpc.native", "stridelab.wbc.native", "stridelab.envs.servo_batch")
PROGRESS_EVERY_S = 5.0
_REGISTRY: dict[str, "CompiledCore"] = {}
_announced = False


def enabled() -> bool:
    return os.environ.get("STRIDELAB_NATIVE", "1") != "0"


def build_mode() -> str:
    mode = os.environ.get("STRIDELAB_NATIVE_BUILD", "background")
    if mode not in BUILD_MODES:
        raise RuntimeError(f"STRIDELAB_NATIVE_BUILD={mode!r}: use one of {', '.join(BUILD_MODES)}")
    return mode


def cache_root() -> Path:
    root = Path(os.environ.get("STRIDELAB_NATIVE_CACHE", Path.home() / ".cache" / "stridelab"))
    try:
        root.mkdir(parents=True, exist_ok=True)
        writable = os.access(root, os.W_OK)
    except OSError:
        writable = False
    if not writable:    # a read-only home (some CI runners): the machine's temporary folder
        root = Path(tempfile.gettempdir()) / f"stridelab-native-{os.getuid()}"
        root.mkdir(parents=True, exist_ok=True)
    return root


def include_dirs() -> list[str]:
    import pinocchio
    import pybind11
    # Eigen's headers come with cmeel-eigen, in the same prefix as Pinocchio's:
    # .../site-packages/cmeel.prefix/lib/python3.X/site-packages/pinocchio/__init__.py
    prefix = Path(pinocchio.__file__).resolve().parents[4]
    dirs = [pybind11.get_include(), sysconfig.get_paths()["include"], str(prefix / "include" / "eigen3")]
    for d in dirs[2:]:
        if not Path(d).is_dir():
            raise RuntimeError(f"no C++ headers at {d} (the cmeel-eigen wheel carries them)")
    return dirs


def mujoco_build_args() -> tuple[list[str], list[str]]:
    """The include folder and link flags for a core that calls MuJoCo: the mujoco wheel's own
    headers and shared library, which its Python bindings load too, so that a model and data
    made in Python (their `_address`) are the ones the core steps."""
    import mujoco
    root = Path(mujoco.__file__).resolve().parent
    libs = sorted(root.glob("libmujoco.so*")) or sorted(root.glob("libmujoco*.dylib"))
    if not (root / "include" / "mujoco" / "mujoco.h").is_file() or not libs:
        raise RuntimeError(f"the mujoco wheel at {root} carries no C headers or library")
    return [str(root / "include")], [f"-L{root}", f"-l:{libs[0].name}", f"-Wl,-rpath,{root}"]


def _say(message: str) -> None:
    print(f"stridelab: {message}", file=sys.stderr, flush=True)


class _Build:
    """One compiler process writing a core to a temporary file, renamed into place when it
    succeeds: a killed build or a second process never sees half a module."""

    def __init__(self, core: "CompiledCore", target: Path, cmd: list[str], nice: bool = False):
        self.core, self.target = core, target
        target.parent.mkdir(parents=True, exist_ok=True)
        fd, self.tmp = tempfile.mkstemp(dir=target.parent, suffix=".so.tmp")
        os.close(fd)
        self.t0 = time.monotonic()
        try:
            self.proc = subprocess.Popen([*cmd, "-o", self.tmp], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                                         text=True, preexec_fn=(lambda: os.nice(10)) if nice else None)
        except OSError:           # no such compiler
            os.unlink(self.tmp)
            raise
        self.error = ""

    def elapsed(self) -> float:
        return time.monotonic() - self.t0

    def finish(self) -> bool:
        """Wait for the compiler; True when the module is in place (else `error` says why)."""
        _, err = self.proc.communicate()
        try:
            if self.proc.returncode != 0:
                tail = "\n".join(err.strip().splitlines()[-5:])
                self.error = f"the compiler failed (exit {self.proc.returncode}): {tail}"
                return False
            os.replace(self.tmp, self.target)
            return True
        finally:
            if os.path.exists(self.tmp):
                os.unlink(self.tmp)


class CompiledCore:
    """One extension module `name` (its PYBIND11_MODULE name), registered as `package.name`,
    built from `source` (which may include `headers`, part of the cache key). `what` names it in
    messages; `fallback` says what runs without it. `needs_mujoco`: the core calls MuJoCo's C API
    (`mujoco_build_args`)."""

    def __init__(self, name: str, package: str, source: Path, headers: list[Path], what: str, fallback: str,
                 needs_mujoco: bool = False):
        self.name, self.source, self.headers = name, source, headers
        self.what, self.fallback, self.needs_mujoco = what, fallback, needs_mujoco
        self.module_name = f"{package}.{name}"
        _REGISTRY[self.module_name] = self
        self.reset()

    def reset(self) -> None:
        """Forget the last `load()` (tests use it to load again under other settings)."""
        self._module, self._tried, self._why_not = None, False, ""

    def why_unavailable(self) -> str:
        """Why the last `load()` gave None ('' if it did not)."""
        return self._why_not

    def build_args(self) -> tuple[str, list[str], list[str]]:
        """(compiler, include folders, link flags)."""
        compiler = os.environ.get("CXX", "g++")
        includes, links = include_dirs(), []
        if self.needs_mujoco:
            extra, links = mujoco_build_args()
            includes += extra
        return compiler, includes, links

    def cache_path(self, compiler: str, includes: list[str], links: list[str] = ()) -> Path:
        import pybind11
        cpu = ""
        try:   # -march=native: a module built on one CPU may not run on another
            cpu = next(line for line in Path("/proc/cpuinfo").read_text().splitlines() if line.startswith("model name"))
        except (OSError, StopIteration):
            cpu = platform.processor()
        sources = [self.source.read_text(), *(h.read_text() for h in self.headers)]
        versions = [pybind11.__version__, sys.version]
        if self.needs_mujoco:
            import mujoco
            versions.append(mujoco.__version__)
        key = hashlib.sha256("\n".join([*sources, compiler, *FLAGS, *includes, *links, cpu,
                                        *versions]).encode()).hexdigest()[:16]
        suffix = importlib.machinery.EXTENSION_SUFFIXES[0]
        return cache_root() / f"{self.name}-{key}{suffix}"

    def target(self) -> Path:
        return self.cache_path(*self.build_args())

    def start_build(self, nice: bool = False) -> _Build:
        compiler, includes, links = self.build_args()
        cmd = [*shlex.split(compiler), *FLAGS, *[f"-I{d}" for d in includes], str(self.source), *links]
        return _Build(self, self.cache_path(compiler, includes, links), cmd, nice=nice)

    def load(self):
        """The compiled module, or None (disabled, being built in the background, or it cannot
        be built: see `why_unavailable()`; a warning is logged once)."""
        if not enabled():
            self._why_not = "disabled by STRIDELAB_NATIVE=0"
            return None
        if self._tried:
            return self._module
        self._tried = True
        try:
            module = sys.modules.get(self.module_name)      # an extension is initialised once per process
            if module is None:
                target = self.target()
                if not target.exists():
                    if build_mode() == "background":
                        start_background_build()
                        self._why_not = "it is being built in the background (models/compiled.py)"
                        return None
                    results = build_missing([self])
                    if not results[self.module_name][0]:
                        raise RuntimeError(results[self.module_name][1])
                spec = importlib.util.spec_from_file_location(self.name, target)
                module = importlib.util.module_from_spec(spec)
                spec.loader.exec_module(module)
                sys.modules[self.module_name] = module
            self._module, self._why_not = module, ""
        except (OSError, RuntimeError, ImportError, subprocess.SubprocessError) as exc:
            self._module, self._why_not = None, str(exc)
            log.warning("stridelab: %s is not available (%s); using the Python path, %s", self.what, exc, self.fallback)
        return self._module


def all_cores() -> list[CompiledCore]:
    """Every core, in the order a controller run needs them (the MPC's, the WBC's, then the
    direct envs')."""
    for name in CORE_MODULES:
        importlib.import_module(name)
    return list(_REGISTRY.values())


def missing_cores() -> list[CompiledCore]:
    """The registered cores whose module for this machine and these sources is not built yet."""
    out = []
    for core in all_cores():
        try:
            if not core.target().exists():
                out.append(core)
        except (OSError, RuntimeError, ImportError):
            out.append(core)          # build_missing says why it cannot be built
    return out


def build_missing(first: list[CompiledCore] = (), jobs: int | None = None, nice: bool = False,
                  say=_say) -> dict[str, tuple[bool, str]]:
    """Build every registered core that is not in the cache (the cores in `first` first), `jobs`
    compilers at a time (default: one per CPU), saying which are building and for how long at
    least every PROGRESS_EVERY_S seconds, and when each is done. Returns module name -> (built or
    already there, why not)."""
    queue = list(dict.fromkeys([*first, *missing_cores()]))
    jobs = max(1, jobs or os.cpu_count() or 1)
    results: dict[str, tuple[bool, str]] = {}
    running: list[_Build] = []
    t0, last = time.monotonic(), 0.0
    if queue:
        say(f"building {len(queue)} compiled core(s) ({', '.join(c.what for c in queue)}), "
            f"{min(jobs, len(queue))} at a time; once per machine (cache: {cache_root()})")
    while queue or running:
        while queue and len(running) < jobs:
            core = queue.pop(0)
            try:
                if core.target().exists():
                    results[core.module_name] = (True, "")
                    continue
                running.append(core.start_build(nice=nice))
            except (OSError, RuntimeError, ImportError) as exc:
                results[core.module_name] = (False, str(exc))
                say(f"cannot build {core.what}: {exc}")
        time.sleep(0.2)
        for b in [b for b in running if b.proc.poll() is not None]:
            running.remove(b)
            ok = b.finish()
            results[b.core.module_name] = (ok, b.error)
            say(f"built {b.core.what} in {b.elapsed():.0f} s" if ok else f"{b.core.what} failed: {b.error}")
        now = time.monotonic()
        if running and now - last >= PROGRESS_EVERY_S:
            last = now
            waiting = f"; {len(queue)} waiting" if queue else ""
            say("building " + ", ".join(f"{b.core.what} ({b.elapsed():.0f} s)" for b in running) + waiting)
    if results and any(ok for ok, _ in results.values()):
        say(f"compiled cores done in {time.monotonic() - t0:.0f} s "
            f"({sum(ok for ok, _ in results.values())} of {len(results)} ready)")
    return results


def _builder_lock() -> Path:
    return cache_root() / "build.lock"


def builder_running() -> bool:
    try:
        pid = int(_builder_lock().read_text().split()[0])
        os.kill(pid, 0)
        return True
    except (OSError, ValueError, IndexError):
        return False


def start_background_build() -> None:
    """Start the detached builder of every missing core, unless one runs already; say so once
    per process."""
    global _announced
    log_path = cache_root() / "build.log"
    if not builder_running():
        with open(log_path, "a") as out:
            proc = subprocess.Popen([sys.executable, "-m", "stridelab.models.compiled", "--background"],
                                    stdin=subprocess.DEVNULL, stdout=out, stderr=out, start_new_session=True)
        _builder_lock().write_text(f"{proc.pid}\n")
    if not _announced:
        _announced = True
        _say(f"the compiled cores are not built yet on this machine: building them in the background "
             f"(a minute or two, log: {log_path}); this run uses the Python paths (the same numbers, more "
             f"slowly). `stridelab build` builds them in the foreground.")


def main(argv: list[str] | None = None) -> int:
    import argparse
    p = argparse.ArgumentParser(prog="python -m stridelab.models.compiled",
                                description="Build every compiled core that is not in the cache yet, in the "
                                            "foreground, one compiler per CPU (see models/compiled.py).")
    p.add_argument("--jobs", type=int, default=None, help="compilers at a time (default: one per CPU)")
    p.add_argument("--background", action="store_true", help=argparse.SUPPRESS)   # the detached builder
    args = p.parse_args(argv)
    if args.background:       # one compiler, niced: the run that started it keeps a CPU
        _builder_lock().write_text(f"{os.getpid()}\n")
        try:
            results = build_missing(jobs=1, nice=True, say=lambda m: print(time.strftime("%H:%M:%S"), m, flush=True))
        finally:
            _builder_lock().unlink(missing_ok=True)
    else:
        results = build_missing(jobs=args.jobs)
        if not results:
            _say(f"every compiled core is built (cache: {cache_root()})")
    return 0 if all(ok for ok, _ in results.values()) else 1


if __name__ == "__main__":      # through the package's module, where the cores register
    from stridelab.models import compiled
    sys.exit(compiled.main())
