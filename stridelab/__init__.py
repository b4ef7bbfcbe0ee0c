"""stridelab: a lab for legged locomotion.

This file runs before any `stridelab.<layer>` module (Python imports the parent package first),
so it is the one place that picks MuJoCo's OpenGL backend: MuJoCo reads MUJOCO_GL when it is
first imported. Keep this file free of heavy imports.
"""
from __future__ import annotations

import ctypes.util
import os
import sys
import types

__version__ = "0.1.0"


def _pick_gl_backend() -> str:
    """Return a MuJoCo GL backend that can work here: a window system if there is a display,
    else EGL (headless GPU or Mesa), else OSMesa (pure software)."""
    if os.environ.get("DISPLAY") or os.name == "nt" or os.uname().sysname == "Darwin":
        return "glfw"
    if ctypes.util.find_library("EGL"):
        return "egl"
    return "osmesa"


# The controllers solve many small dense problems (matrices of ~100 x 100): a multi-threaded BLAS
# only adds overhead there, and when the cores are busy its spinning threads turn a 1 ms MPC solve
# into 15 ms (measured). One BLAS thread unless the user says otherwise; it takes effect only if
# numpy has not been imported yet. PyTorch's own threads are not affected.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")



def _pick_proxsuite_build() -> None:
    """Make proxsuite load its SSE build instead of the AVX2/AVX-512 one it would pick itself.

    Why: the AVX builds use 32/64-byte vector loads, but the heap only guarantees 16-byte
    alignment, so how a vector reduction is split (scalar head, then packets) depends on where
    the solver's buffers happen to land. The same QP then gives answers that differ in the last
    bits from one solver object to the next (measured: 2 distinct solutions in 300 fresh solves),
    and an env's `reset(seed)` is no longer exactly reproducible. The SSE build's 16-byte packets
    always fit the heap's alignment: bit-identical answers, and at this project's QP sizes it is
    not slower (0.82 vs 0.95 ms on a 60-variable QP, measured). proxsuite chooses its build in its
    `__init__` by asking `proxsuite.instructionset`; a stand-in that reports no AVX makes it take
    the SSE build. STRIDELAB_PROXSUITE_SIMD=auto keeps proxsuite's own choice. If proxsuite was
    imported before stridelab, its choice stands (nothing can change it once loaded).
    """
    if os.environ.get("STRIDELAB_PROXSUITE_SIMD", "sse") == "auto" or "proxsuite" in sys.modules:
        return
    stand_in = types.ModuleType("proxsuite.instructionset")
    stand_in.has_AVX512F = lambda: False
    stand_in.has_AVX2 = lambda: False
    sys.modules.setdefault("proxsuite.instructionset", stand_in)


_pick_proxsuite_build()

if "MUJOCO_GL" not in os.environ:
    os.environ["MUJOCO_GL"] = _pick_gl_backend()
if os.environ["MUJOCO_GL"] in ("egl", "osmesa") and "PYOPENGL_PLATFORM" not in os.environ:
    os.environ["PYOPENGL_PLATFORM"] = os.environ["MUJOCO_GL"]
