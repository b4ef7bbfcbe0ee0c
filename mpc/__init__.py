"""Gait schedules, footstep planning, swing trajectories and the centroidal MPCs (convex; nonlinear,
whose CasADi model is imported on first use)."""
from .convex_mpc import Contact, ConvexMPC, MPCConfig, MPCSolution
from .footholds import CapturePointPlanner, FootholdPlanner
from .gait import Gait, GaitScheduler, foot_roles, gait_names, make_gait
from .nonlinear_mpc import MPC_KINDS, NonlinearMPC, NonlinearMPCConfig, make_mpc
from .swing import SwingTrajectory

__all__ = ["CapturePointPlanner", "Contact", "ConvexMPC", "FootholdPlanner", "Gait", "GaitScheduler", "MPCConfig", "MPCSolution",
           "MPC_KINDS", "NonlinearMPC", "NonlinearMPCConfig", "SwingTrajectory", "foot_roles", "gait_names", "make_gait",
           "make_mpc"]
