"""The compiled MPC core (mpc_core.cpp): ConvexMPC's condensed QP built in C++, on first use,
cached, and optional (how: models/compiled.py; STRIDELAB_NATIVE=0 turns it off). The numpy in
convex_mpc.py stays the reference; tests/test_mpc_native.py holds the two to one answer."""
from __future__ import annotations

from pathlib import Path

from stridelab.models.compiled import CompiledCore

SOURCE = Path(__file__).with_name("mpc_core.cpp")

_CORE = CompiledCore("_mpc_core", "stridelab.mpc", SOURCE, [], what="the native MPC core",
                     fallback="which costs a policy step of the residual envs ~15% more")


def load():
    """The compiled `_mpc_core` module, or None (see `why_unavailable()`)."""
    return _CORE.load()


def why_unavailable() -> str:
    return _CORE.why_unavailable()


def reset() -> None:
    _CORE.reset()
