"""Contact constraints for the whole-body QP: friction pyramids, normal-force bounds and, for flat
soles, centre-of-pressure limits. Rows are returned as (C, lower, upper) on one wrench block."""
from __future__ import annotations

import numpy as np

INF = 1e10


def point_contact_rows(mu: float, fz_min: float, fz_max: float):
    """|fx|, |fy| <= mu fz and fz_min <= fz <= fz_max on f = (fx, fy, fz), world axes (flat ground)."""
    C = np.array([[1.0, 0, -mu], [-1.0, 0, -mu], [0, 1.0, -mu], [0, -1.0, -mu], [0, 0, 1.0]])
    lower = np.array([-INF, -INF, -INF, -INF, fz_min])
    upper = np.array([0.0, 0.0, 0.0, 0.0, fz_max])
    return C, lower, upper


def flat_contact_rows(mu: float, fz_min: float, fz_max: float, sole_rotation: np.ndarray,
                      toe: float, heel: float, half_width: float, mu_z: float):
    """Point-contact rows on the force plus CoP rows on the moment (about the sole centre, world
    axes) in the sole's own axes: -toe fz <= My <= heel fz, |Mx| <= half_width fz, |Mz| <= mu_z fz."""
    Cf, lf, uf = point_contact_rows(mu, fz_min, fz_max)
    ex, ey, ez = sole_rotation[:, 0], sole_rotation[:, 1], sole_rotation[:, 2]
    rows = []
    for axis, up, down in ((ey, heel, toe), (ex, half_width, half_width), (ez, mu_z, mu_z)):
        rows.append(np.r_[0, 0, -up, axis])       #  m.axis - up fz <= 0
        rows.append(np.r_[0, 0, -down, -axis])    # -m.axis - down fz <= 0
    C = np.zeros((5 + len(rows), 6))
    C[:5, :3] = Cf
    C[5:] = np.array(rows)
    lower = np.r_[lf, np.full(len(rows), -INF)]
    upper = np.r_[uf, np.zeros(len(rows))]
    return C, lower, upper
