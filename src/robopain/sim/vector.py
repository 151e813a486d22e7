"""Batched vector envs: several worlds per worker process, observations in shared memory.

Gymnasium's ``AsyncVectorEnv`` runs one env per process and pays a pipe round trip and
an ``info`` merge per env and step; on a machine with few cores that costs more than the
parallelism gains. :class:`BatchedVectorEnv` gives each of ``workers`` processes a
contiguous block of the worlds: the main process sends each worker its block's actions in
one message, the worker steps its worlds one after another and writes their observations
straight into shared memory (no image is pickled on a step), and replies with the
rewards, flags and the ``info`` keys the caller asked for (:func:`make_vec`'s
``info_keys``; default all). ``workers=0`` steps every world in the calling process.

Two faces, over the same workers:

* :class:`BatchedVectorEnv` is a Gymnasium ``VectorEnv`` (autoreset ``NEXT_STEP``, as
  Gymnasium's vector envs default to, or ``SAME_STEP``; ``info`` arrays with ``_key``
  masks, as ``AsyncVectorEnv`` gives);
* :class:`robopain.rl.batched_vec_env.BatchedVecEnv` is a Stable-Baselines3 ``VecEnv``
  (in the RL layer, so that ``import robopain.sim`` loads no SB3), for any SB3 learner.

Seeding and the worlds' episodes are those of ``N`` plain envs made by the same factories
and reset with the same seeds (tested). A worker that dies (killed, out of memory) is
reported as :class:`WorkerError` naming its worlds and exit code, never waited on forever.
Workers start with ``forkserver`` (safe after this process has made a GL context).
"""

from __future__ import annotations

import multiprocessing
import traceback
from collections.abc import Callable, Collection, Sequence
from copy import deepcopy
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import (
    CloudpickleWrapper,
    batch_space,
    create_shared_memory,
    read_from_shared_memory,
    write_to_shared_memory,
)

EnvFactory = Callable[[], gym.Env]
POLL_SECONDS = 0.2
"""How often a main process waiting for a worker checks that the worker is still alive (s)."""


class WorkerError(RuntimeError):
    """A worker process of a batched vector env died or raised; the message says which worlds."""


class _Worlds:
    """A block of worlds stepped one after another in one process, their observations written
    into the shared batch at ``first + k``. ``same_step``: an ending episode is reset in the
    step that ends it (else at the next step, whose action it ignores)."""

    def __init__(
        self,
        factories: Sequence[EnvFactory],
        first: int,
        shared: Any,
        space: gym.Space,
        same_step: bool,
        info_keys: Collection[str] | None,
    ) -> None:
        self.envs = [factory() for factory in factories]
        self.first, self.shared, self.space, self.same_step = first, shared, space, same_step
        self.info_keys = None if info_keys is None else frozenset(info_keys)
        self.ended = [False] * len(self.envs)

    def _info(self, info: dict[str, Any]) -> dict[str, Any]:
        return info if self.info_keys is None else {k: v for k, v in info.items() if k in self.info_keys}

    def _write(self, k: int, observation: Any) -> None:
        write_to_shared_memory(self.space, self.first + k, observation, self.shared)

    def reset(self, seeds: Sequence[int | None], options: Sequence[dict | None]) -> list[dict[str, Any]]:
        infos = []
        for k, (env, seed, option) in enumerate(zip(self.envs, seeds, options, strict=True)):
            observation, info = env.reset(seed=seed, options=option)
            self._write(k, observation)
            infos.append(self._info(info))
            self.ended[k] = False
        return infos

    def step(self, actions: Sequence[Any]) -> list[tuple]:
        """Per world: ``(reward, terminated, truncated, info, final observation or None,
        reset info or None)``; the final observation and reset info are set when the world
        was reset in this step (``same_step``) or by this step (``NEXT_STEP``)."""
        out = []
        for k, (env, action) in enumerate(zip(self.envs, actions, strict=True)):
            if self.ended[k]:  # NEXT_STEP: this step resets the world and ignores its action
                observation, info = env.reset()
                self.ended[k] = False
                self._write(k, observation)
                out.append((0.0, False, False, self._info(info), None, None))
                continue
            observation, reward, terminated, truncated, info = env.step(action)
            final, reset_info = None, None
            if terminated or truncated:
                if self.same_step:
                    final = observation
                    observation, reset_info = env.reset()
                    reset_info = self._info(reset_info)
                else:
                    self.ended[k] = True
            self._write(k, observation)
            out.append((float(reward), bool(terminated), bool(truncated), self._info(info), final, reset_info))
        return out

    def call(self, name: str, args: tuple, kwargs: dict, indices: Sequence[int]) -> list[Any]:
        results = []
        for k in indices:
            attribute = self.envs[k].get_wrapper_attr(name)
            results.append(attribute(*args, **kwargs) if callable(attribute) else attribute)
        return results

    def set_attr(self, name: str, values: Sequence[Any], indices: Sequence[int]) -> None:
        for k, value in zip(indices, values, strict=True):
            self.envs[k].set_wrapper_attr(name, value)

    def is_wrapped(self, wrapper: type[gym.Wrapper], indices: Sequence[int]) -> list[bool]:
        out = []
        for k in indices:
            env, found = self.envs[k], False
            while isinstance(env, gym.Wrapper) and not found:
                found, env = isinstance(env, wrapper), env.env
            out.append(found)
        return out

    def close(self) -> None:
        for env in self.envs:
            env.close()


def _serve(pipe, parent_pipe, factories: CloudpickleWrapper, first, shared, space, same_step, info_keys) -> None:
    """A worker process: builds its worlds, then answers ``(command, data)`` messages with
    ``(True, result)``, or ``(False, traceback)`` and exits."""
    parent_pipe.close()
    try:
        worlds = _Worlds(factories.fn, first, shared, space, same_step, info_keys)
        pipe.send((True, None))
        while True:
            command, data = pipe.recv()
            if command == "close":
                worlds.close()
                pipe.send((True, None))
                return
            pipe.send((True, getattr(worlds, command)(*data)))
    except (KeyboardInterrupt, EOFError):
        return
    except Exception:  # noqa: BLE001 - every error goes back to the main process, with its traceback
        pipe.send((False, traceback.format_exc()))


class WorldPool:
    """The worlds, in contiguous blocks: in this process (``workers=0``) or one block per worker
    process; their observations in one shared batch (``shared``). Both vector-env faces
    (:class:`BatchedVectorEnv`, :class:`robopain.rl.batched_vec_env.BatchedVecEnv`) run on one.

    Args:
        factories: one picklable factory per world.
        workers: worker processes (0: none).
        space: one world's observation space.
        same_step: reset an ending episode in the step that ends it (else at the next step).
        info_keys: the ``info`` keys that cross from the worlds (None: all).
        context: the multiprocessing start method of the workers.
    """

    def __init__(
        self,
        factories: Sequence[EnvFactory],
        workers: int,
        space: gym.Space,
        same_step: bool,
        info_keys: Collection[str] | None,
        context: str,
    ) -> None:
        n = len(factories)
        blocks = max(1, min(workers, n))
        bounds = np.linspace(0, n, blocks + 1).round().astype(int)
        self.blocks = [(int(a), int(b)) for a, b in zip(bounds[:-1], bounds[1:], strict=True)]
        self.local: _Worlds | None = None
        self.pipes, self.processes = [], []
        if workers == 0:
            self.shared = create_shared_memory(space, n=n, ctx=multiprocessing.get_context())
            self.local = _Worlds(factories, 0, self.shared, space, same_step, info_keys)
            self.blocks = [(0, n)]
            return
        ctx = multiprocessing.get_context(context)
        self.shared = create_shared_memory(space, n=n, ctx=ctx)
        for a, b in self.blocks:
            parent, child = ctx.Pipe()
            args = (
                child,
                parent,
                CloudpickleWrapper(list(factories[a:b])),
                a,
                self.shared,
                space,
                same_step,
                info_keys,
            )
            process = ctx.Process(target=_serve, args=args, name=f"robopain-worlds-{a}-{b - 1}", daemon=True)
            process.start()
            child.close()
            self.pipes.append(parent)
            self.processes.append(process)
        for w in range(len(self.blocks)):
            self._receive(w)  # each worker has built its worlds

    def _what(self, w: int) -> str:
        (a, b), process = self.blocks[w], self.processes[w]
        return f"worker {w} (worlds {a}-{b - 1}, pid {process.pid})"

    def _send(self, w: int, command: str, data: tuple) -> None:
        try:
            self.pipes[w].send((command, data))
        except (ConnectionError, OSError) as error:
            raise WorkerError(f"{self._what(w)} is gone ({error}); close this vector env and make a new one") from error

    def _receive(self, w: int) -> Any:
        pipe, process, what = self.pipes[w], self.processes[w], self._what(w)
        try:
            while not pipe.poll(POLL_SECONDS):
                if not process.is_alive():
                    raise WorkerError(
                        f"{what} died (exit code {process.exitcode}: a signal, or out of memory); "
                        "close this vector env and make a new one"
                    )
            ok, payload = pipe.recv()
        except (EOFError, ConnectionError, OSError) as error:
            raise WorkerError(f"{what} is gone ({error}); close this vector env and make a new one") from error
        if not ok:
            raise WorkerError(f"{what} raised:\n{payload}")
        return payload

    def run(self, command: str, per_block: Sequence[tuple]) -> list[Any]:
        """``command`` on every block (its arguments ``per_block[w]``); each block's result."""
        if self.local is not None:
            return [getattr(self.local, command)(*per_block[0])]
        for w, data in enumerate(per_block):
            self._send(w, command, data)
        return [self._receive(w) for w in range(len(self.pipes))]

    def split(self, values: Sequence[Any]) -> list[list[Any]]:
        """``values`` (one per world) in blocks."""
        return [list(values[a:b]) for a, b in self.blocks]

    def on(self, indices: Sequence[int]) -> list[tuple[int, list[int]]]:
        """``(block, local indices)`` of the worlds ``indices``, block by block."""
        out = []
        for w, (a, b) in enumerate(self.blocks):
            local = [i - a for i in indices if a <= i < b]
            if local:
                out.append((w, local))
        return out

    def run_on(self, command: str, indices: Sequence[int], *args: Any) -> list[Any]:
        """``command(*args, local indices)`` on the blocks holding ``indices``; results in world order."""
        if self.local is not None:
            return getattr(self.local, command)(*args, list(indices))
        targets = self.on(indices)
        for w, local in targets:
            self._send(w, command, (*args, local))
        results: list[Any] = []
        for w, _ in targets:
            results += self._receive(w)
        return results

    def set_attr(self, name: str, values: Sequence[Any], indices: Sequence[int]) -> None:
        """Attribute ``name`` of world ``indices[j]`` set to ``values[j]``."""
        by_world = dict(zip(indices, values, strict=True))
        if self.local is not None:
            self.local.set_attr(name, list(by_world.values()), list(by_world))
            return
        targets = self.on(list(by_world))
        for w, local in targets:
            a = self.blocks[w][0]
            self._send(w, "set_attr", (name, [by_world[a + k] for k in local], local))
        for w, _ in targets:
            self._receive(w)

    def close(self) -> None:
        if self.local is not None:
            self.local.close()
            return
        for w in range(len(self.pipes)):
            try:
                if self.processes[w].is_alive():
                    self._send(w, "close", ())
                    self._receive(w)
            except (WorkerError, OSError):
                pass  # already gone: nothing left to close
        for process in self.processes:
            process.join(timeout=5)
            if process.is_alive():
                process.terminate()
        for pipe in self.pipes:
            pipe.close()


def env_spaces(factory: EnvFactory) -> tuple[gym.Space, gym.Space, dict[str, Any], str | None]:
    """``(observation space, action space, metadata, render mode)`` of the env ``factory`` makes."""
    env = factory()
    try:
        return env.observation_space, env.action_space, dict(env.metadata), env.render_mode
    finally:
        env.close()


class BatchedVectorEnv(VectorEnv):
    """A Gymnasium ``VectorEnv`` of the worlds ``env_fns`` make, stepped in ``workers``
    processes (0: in this one) in contiguous blocks; see the module docstring.

    Args:
        env_fns: one picklable factory per world (they must all make the same spaces).
        workers: worker processes (None: one per CPU core, at most one per world; 0: none).
        info_keys: the ``info`` keys that cross from the worlds (None: all).
        autoreset_mode: ``NEXT_STEP`` (default) or ``SAME_STEP``.
        copy: return copies of the observations (False: views of the shared batch, valid
            until the next step).
        context: the multiprocessing start method of the workers.
    """

    def __init__(
        self,
        env_fns: Sequence[EnvFactory],
        workers: int | None = None,
        info_keys: Collection[str] | None = None,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        copy: bool = True,
        context: str = "forkserver",
    ) -> None:
        if not env_fns:
            raise ValueError("a vector env needs at least one env factory")
        autoreset_mode = AutoresetMode(autoreset_mode)
        if autoreset_mode not in (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP):
            raise ValueError(f"autoreset_mode must be NEXT_STEP or SAME_STEP, got {autoreset_mode}")
        workers = worker_count(workers, len(env_fns))
        self.num_envs = len(env_fns)
        self.single_observation_space, self.single_action_space, env_metadata, self.render_mode = env_spaces(env_fns[0])
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.metadata = {**env_metadata, "autoreset_mode": autoreset_mode}
        self.autoreset_mode = autoreset_mode
        self.copy = copy
        self.closed = False
        self._pool = WorldPool(
            env_fns, workers, self.single_observation_space, autoreset_mode == AutoresetMode.SAME_STEP, info_keys,
            context,
        )  # fmt: skip
        self._observations = read_from_shared_memory(self.single_observation_space, self._pool.shared, self.num_envs)

    @property
    def workers(self) -> int:
        """Worker processes (0: the worlds step in this process)."""
        return len(self._pool.processes)

    def _batch(self) -> Any:
        return deepcopy(self._observations) if self.copy else self._observations

    def reset(self, *, seed: int | Sequence[int | None] | None = None, options: dict | None = None):
        """Reset every world: ``seed`` an int (world ``i`` gets ``seed + i``), one seed per
        world, or None."""
        seeds = _seeds(seed, self.num_envs)
        per_block = [(s, [options] * len(s)) for s in self._pool.split(seeds)]
        infos: dict[str, Any] = {}
        for (a, _), block in zip(self._pool.blocks, self._pool.run("reset", per_block), strict=True):
            for k, info in enumerate(block):
                infos = self._add_info(infos, info, a + k)
        return self._batch(), infos

    def step(self, actions):
        """One control step of every world (``actions``: one per world, batched)."""
        actions = list(actions)
        if len(actions) != self.num_envs:
            raise ValueError(f"step needs one action per world ({self.num_envs}), got {len(actions)}")
        results = self._pool.run("step", [(block,) for block in self._pool.split(actions)])
        rewards = np.zeros(self.num_envs)
        terminations = np.zeros(self.num_envs, dtype=bool)
        truncations = np.zeros(self.num_envs, dtype=bool)
        infos: dict[str, Any] = {}
        for (a, _), block in zip(self._pool.blocks, results, strict=True):
            for k, (reward, terminated, truncated, info, final, reset_info) in enumerate(block):
                i = a + k
                rewards[i], terminations[i], truncations[i] = reward, terminated, truncated
                if final is not None:  # SAME_STEP: Gymnasium's layout of an episode's end
                    info = {"final_info": info, "final_obs": final, **reset_info}
                infos = self._add_info(infos, info, i)
        return self._batch(), rewards, terminations, truncations, infos

    def call(self, name: str, *args: Any, **kwargs: Any) -> tuple[Any, ...]:
        """``name(*args, **kwargs)`` (or attribute ``name``) of every world."""
        return tuple(self._pool.run_on("call", range(self.num_envs), name, args, kwargs))

    def get_attr(self, name: str) -> tuple[Any, ...]:
        return self.call(name)

    def set_attr(self, name: str, values: Any | Sequence[Any]) -> None:
        if not isinstance(values, (list, tuple)):
            values = [values] * self.num_envs
        if len(values) != self.num_envs:
            raise ValueError(f"set_attr needs one value per world ({self.num_envs}), got {len(values)}")
        self._pool.set_attr(name, list(values), range(self.num_envs))

    def close_extras(self, **kwargs: Any) -> None:
        self._pool.close()


def worker_count(workers: int | None, num_envs: int) -> int:
    """Worker processes for ``num_envs`` worlds: ``workers`` (at most one per world), or one per CPU core."""
    if workers is None:
        return min(num_envs, multiprocessing.cpu_count())
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 0:
        raise ValueError(f"workers must be an integer >= 0 (0: the worlds step in this process), got {workers!r}")
    return min(workers, num_envs)


def _seeds(seed: int | Sequence[int | None] | None, n: int) -> list[int | None]:
    if seed is None:
        return [None] * n
    if isinstance(seed, (int, np.integer)):
        return [int(seed) + i for i in range(n)]
    seeds = list(seed)
    if len(seeds) != n:
        raise ValueError(f"reset needs one seed per world ({n}), got {len(seeds)}")
    return seeds


def make_vec(
    env_id: str | EnvFactory,
    num_envs: int,
    workers: int | None = None,
    info_keys: Collection[str] | None = None,
    **env_kwargs: Any,
) -> BatchedVectorEnv:
    """``num_envs`` worlds of ``env_id`` (a registered id, made with ``gym.make(env_id,
    **env_kwargs)``, or a picklable factory) as one :class:`BatchedVectorEnv`; ``workers``
    and ``info_keys`` as it takes them."""
    if isinstance(num_envs, bool) or not isinstance(num_envs, int) or num_envs < 1:
        raise ValueError(f"num_envs must be an integer >= 1, got {num_envs!r}")
    if isinstance(env_id, str):
        if env_id not in gym.registry:
            raise ValueError(f"unknown env id {env_id!r}; robopain's are {', '.join(_robopain_ids())}")
        factory: EnvFactory = _Registered(env_id, env_kwargs)
    elif env_kwargs:
        raise ValueError("env_kwargs go with a registered env id; a factory takes its own arguments")
    else:
        factory = env_id
    return BatchedVectorEnv([factory] * num_envs, workers, info_keys)


class _Registered:
    """``gym.make(env_id, **kwargs)``, picklable."""

    def __init__(self, env_id: str, kwargs: dict[str, Any]) -> None:
        self.env_id, self.kwargs = env_id, kwargs

    def __call__(self) -> gym.Env:
        return gym.make(self.env_id, **self.kwargs)


def _robopain_ids() -> list[str]:
    return sorted(env_id for env_id in gym.registry if env_id.startswith("robopain/"))
