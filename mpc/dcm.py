"""The CoM reference of a walking biped from its footsteps: the linear inverted pendulum's DCM.

With the CoP at the support foot p during a step of duration T, the divergent component of
motion xi = c + c'/omega (omega = sqrt(g / z)) obeys xi' = omega (xi - p), so it runs away from the
foot: xi(t) = p + (xi(0) - p) e^(omega t). For a chain of steps d_k = p_k - p_(k-1) repeating with
the gait, the DCM at the touch-down of foot k must sit at the offset

    o_k = (a d_(k+1) + d_k) / (a^2 - 1)         from p_k,   a = e^(omega T)

for the motion to be periodic (stepping in place with feet W apart: W / (1 + a) inward; walking
with steps L: L / (a - 1) ahead). The CoM follows the DCM, c' = omega (xi - c), which is stable.
`lipm_reference` samples xi over a horizon and integrates c from the measured CoM, so that the
MPC's reference weight-shifts before each lift and sways with the gait by itself, and a DCM error
shows up as a velocity error (c' - c'_ref = omega (xi - xi_ref)).
"""
from __future__ import annotations

import math

import numpy as np


def dcm_offsets(steps: np.ndarray, a: float) -> np.ndarray:
    """Periodic DCM offsets o_k (K, 2) at the touch-downs of the feet reached by steps[0..K-1],
    each needing the step after it (steps has K + 1 rows)."""
    steps = np.asarray(steps, dtype=float)
    return (a * steps[1:] + steps[:-1]) / (a * a - 1.0)


def lipm_reference(com: np.ndarray, support: np.ndarray, elapsed: float, step_time: float,
                   steps: np.ndarray, omega: float, times: np.ndarray, substep: float = 0.005):
    """CoM position and velocity references (len(times), 2) and the DCM reference.

    support: (2,) the foot carrying the current step; elapsed: time since that step began (its
    touch-down); steps: (K + 1, 2) displacements, steps[0] the one that put `support` down,
    steps[1:] the coming ones (world frame); times: sample times from now (ascending, >= 0).

    c' = omega (xi - c) is integrated exactly over substeps (at most `substep` long, ending on
    every sample time) with xi held at each substep's midpoint. Over a substep [t_n, t_n+1]
    that gives c_n+1 = xi_n + (c_n - xi_n) e^(-omega h), and unrolled from c_0:

        c_n = e^(-omega t_n) (c_0 + sum_(k<n) (e^(omega t_k+1) - e^(omega t_k)) xi_k)

    one cumulative sum instead of a Python loop over substeps (this runs every control tick)."""
    a = np.exp(omega * step_time)
    offsets = dcm_offsets(steps, a)
    feet = np.asarray(support, dtype=float) + np.vstack([np.zeros(2), np.cumsum(steps[1:-1], axis=0)]) \
        if len(steps) > 2 else np.asarray(support, dtype=float)[None, :]
    last = len(offsets) - 1

    def xi_at(t):
        s = elapsed + t
        k = np.minimum((s // step_time).astype(int), last)
        return feet[k] + offsets[k] * np.exp(omega * (s - k * step_time))[:, None]

    times = np.asarray(times, dtype=float)
    c = np.asarray(com, dtype=float)[:2]
    if len(times) == 1 and times[0] <= 0:                     # "now" only (every tick): no grid
        k = min(int(elapsed // step_time), last)
        xi_ref = (feet[k] + offsets[k] * math.exp(omega * (elapsed - k * step_time)))[None, :]
        c_ref = c[None, :].copy()
        return c_ref, omega * (xi_ref - c_ref), xi_ref
    # substep grid: from each sample time (and 0) toward the next in steps of `substep`
    starts = np.r_[0.0, times[:-1]]
    counts = np.maximum(np.ceil((times - starts) / substep - 1e-9).astype(int), 0)
    grid = np.concatenate([[0.0]] + [start + substep * np.arange(1, n) for start, n in zip(starts, counts)
                                     if n > 1] + [times])
    grid.sort(kind="stable")
    sample = np.searchsorted(grid, times)                     # each sample time's grid index
    growth = np.exp(omega * grid)
    xi_mid = xi_at((grid[:-1] + grid[1:]) / 2)
    pulls = np.cumsum((growth[1:] - growth[:-1])[:, None] * xi_mid, axis=0)
    c_grid = (c[None, :] + np.vstack([np.zeros(2), pulls])) / growth[:, None]
    c_ref = c_grid[sample]
    xi_ref = xi_at(times)
    return c_ref, omega * (xi_ref - c_ref), xi_ref
