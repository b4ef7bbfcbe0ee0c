"""A small dense QP solver for the whole-body QP (the readable reference of active_set_qp.hpp,
which the compiled core runs; tests/test_wbc_native.py holds the two and DAQP to one answer).

    min 1/2 x'Hx + g'x   s.t.   lo <= C x <= up      (rows with eq[i]: C_i x = lo_i = up_i)

H is positive definite (the QP's regularisation makes it so). With H = L L' and B = L^-1 C',
holding a working set W of rows at their bounds b_W gives, from H x + g + C_W' lambda = 0,

    x = -L^-T (z + B_W lambda),   z = L^-1 g,   (B_W' B_W) lambda = -(b_W + B_W' z)

and every row's value C x = -B'(z + B_W lambda): one triangular solve for B per QP, then each
iteration is a small solve in the rows of W. Each iteration (a primal-dual active-set method)
releases the held row whose multiplier has the wrong sign for its bound, else holds the most
violated free row at the bound it crosses, else stops. Started from the last tick's active set
it nearly always stops at once. An answer is returned only if it meets the KKT conditions
(feasible rows, multipliers of the right sign; stationarity holds by construction), so it is the
QP's unique optimum. A start that holds dependent rows is dropped once for the equalities alone;
anything else (a cycle, dependent rows, H not positive definite) returns None and the caller
solves with DAQP.
"""
from __future__ import annotations

import numpy as np


def solve_active_set(H, g, C, lo, up, eq, active, max_iter: int = 50, primal_tol: float = 1e-9,
                     dual_tol: float = 1e-9):
    """Returns (x, active) at the optimum, or (None, None). `active` (m ints): +1 row held at its
    upper bound, -1 at its lower, 0 free; the starting guess (not modified; None: nothing held)."""
    try:
        L = np.linalg.cholesky(H)
    except np.linalg.LinAlgError:
        return None, None
    B = np.linalg.solve(L, C.T)            # (L triangular; a plain solve keeps this readable)
    z = np.linalg.solve(L, g)
    r = B.T @ z
    eq = np.asarray(eq, dtype=bool)
    active = np.zeros(len(lo), dtype=int) if active is None else np.array(active, dtype=int)
    restarted = False
    for _ in range(max_iter):
        W = np.nonzero(eq | (active != 0))[0]
        bound = np.where(eq[W] | (active[W] < 0), lo[W], up[W])
        if len(W):
            BW = B[:, W]
            GWW = BW.T @ BW
            d = np.abs(np.linalg.eigvalsh(GWW))
            if d.min() <= 1e-12 * max(1.0, d.max()):   # dependent rows: multipliers not unique
                if restarted:
                    return None, None
                restarted = True          # a start that held them: once, from the equalities alone
                active[:] = 0
                continue
            lam = np.linalg.solve(GWW, -(bound + r[W]))
        else:
            lam = np.zeros(0)
        t = z + B[:, W] @ lam          # x = -L^-T t
        Cx = -(B.T @ t)
        signed = np.where(eq[W], np.inf, active[W] * lam)   # >= 0 where the bound binds
        worst = -dual_tol * max(1.0, np.abs(lam).max(initial=0.0))
        if len(W) and signed.min() < worst:
            active[W[int(np.argmin(signed))]] = 0
            continue
        tol = primal_tol * np.maximum(1.0, np.abs(Cx))
        above, below = Cx - up, lo - Cx
        free = ~eq & (active == 0)
        violation = np.maximum(above, below)
        violation = np.where(free & (violation > tol), violation, -np.inf)
        i = int(np.argmax(violation))
        if violation[i] > -np.inf:
            active[i] = 1 if above[i] >= below[i] else -1
            continue
        x = -np.linalg.solve(L.T, t)
        return (x, active) if np.all(np.isfinite(x)) else (None, None)
    return None, None
