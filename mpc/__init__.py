"""Gait schedules, footstep planning, swing trajectories and the centroidal convex MPC (issue 3)."""
