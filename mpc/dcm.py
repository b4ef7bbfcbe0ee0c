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
    steps[1:] the coming ones (world frame); times: sample times from now (ascending, >= 0)."""
    a = np.exp(omega * step_time)
    offsets = dcm_offsets(steps, a)
    feet = np.asarray(support, dtype=float) + np.vstack([np.zeros(2), np.cumsum(steps[1:-1], axis=0)]) \
        if len(steps) > 2 else np.asarray(support, dtype=float)[None, :]
    n_steps = len(offsets)

    def xi_at(t):
        s = elapsed + t
        k = min(int(s // step_time), n_steps - 1)
        return feet[k] + offsets[k] * np.exp(omega * (s - k * step_time))

    times = np.asarray(times, dtype=float)
    c = np.asarray(com, dtype=float)[:2].copy()
    t = 0.0
    c_ref = np.empty((len(times), 2))
    v_ref = np.empty((len(times), 2))
    xi_ref = np.empty((len(times), 2))
    for j, target in enumerate(times):
        while t < target - 1e-12:      # c' = omega (xi - c), exact over each substep for fixed xi
            h = min(substep, target - t)
            xi = xi_at(t + h / 2)
            c = xi + (c - xi) * np.exp(-omega * h)
            t += h
        xi = xi_at(t)
        c_ref[j], xi_ref[j] = c, xi
        v_ref[j] = omega * (xi - c)
    return c_ref, v_ref, xi_ref
