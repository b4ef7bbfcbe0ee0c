"""The compiled WBC core (wbc_core.cpp): built on first use, cached, and optional.

The whole-body QP's tick is ~20 us of solver inside ~300 us of numpy calls on tiny arrays
(issue 3 asks for 0.2 ms). wbc_core.cpp does the dynamics terms, the task rows and the QP
matrices in one C++ object; the Python in dynamics.py, whole_body_qp.py and tasks/ stays the
reference (tests/test_wbc_native.py checks both give the same matrices and solutions).

The extension is compiled with the machine's C++ compiler against the headers the installed
wheels carry (Pinocchio and Boost from `pin`, Eigen from `cmeel-eigen`, pybind11), the first time
a controller asks for it, into a cache keyed by the source, the compiler flags and those
versions (about a minute, once). Where it cannot be built (no compiler, no headers), the Python
path runs, with one warning saying why. Settings:

    STRIDELAB_NATIVE=0            never use it (the Python path)
    STRIDELAB_NATIVE_CACHE=DIR    where the built module goes (default ~/.cache/stridelab, or the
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

SOURCE = Path(__file__).with_name("wbc_core.cpp")
HEADERS = [Path(__file__).with_name("active_set_qp.hpp")]     # included by SOURCE: part of the key
# Pinocchio's own CMake config sets these for anything that includes its headers
DEFINES = ["BOOST_MPL_LIMIT_LIST_SIZE=30", "BOOST_MPL_LIMIT_VECTOR_SIZE=30",
           "BOOST_MPL_CFG_NO_PREPROCESSED_HEADERS", "BOOST_FUSION_INVOKE_MAX_ARITY=12", "NDEBUG"]
FLAGS = ["-O3", "-march=native", "-std=c++17", "-shared", "-fPIC", "-fvisibility=hidden", "-w"]

_MODULE = "stridelab.wbc._wbc_core"
_module = None
_tried = False
_why_not = ""


def enabled() -> bool:
    return os.environ.get("STRIDELAB_NATIVE", "1") != "0"


def why_unavailable() -> str:
    """Why the last `load()` gave None ('' if it did not)."""
    return _why_not


def _include_dirs() -> list[str]:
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


def _cache_path(compiler: str, includes: list[str]) -> Path:
    import pinocchio
    import pybind11
    cpu = ""
    try:   # -march=native: a module built on one CPU may not run on another
        cpu = next(line for line in Path("/proc/cpuinfo").read_text().splitlines() if line.startswith("model name"))
    except (OSError, StopIteration):
        cpu = platform.processor()
    sources = [SOURCE.read_text(), *(h.read_text() for h in HEADERS)]
    key = hashlib.sha256("\n".join([*sources, compiler, *FLAGS, *DEFINES, *includes, cpu, pinocchio.__version__,
                                    pybind11.__version__, sys.version]).encode()).hexdigest()[:16]
    root = Path(os.environ.get("STRIDELAB_NATIVE_CACHE", Path.home() / ".cache" / "stridelab"))
    try:
        root.mkdir(parents=True, exist_ok=True)
        writable = os.access(root, os.W_OK)
    except OSError:
        writable = False
    if not writable:    # a read-only home (some CI runners): the machine's temporary folder
        root = Path(tempfile.gettempdir()) / f"stridelab-native-{os.getuid()}"
    suffix = importlib.machinery.EXTENSION_SUFFIXES[0]
    return root / f"_wbc_core-{key}{suffix}"


def _build(target: Path, compiler: str, includes: list[str]) -> None:
    target.parent.mkdir(parents=True, exist_ok=True)
    # built to a temporary name and renamed: a killed build or a second process never sees half a file
    fd, tmp = tempfile.mkstemp(dir=target.parent, suffix=".so.tmp")
    os.close(fd)
    cmd = [*shlex.split(compiler), *FLAGS, *[f"-D{d}" for d in DEFINES], *[f"-I{d}" for d in includes],
           str(SOURCE), "-o", tmp]
    print("stridelab: compiling the native whole-body QP core (once per machine, a minute or two) ...",
          file=sys.stderr, flush=True)
    try:
        run = subprocess.run(cmd, capture_output=True, text=True)
        if run.returncode != 0:
            tail = "\n".join(run.stderr.strip().splitlines()[-5:])
            raise RuntimeError(f"{compiler} failed (exit {run.returncode}): {tail}")
        os.replace(tmp, target)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def load():
    """The compiled `_wbc_core` module, or None (disabled, or it cannot be built: see
    `why_unavailable()`; a warning is logged once)."""
    global _module, _tried, _why_not
    if not enabled():
        _why_not = "disabled by STRIDELAB_NATIVE=0"
        return None
    if _tried:
        return _module
    _tried = True
    compiler = os.environ.get("CXX", "g++")
    try:
        includes = _include_dirs()
        target = _cache_path(compiler, includes)
        module = sys.modules.get(_MODULE)      # an extension is initialised once per process
        if module is None:
            if not target.exists():
                _build(target, compiler, includes)
            spec = importlib.util.spec_from_file_location("_wbc_core", target)
            module = importlib.util.module_from_spec(spec)
            spec.loader.exec_module(module)
            sys.modules[_MODULE] = module
        _module, _why_not = module, ""
    except (OSError, RuntimeError, ImportError, subprocess.SubprocessError) as exc:
        _module, _why_not = None, str(exc)
        log.warning("stridelab: the native whole-body QP core is not available (%s); using the Python "
                    "path, which is about 3x slower per control tick", exc)
    return _module


def reset() -> None:
    """Forget the last `load()` (tests use it to load again under other settings)."""
    global _module, _tried, _why_not
    _module, _tried, _why_not = None, False, ""
