"""stridelab: a lab for legged locomotion.

This file runs before any `stridelab.<layer>` module (Python imports the parent package first),
so it is the one place that picks MuJoCo's OpenGL backend: MuJoCo reads MUJOCO_GL when it is
first imported. Keep this file free of heavy imports.
"""
from __future__ import annotations

import ctypes.util
import os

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

if "MUJOCO_GL" not in os.environ:
    os.environ["MUJOCO_GL"] = _pick_gl_backend()
if os.environ["MUJOCO_GL"] in ("egl", "osmesa") and "PYOPENGL_PLATFORM" not in os.environ:
    os.environ["PYOPENGL_PLATFORM"] = os.environ["MUJOCO_GL"]
