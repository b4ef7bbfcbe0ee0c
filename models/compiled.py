"""Compiled cores: C++ sources built on first use into a cache, loaded as Python extensions.

Three layers keep their per-tick arithmetic in C++: the whole-body QP (wbc/wbc_core.cpp, loaded by
wbc/native.py), the centroidal MPC's condensed QP (mpc/mpc_core.cpp, loaded by mpc/native.py) and
the direct envs' batched servo steps (envs/servo_core.cpp, loaded by envs/servo_batch.py). Each
layer's Python stays the reference, and a test holds the two to one answer. This module is what
they share: it compiles a source with the machine's C++ compiler against the headers the
installed wheels carry (pybind11, Eigen from `cmeel-eigen`, Pinocchio and Boost from `pin`, and
MuJoCo's own headers and library from `mujoco` for a core that calls it), into a cache keyed by
the sources, the compiler flags, those versions and the CPU (-march=native).
Where a core cannot be built (no compiler, no headers), its layer runs its Python path, with one
warning saying why. Settings, for every core:

    STRIDELAB_NATIVE=0            never use them (the Python paths)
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
from pathlib import Path

log = logging.getLogger(__name__)

# Pinocchio's own CMake config sets these for anything that includes its headers
DEFINES = ["BOOST_MPL_LIMIT_LIST_SIZE=30", "BOOST_MPL_LIMIT_VECTOR_SIZE=30",
           "BOOST_MPL_CFG_NO_PREPROCESSED_HEADERS", "BOOST_FUSION_INVOKE_MAX_ARITY=12", "NDEBUG"]
FLAGS = ["-O3", "-march=native", "-std=c++17", "-shared", "-fPIC", "-fvisibility=hidden", "-w"]


def enabled() -> bool:
    return os.environ.get("STRIDELAB_NATIVE", "1") != "0"


def include_dirs() -> list[str]:
    import pinocchio
    import pybind11
    # .../site-packages/cmeel.prefix/lib/python3.X/site-packages/pinocchio/__init__.py
    prefix = Path(pinocchio.__file__).resolve().parents[4]
    dirs = [pybind11.get_include(), sysconfig.get_paths()["include"], str(prefix / "include"),
            str(prefix / "include" / "eigen3")]
    for d in dirs[2:]:
        if not Path(d).is_dir():
            raise RuntimeError(f"no C++ headers at {d} (the pin and cmeel-eigen wheels carry them)")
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
        self.reset()

    def reset(self) -> None:
        """Forget the last `load()` (tests use it to load again under other settings)."""
        self._module, self._tried, self._why_not = None, False, ""

    def why_unavailable(self) -> str:
        """Why the last `load()` gave None ('' if it did not)."""
        return self._why_not

    def cache_path(self, compiler: str, includes: list[str], links: list[str] = ()) -> Path:
        import pinocchio
        import pybind11
        cpu = ""
        try:   # -march=native: a module built on one CPU may not run on another
            cpu = next(line for line in Path("/proc/cpuinfo").read_text().splitlines() if line.startswith("model name"))
        except (OSError, StopIteration):
            cpu = platform.processor()
        sources = [self.source.read_text(), *(h.read_text() for h in self.headers)]
        versions = [pinocchio.__version__, pybind11.__version__, sys.version]
        if self.needs_mujoco:
            import mujoco
            versions.append(mujoco.__version__)
        # (the WBC and MPC cores' keys are what they were before MuJoCo's joined the list)
        key = hashlib.sha256("\n".join([*sources, compiler, *FLAGS, *DEFINES, *includes, *links, cpu,
                                        *versions]).encode()).hexdigest()[:16]
        root = Path(os.environ.get("STRIDELAB_NATIVE_CACHE", Path.home() / ".cache" / "stridelab"))
        try:
            root.mkdir(parents=True, exist_ok=True)
            writable = os.access(root, os.W_OK)
        except OSError:
            writable = False
        if not writable:    # a read-only home (some CI runners): the machine's temporary folder
            root = Path(tempfile.gettempdir()) / f"stridelab-native-{os.getuid()}"
        suffix = importlib.machinery.EXTENSION_SUFFIXES[0]
        return root / f"{self.name}-{key}{suffix}"

    def _build(self, target: Path, compiler: str, includes: list[str], links: list[str] = ()) -> None:
        target.parent.mkdir(parents=True, exist_ok=True)
        # built to a temporary name and renamed: a killed build or a second process never sees half a file
        fd, tmp = tempfile.mkstemp(dir=target.parent, suffix=".so.tmp")
        os.close(fd)
        cmd = [*shlex.split(compiler), *FLAGS, *[f"-D{d}" for d in DEFINES], *[f"-I{d}" for d in includes],
               str(self.source), *links, "-o", tmp]
        print(f"stridelab: compiling {self.what} (once per machine, a minute or two) ...", file=sys.stderr, flush=True)
        try:
            run = subprocess.run(cmd, capture_output=True, text=True)
            if run.returncode != 0:
                tail = "\n".join(run.stderr.strip().splitlines()[-5:])
                raise RuntimeError(f"{compiler} failed (exit {run.returncode}): {tail}")
            os.replace(tmp, target)
        finally:
            if os.path.exists(tmp):
                os.unlink(tmp)

    def load(self):
        """The compiled module, or None (disabled, or it cannot be built: see
        `why_unavailable()`; a warning is logged once)."""
        if not enabled():
            self._why_not = "disabled by STRIDELAB_NATIVE=0"
            return None
        if self._tried:
            return self._module
        self._tried = True
        compiler = os.environ.get("CXX", "g++")
        try:
            includes, links = include_dirs(), []
            if self.needs_mujoco:
                extra, links = mujoco_build_args()
                includes += extra
            target = self.cache_path(compiler, includes, links)
            module = sys.modules.get(self.module_name)      # an extension is initialised once per process
            if module is None:
                if not target.exists():
                    self._build(target, compiler, includes, links)
                spec = importlib.util.spec_from_file_location(self.name, target)
                module = importlib.util.module_from_spec(spec)
                spec.loader.exec_module(module)
                sys.modules[self.module_name] = module
            self._module, self._why_not = module, ""
        except (OSError, RuntimeError, ImportError, subprocess.SubprocessError) as exc:
            self._module, self._why_not = None, str(exc)
            log.warning("stridelab: %s is not available (%s); using the Python path, %s", self.what, exc, self.fallback)
        return self._module
