"""Controllers that compose the layers: reference (MPC + WBC), policy, residual (issues 3-5)."""
