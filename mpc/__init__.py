"""Gait schedules, footstep planning, swing trajectories and the centroidal convex MPC."""
from .convex_mpc import Contact, ConvexMPC, MPCConfig, MPCSolution
from .footholds import CapturePointPlanner, FootholdPlanner
from .gait import Gait, GaitScheduler, foot_roles, gait_names, make_gait
from .swing import SwingTrajectory

__all__ = ["CapturePointPlanner", "Contact", "ConvexMPC", "FootholdPlanner", "Gait", "GaitScheduler", "MPCConfig", "MPCSolution",
           "SwingTrajectory", "foot_roles", "gait_names", "make_gait"]
