"""MuJoCo: the Simulator (joint law, terrains, pushes, contacts, falls) and rendering.
Gymnasium environments for residual and pure-RL training arrive with issue 5."""
from .simulator import Simulator
from .terrain import TERRAIN_KINDS, Terrain

__all__ = ["Simulator", "Terrain", "TERRAIN_KINDS"]
