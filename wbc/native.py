"""The compiled WBC core (wbc_core.cpp): built on first use, cached, and optional.

The whole-body QP's tick is ~20 us of solver inside ~300 us of numpy calls on tiny arrays.
wbc_core.cpp builds the task rows and the QP matrices and solves the QP in one C++ object. It
includes only Eigen: the dynamics terms (M, h, the foot Jacobians and their drift, the foot
poses) come from Pinocchio's Python bindings in dynamics.py and are handed over once a tick
(`set_terms`), which keeps Pinocchio's heavy templates out of the build. The Python in
dynamics.py, whole_body_qp.py and tasks/ stays the reference (tests/test_wbc_native.py checks
both give the same matrices and solutions).

How it is built, cached and turned off: models/compiled.py (STRIDELAB_NATIVE=0,
STRIDELAB_NATIVE_CACHE, CXX).
"""
from __future__ import annotations

from pathlib import Path

from stridelab.models.compiled import CompiledCore

SOURCE = Path(__file__).with_name("wbc_core.cpp")
HEADERS = [Path(__file__).with_name("active_set_qp.hpp")]     # included by SOURCE: part of the key

_CORE = CompiledCore("_wbc_core", "stridelab.wbc", SOURCE, HEADERS, what="the native whole-body QP core",
                     fallback="which is about 3x slower per control tick")


# the core's loader, as this module's API: load() -> module or None, why_unavailable(), reset()
load, why_unavailable, reset = _CORE.load, _CORE.why_unavailable, _CORE.reset
