"""The compiled MPC core (mpc_core.cpp): ConvexMPC's condensed QP built in C++, on first use,
cached, and optional (how: models/compiled.py; STRIDELAB_NATIVE=0 turns it off). The numpy in
convex_mpc.py stays the reference; tests/test_mpc_native.py holds the two to one answer."""
from __future__ import annotations

from pathlib import Path

from stridelab.models.compiled import CompiledCore

SOURCE = Path(__file__).with_name("mpc_core.cpp")

_CORE = CompiledCore("_mpc_core", "stridelab.mpc", SOURCE, [], what="the native MPC core",
                     fallback="which costs a policy step of the residual envs ~15% more")


# the core's loader, as this module's API: load() -> module or None, why_unavailable(), reset()
load, why_unavailable, reset = _CORE.load, _CORE.why_unavailable, _CORE.reset
