"""MuJoCo: the Simulator (joint law, terrains, pushes, contacts, falls), rendering, and the gymnasium
environments for residual and pure-RL training (`make`, ids stridelab/<Robot>-<Mode>-v0), and
`LocomotionVectorEnv`, many of them stepped together in one process."""
from .locomotion_env import EnvConfig, LocomotionEnv
from .registry import ROBOT_IDS, env_ids, make, make_vector, register_all
from .simulator import Simulator
from .terrain import TERRAIN_KINDS, Terrain
from .vector_env import LocomotionVectorEnv

register_all()

__all__ = ["EnvConfig", "LocomotionEnv", "LocomotionVectorEnv", "ROBOT_IDS", "Simulator", "TERRAIN_KINDS", "Terrain", "env_ids", "make",
           "make_vector", "register_all"]
