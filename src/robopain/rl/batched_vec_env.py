"""The batched vector env's Stable-Baselines3 face: several worlds per worker process.

:class:`BatchedVecEnv` runs on a :class:`robopain.sim.vector.WorldPool` (see
:mod:`robopain.sim.vector`) and behaves as SB3's ``DummyVecEnv`` does: an episode that
ends is reset in the same step, its last observation in ``info["terminal_observation"]``
and ``info["TimeLimit.truncated"]`` set, and the seeds of :meth:`seed` are used at the
next reset. Its episodes are those of a ``DummyVecEnv`` over the same factories (tested).
"""

from __future__ import annotations

from collections.abc import Collection, Sequence
from copy import deepcopy
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector.utils import read_from_shared_memory
from stable_baselines3.common.vec_env import VecEnv
from stable_baselines3.common.vec_env.base_vec_env import VecEnvIndices

from robopain.sim.vector import EnvFactory, WorldPool, env_spaces, worker_count


class BatchedVecEnv(VecEnv):
    """A Stable-Baselines3 ``VecEnv`` of the worlds ``env_fns`` make, stepped in ``workers``
    processes (0: in this one) and, with ``step_here``, in this one too; see the module
    docstring. ``info_keys`` as for :class:`robopain.sim.vector.BatchedVectorEnv` (SB3's own
    ``terminal_observation`` and ``TimeLimit.truncated`` are always given)."""

    def __init__(
        self,
        env_fns: Sequence[EnvFactory],
        workers: int | None = None,
        info_keys: Collection[str] | None = None,
        context: str = "forkserver",
        step_here: bool = True,
    ) -> None:
        if not env_fns:
            raise ValueError("a vector env needs at least one env factory")
        observation_space, action_space, _, render_mode = env_spaces(env_fns[0])
        workers = worker_count(workers, len(env_fns))
        self._pool = WorldPool(env_fns, workers, observation_space, True, info_keys, context, step_here)
        self._render_mode = render_mode
        super().__init__(len(env_fns), observation_space, action_space)
        self._observations = read_from_shared_memory(observation_space, self._pool.shared, self.num_envs)
        self._actions: list[Any] = []

    @property
    def workers(self) -> int:
        """Worker processes (0: the worlds step in this process)."""
        return len(self._pool.processes)

    def _batch(self) -> Any:
        return deepcopy(self._observations)

    def reset(self):
        per_block = [
            (seeds, [options or None for options in block_options])
            for seeds, block_options in zip(self._pool.split(self._seeds), self._pool.split(self._options), strict=True)
        ]
        self.reset_infos = [info for block in self._pool.run("reset", per_block) for info in block]
        self._reset_seeds()
        self._reset_options()
        return self._batch()

    def step_async(self, actions: np.ndarray) -> None:
        if len(actions) != self.num_envs:
            raise ValueError(f"step needs one action per world ({self.num_envs}), got {len(actions)}")
        self._actions = actions.tolist() if isinstance(actions, np.ndarray) else list(actions)

    def step_wait(self):
        pool = self._pool
        loose = pool.step(self._actions)
        results = pool.results
        rewards = results.rewards.astype(np.float32)
        dones = results.terminated | results.truncated
        time_limits = (results.truncated & ~results.terminated).tolist()
        infos: list[dict[str, Any]] = []
        for i in range(self.num_envs):
            info = {**pool.world_info(i, loose), "TimeLimit.truncated": time_limits[i]}
            if i in loose and loose[i][1] is not None:
                _, info["terminal_observation"], self.reset_infos[i] = loose[i]
            infos.append(info)
        return self._batch(), rewards, dones, infos

    def close(self) -> None:
        self._pool.close()

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        if attr_name == "render_mode":  # asked by VecEnv.__init__; every world has the first's
            return [self._render_mode] * len(list(self._get_indices(indices)))
        return self._pool.run_on("call", self._get_indices(indices), attr_name, (), {})

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        indices = list(self._get_indices(indices))
        self._pool.set_attr(attr_name, [value] * len(indices), indices)

    def env_method(self, method_name: str, *method_args, indices: VecEnvIndices = None, **method_kwargs) -> list[Any]:
        return self._pool.run_on("call", self._get_indices(indices), method_name, method_args, method_kwargs)

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None) -> list[bool]:
        return self._pool.run_on("is_wrapped", self._get_indices(indices), wrapper_class)
