"""`make(robot, mode, **config)` and the gymnasium ids, one per robot and mode.

    env = make("littledog", "residual")                       # a LocomotionEnv
    env = gymnasium.make("stridelab/T1-Direct-v0")            # the same through gymnasium
    envs = make_vector("littledog", "residual", num_envs=2, vectorization="async")

Ids: stridelab/<Robot>-<Residual|Direct>-v0 for LittleDog, JiDog4, JiDog8, T1 (arms retracted),
T1Rested and T1Manip. Keyword arguments are EnvConfig fields (envs/locomotion_env.py).
"""
from __future__ import annotations

import gymnasium as gym

from .locomotion_env import EnvConfig, LocomotionEnv

ROBOT_IDS = {   # gymnasium name -> (robot, variant)
    "LittleDog": ("littledog", None),
    "JiDog4": ("jidog4", None),
    "JiDog8": ("jidog8", None),
    "T1": ("t1", "retracted"),
    "T1Rested": ("t1", "rested"),
    "T1Manip": ("t1_manip", None),
}


def make(robot: str = "littledog", mode: str = "residual", **config) -> LocomotionEnv:
    return LocomotionEnv(EnvConfig.from_dict({"robot": robot, "mode": mode, **config}))


def _make_from_id(robot: str, variant, mode: str, render_mode=None, **config) -> LocomotionEnv:
    return LocomotionEnv(EnvConfig.from_dict({"robot": robot, "variant": variant, "mode": mode, **config}),
                         render_mode=render_mode)


def env_ids() -> list[str]:
    return [f"stridelab/{name}-{mode.capitalize()}-v0" for name in ROBOT_IDS for mode in ("residual", "direct")]


def register_all() -> None:
    for name, (robot, variant) in ROBOT_IDS.items():
        for mode in ("residual", "direct"):
            env_id = f"stridelab/{name}-{mode.capitalize()}-v0"
            if env_id not in gym.registry:
                gym.register(env_id, entry_point=_make_from_id, disable_env_checker=True,
                             kwargs={"robot": robot, "variant": variant, "mode": mode})


def make_vector(robot: str, mode: str, num_envs: int = 2, vectorization: str = "sync", **config) -> gym.vector.VectorEnv:
    """`num_envs` copies in one process ("sync": stepped together, envs/vector_env.py) or one
    worker process each ("async")."""
    fns = [lambda: make(robot, mode, **config) for _ in range(num_envs)]
    if vectorization == "async":
        return gym.vector.AsyncVectorEnv(fns, context="fork")
    from .vector_env import LocomotionVectorEnv
    return LocomotionVectorEnv(fns)
