"""Many LocomotionEnvs in one process, stepped together: gymnasium's SyncVectorEnv with the numpy
half of every step done once for the whole batch.

A policy step is physics (the controller and MuJoCo, per env) and then bookkeeping: mean velocity,
reward terms, observations (`finish_steps` in envs/locomotion_env.py). On the direct envs that
bookkeeping was most of the Python time, and it costs about as much for 32 envs in numpy as for
one. This class runs each env's physics, then `finish_steps` once over all the envs that stepped.

    envs = LocomotionVectorEnv([lambda: make("littledog", "direct") for _ in range(32)])

Results equal SyncVectorEnv's over the same factories (same seeds, actions, observations, rewards,
autoreset in NEXT_STEP mode, infos): tests/test_vector_env.py checks it. Envs that are wrapped
(gymnasium.make's wrappers), or not all of one config, are stepped one by one as SyncVectorEnv
does. rl/vector.py's BatchedVectorEnv uses this class in each worker when its envs offer it.
"""
from __future__ import annotations

import numpy as np
from gymnasium.vector import AutoresetMode, SyncVectorEnv

from .locomotion_env import LocomotionEnv, advance, finish_steps


class LocomotionVectorEnv(SyncVectorEnv):
    """SyncVectorEnv over LocomotionEnvs; `batched` tells whether steps go through the batch."""

    def __init__(self, env_fns, **kwargs):
        super().__init__(env_fns, **kwargs)
        first = self.envs[0]
        self.batched = (self.autoreset_mode == AutoresetMode.NEXT_STEP
                        and all(type(e) is LocomotionEnv for e in self.envs)
                        and all(e.config == first.config for e in self.envs))

    def step(self, actions):
        if not self.batched:
            return super().step(actions)
        actions = np.clip(np.asarray(actions, dtype=float).reshape(self.num_envs, -1), -1.0, 1.0)
        infos: dict = {}
        reset = np.flatnonzero(self._autoreset_envs)
        stepped = np.flatnonzero(~self._autoreset_envs)
        if not np.all(np.isfinite(actions[stepped])):     # a resetting env's action is not used
            raise ValueError("the action contains NaN or inf")
        obs = self._observations
        for i in reset:                      # NEXT_STEP autoreset: this step only resets
            env_obs, env_info = self.envs[i].reset()
            for key, value in env_obs.items():
                obs[key][i] = value
            self._rewards[i] = 0.0
            self._terminations[i] = self._truncations[i] = False
            infos = self._add_info(infos, env_info, i)
        if len(stepped):
            envs = [self.envs[i] for i in stepped]
            rows = advance(envs, actions[stepped])
            batch_obs, rewards, terminated, truncated, out = finish_steps(envs, actions[stepped], rows)
            for key, value in batch_obs.items():
                obs[key][stepped] = value
            self._rewards[stepped] = rewards
            self._terminations[stepped] = terminated
            self._truncations[stepped] = truncated
            self._add_batch_info(infos, out, stepped)
        self._autoreset_envs = np.logical_or(self._terminations, self._truncations)
        return ({k: v.copy() for k, v in obs.items()} if self.copy else obs, np.copy(self._rewards),
                np.copy(self._terminations), np.copy(self._truncations), infos)

    def _add_batch_info(self, infos: dict, out: dict, rows: np.ndarray) -> None:
        """finish_steps' per-env arrays written into SyncVectorEnv's info layout (key -> array over
        all envs, '_key' -> which envs have it), as `_add_info` would env by env."""
        def put(target: dict, key: str, values: np.ndarray) -> None:
            values = np.asarray(values)
            if key not in target:
                target[key] = np.zeros((self.num_envs,) + values.shape[1:], dtype=values.dtype)
                target["_" + key] = np.zeros(self.num_envs, dtype=bool)
            target[key][rows] = values
            target["_" + key][rows] = True

        put(infos, "vel", out["vel"])
        put(infos, "command", out["command"])
        terms = infos.setdefault("reward_terms", {})
        for name, values in out["reward_terms"].items():
            put(terms, name, values)
        if "_reward_terms" not in infos:
            infos["_reward_terms"] = np.zeros(self.num_envs, dtype=bool)
        infos["_reward_terms"][rows] = True
        put(infos, "fell", out["fell"])
        for k, fault in zip(rows, out["fault"]):
            if fault is not None:
                infos = self._add_info(infos, {"fault": fault}, int(k))
