"""The contact model the MPC and the whole-body QP share: one set of numbers, so the plan and its
execution never disagree about what the ground can give."""
from __future__ import annotations

from dataclasses import dataclass


@dataclass
class ContactLimits:
    mu: float = 0.4                      # friction pyramid |fx|, |fy| <= mu fz
    # Every stance foot keeps pressing with at least this share of the weight: a planned stance
    # foot left at zero force lifts off early and takes the support polygon with it.
    fz_min_weight_share: float = 0.03
    fz_max_weight_share: float = 1.5     # per foot, as a multiple of the robot's weight
    # flat soles: centre-of-pressure limits from the sole centre, and torsional friction
    toe: float = 0.10
    heel: float = 0.08
    half_width: float = 0.03
    mu_z: float = 0.01

    @classmethod
    def for_spec(cls, spec, margin_share: float = 0.2, **overrides) -> "ContactLimits":
        """Sole limits from the spec's flat feet (their size, inset by `margin_share`)."""
        limits = cls(**overrides)
        flat = [f for f in spec.feet if f.type == "flat"]
        if flat:
            length, width = flat[0].size
            keep = 1.0 - margin_share
            limits.toe = limits.heel = keep * length / 2
            limits.half_width = keep * width / 2
        return limits
