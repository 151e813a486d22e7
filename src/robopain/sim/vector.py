"""Batched vector envs: several worlds per worker process, observations in shared memory.

Gymnasium's ``AsyncVectorEnv`` runs one env per process and pays a pipe round trip and
an ``info`` merge per env and step; on a machine with few cores that costs more than the
parallelism gains. :class:`BatchedVectorEnv` gives each of ``workers`` processes a
contiguous block of the worlds: the main process sends each worker its block's actions in
one message, the worker steps its worlds one after another and writes their observations,
rewards, flags and ``info`` values straight into shared memory (no image and, after the
first step, no ``info`` is pickled on a step: :mod:`robopain.sim.step_results`), and
replies with only what did not fit there. Which ``info`` keys cross from the worlds is
the caller's choice (:func:`make_vec`'s ``info_keys``; default all). ``workers=0`` steps
every world in the calling process.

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
import os
import select
import time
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
)

from robopain.sim.step_results import InfoLayout, StepResults

EnvFactory = Callable[[], gym.Env]
POLL_SECONDS = 0.2
"""How often a main process waiting for a worker checks that the worker is still alive (s)."""
SPIN_SECONDS = 0.002
"""How long a process waiting for the other side's next message polls for it without
sleeping (s), before it blocks, where every process of the pool has a CPU of its own
(:func:`spin_seconds`). A step's answer comes within this, and a process that sleeps
between steps pays the wake-up of its CPU on every one (tens to hundreds of microseconds
on a virtual machine); a longer pause (a learner's update) costs at most this much CPU time."""


def spin_seconds(processes: int) -> float:
    """``SPIN_SECONDS`` where this process may run on at least ``processes`` CPUs, else 0 (a
    process polling on a CPU that another of the pool needs would only delay it)."""
    return SPIN_SECONDS if len(os.sched_getaffinity(0)) >= processes else 0.0


def _poller(pipe) -> select.poll:
    """A poll object on ``pipe``'s end, made once: one system call per look, where
    ``Connection.poll(0)`` builds a selector on every call (about ten times the cost)."""
    poller = select.poll()
    poller.register(pipe.fileno(), select.POLLIN)
    return poller


def _arrives_within(poller: select.poll, seconds: float) -> bool:
    """True if the pipe of ``poller`` (:func:`_poller`) has a message (or has closed),
    looked at without sleeping for up to ``seconds``."""
    end = time.perf_counter() + seconds
    while True:
        if poller.poll(0):
            return True
        if time.perf_counter() >= end:
            return False


class WorkerError(RuntimeError):
    """A worker process of a batched vector env died or raised; the message says which worlds."""


LooseStep = tuple[dict[str, Any] | None, Any, dict[str, Any] | None]
"""What of one world's step crossed through the pipe: ``(info, final observation, reset
info)``; ``info`` where it did not fit the shared layout (else None), the last two where the
world's episode ended and it was reset in the same step (``SAME_STEP``), else None."""


class _Worlds:
    """A block of worlds stepped one after another in one process, their observations written
    into the shared batch of ``batch_size`` worlds at ``first + k``, and their rewards, flags
    and ``info`` into ``results`` at the same row. ``same_step``: an ending episode is reset
    in the step that ends it (else at the next step, whose action it ignores)."""

    def __init__(
        self,
        factories: Sequence[EnvFactory],
        first: int,
        batch_size: int,
        shared: Any,
        results: StepResults,
        space: gym.Space,
        same_step: bool,
        info_keys: Collection[str] | None,
    ) -> None:
        self.envs = [factory() for factory in factories]
        self.first, self.same_step, self.results = first, same_step, results
        self.batch = read_from_shared_memory(space, shared, batch_size)  # views, made once
        self.info_keys = None if info_keys is None else frozenset(info_keys)
        self.ended = [False] * len(self.envs)

    def _info(self, info: dict[str, Any]) -> dict[str, Any]:
        return info if self.info_keys is None else {k: v for k, v in info.items() if k in self.info_keys}

    def _write(self, k: int, observation: Any) -> None:
        _copy_into(self.batch, self.first + k, observation)

    def reset(self, seeds: Sequence[int | None], options: Sequence[dict | None]) -> list[dict[str, Any]]:
        infos = []
        for k, (env, seed, option) in enumerate(zip(self.envs, seeds, options, strict=True)):
            observation, info = env.reset(seed=seed, options=option)
            self._write(k, observation)
            infos.append(self._info(info))
            self.ended[k] = False
        return infos

    def step(self, actions: Sequence[Any]) -> dict[int, LooseStep]:
        """One step of every world: observations, rewards, flags and (where it fits the
        layout) ``info`` into shared memory; returns the :data:`LooseStep` of each world
        (by its index in the batch) for which something had to cross through the pipe.
        With ``same_step`` an ending episode is reset in this step; without, the world's next
        step resets it instead (reward 0, its reset ``info``)."""
        loose: dict[int, LooseStep] = {}
        results = self.results
        for k, (env, action) in enumerate(zip(self.envs, actions, strict=True)):
            i = self.first + k
            if self.ended[k]:  # NEXT_STEP: this step resets the world and ignores its action
                observation, info = env.reset()
                self.ended[k] = False
                self._write(k, observation)
                info = self._info(info)
                if not results.write(i, 0.0, False, False, info):
                    loose[i] = (info, None, None)
                continue
            observation, reward, terminated, truncated, info = env.step(action)
            info = self._info(info)
            final, reset_info = None, None
            if terminated or truncated:
                if self.same_step:
                    final = observation
                    observation, reset_info = env.reset()
                    reset_info = self._info(reset_info)
                else:
                    self.ended[k] = True
            self._write(k, observation)
            fitted = results.write(i, float(reward), bool(terminated), bool(truncated), info)
            if not fitted or final is not None:
                loose[i] = (None if fitted else info, final, reset_info)
        return loose

    def use_layout(self, layout: InfoLayout) -> bool:
        return self.results.use_layout(layout)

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


def _copy_into(batch: Any, index: int, observation: Any) -> None:
    """One world's ``observation`` into the views of the shared batch (:func:`read_from_shared_memory`'s
    layout: arrays with the world first, in dicts and tuples as the space nests them) at ``index``."""
    if isinstance(batch, dict):
        for key, views in batch.items():
            _copy_into(views, index, observation[key])
    elif isinstance(batch, tuple):
        for views, item in zip(batch, observation, strict=True):
            _copy_into(views, index, item)
    else:
        batch[index] = observation


def _serve(
    pipe,
    parent_pipe,
    factories: CloudpickleWrapper,
    first,
    batch_size,
    shared,
    results,
    space,
    same_step,
    info_keys,
    spin,
) -> None:
    """A worker process: builds its worlds, then answers ``(command, data)`` messages with
    ``(True, result)``, or ``(False, traceback)`` and exits."""
    parent_pipe.close()
    try:
        worlds = _Worlds(factories.fn, first, batch_size, shared, results, space, same_step, info_keys)
        pipe.send((True, None))
        poller = _poller(pipe)
        while True:
            _arrives_within(poller, spin)
            command, data = pipe.recv()  # blocks if nothing came; the main process's exit raises EOFError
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
    """The worlds, in contiguous blocks, and the processes that step them; their observations
    in one shared batch (``shared``), their rewards, flags and ``info`` values in
    ``results`` (:class:`robopain.sim.step_results.StepResults`). Both vector-env faces
    (:class:`BatchedVectorEnv`, :class:`robopain.rl.batched_vec_env.BatchedVecEnv`) run on one.

    The ``info`` layout is learnt from the first step: where every world's ``info`` has the
    same keys and types of value (:class:`robopain.sim.step_results.InfoLayout`), every
    process writes later ones into ``results``; an ``info`` that does not fit still comes
    through the pipe (:meth:`step`).

    With ``step_here`` the calling process holds the first block and steps it while the
    workers step theirs (on a machine with few cores it would otherwise sit waiting); a
    step then costs one message to and from each worker. ``workers=0``: every world here.

    Args:
        factories: one picklable factory per world.
        workers: worker processes (0: none).
        space: one world's observation space.
        same_step: reset an ending episode in the step that ends it (else at the next step).
        info_keys: the ``info`` keys that cross from the worlds (None: all).
        context: the multiprocessing start method of the workers.
        step_here: the calling process steps a block of its own too.
    """

    def __init__(
        self,
        factories: Sequence[EnvFactory],
        workers: int,
        space: gym.Space,
        same_step: bool,
        info_keys: Collection[str] | None,
        context: str,
        step_here: bool = True,
    ) -> None:
        n = len(factories)
        here = step_here or workers == 0
        blocks = max(1, min(workers + int(here), n))
        bounds = np.linspace(0, n, blocks + 1).round().astype(int)
        self.blocks = [(int(a), int(b)) for a, b in zip(bounds[:-1], bounds[1:], strict=True)]
        ctx = multiprocessing.get_context(context if workers else None)
        self.shared = create_shared_memory(space, n=n, ctx=ctx)
        self.results = StepResults(n, ctx)
        self._layout_learnt = False
        self.spin = spin_seconds(len(self.blocks) - int(here) + 1) if workers else 0.0  # the workers and this one
        self.local: _Worlds | None = None
        self.remote: dict[int, tuple[Any, Any]] = {}  # block -> (pipe, process)
        self._pollers: dict[int, select.poll] = {}  # block -> a poll object on its pipe
        if here:
            a, b = self.blocks[0]
            self.local = _Worlds(factories[a:b], a, n, self.shared, self.results, space, same_step, info_keys)
        for w in range(int(here), len(self.blocks)):
            a, b = self.blocks[w]
            parent, child = ctx.Pipe()
            block = CloudpickleWrapper(list(factories[a:b]))
            args = (child, parent, block, a, n, self.shared, self.results, space, same_step, info_keys, self.spin)
            process = ctx.Process(target=_serve, args=args, name=f"robopain-worlds-{a}-{b - 1}", daemon=True)
            process.start()
            child.close()
            self.remote[w] = (parent, process)
            self._pollers[w] = _poller(parent)
        for w in self.remote:
            self._receive(w)  # each worker has built its worlds

    @property
    def processes(self) -> list[Any]:
        """The worker processes, block by block."""
        return [process for _, process in self.remote.values()]

    def _what(self, w: int) -> str:
        (a, b), process = self.blocks[w], self.remote[w][1]
        return f"worker {w} (worlds {a}-{b - 1}, pid {process.pid})"

    def _send(self, w: int, command: str, data: tuple) -> None:
        try:
            self.remote[w][0].send((command, data))
        except (ConnectionError, OSError) as error:
            raise WorkerError(f"{self._what(w)} is gone ({error}); close this vector env and make a new one") from error

    def _receive(self, w: int) -> Any:
        (pipe, process), what = self.remote[w], self._what(w)
        try:
            arrived = _arrives_within(self._pollers[w], self.spin)
            while not arrived and not pipe.poll(POLL_SECONDS):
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

    def _on_blocks(self, command: str, arguments: dict[int, tuple]) -> dict[int, Any]:
        """``command(*arguments[w])`` on each block ``w`` named: the workers' sent first, this
        process's stepped while they work, then the workers' answers collected."""
        for w, data in arguments.items():
            if w in self.remote:
                self._send(w, command, data)
        results = {}
        if self.local is not None and 0 in arguments:
            results[0] = getattr(self.local, command)(*arguments[0])
        for w in arguments:
            if w in self.remote:
                results[w] = self._receive(w)
        return results

    def run(self, command: str, per_block: Sequence[tuple]) -> list[Any]:
        """``command`` on every block (its arguments ``per_block[w]``); each block's result."""
        results = self._on_blocks(command, dict(enumerate(per_block)))
        return [results[w] for w in range(len(self.blocks))]

    def step(self, actions: Sequence[Any]) -> dict[int, LooseStep]:
        """One step of every world (``actions``: one per world): observations in ``shared``,
        rewards and flags in ``results``, and every ``info`` there too except those of the
        worlds returned (:data:`LooseStep`, by world); :meth:`world_info` gives either."""
        loose: dict[int, LooseStep] = {}
        for block in self.run("step", [(part,) for part in self.split(actions)]):
            loose.update(block)
        if not self._layout_learnt:
            self._learn_layout(loose)
        return loose

    def _learn_layout(self, loose: dict[int, LooseStep]) -> None:
        """After the first step (every ``info`` in ``loose``): lay the ``info`` values out in
        shared memory from now on, where every world's has the same layout."""
        self._layout_learnt = True
        infos = [loose[i][0] for i in range(self.results.n) if i in loose]
        if len(infos) != self.results.n or any(info is None for info in infos):
            return
        layout = InfoLayout.of(infos[0])
        if layout is None or any(InfoLayout.of(info) != layout for info in infos[1:]):
            return
        if self.results.use_layout(layout):  # this process's (and the block it steps)
            self._on_blocks("use_layout", {w: (layout,) for w in self.remote})

    def world_info(self, i: int, loose: dict[int, LooseStep]) -> dict[str, Any]:
        """World ``i``'s ``info`` of the step that returned ``loose``."""
        entry = loose.get(i)
        if entry is None or entry[0] is None:
            return self.results.info(i)
        return entry[0]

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
        targets = dict(self.on(indices))
        results = self._on_blocks(command, {w: (*args, local) for w, local in targets.items()})
        return [item for w in sorted(results) for item in results[w]]

    def set_attr(self, name: str, values: Sequence[Any], indices: Sequence[int]) -> None:
        """Attribute ``name`` of world ``indices[j]`` set to ``values[j]``."""
        by_world = dict(zip(indices, values, strict=True))
        arguments = {
            w: (name, [by_world[self.blocks[w][0] + k] for k in local], local) for w, local in self.on(list(by_world))
        }
        self._on_blocks("set_attr", arguments)

    def close(self) -> None:
        if self.local is not None:
            self.local.close()
        for w, (_, process) in self.remote.items():
            try:
                if process.is_alive():
                    self._send(w, "close", ())
                    self._receive(w)
            except (WorkerError, OSError):
                pass  # already gone: nothing left to close
        for _, process in self.remote.values():
            process.join(timeout=5)
            if process.is_alive():
                process.terminate()
        for pipe, _ in self.remote.values():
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
        workers: worker processes (None: one per CPU core but this process's; 0: none).
        info_keys: the ``info`` keys that cross from the worlds (None: all).
        autoreset_mode: ``NEXT_STEP`` (default) or ``SAME_STEP``.
        copy: return copies of the observations (False: views of the shared batch, valid
            until the next step).
        context: the multiprocessing start method of the workers.
        step_here: this process steps a block of the worlds too, while the workers step theirs.
    """

    def __init__(
        self,
        env_fns: Sequence[EnvFactory],
        workers: int | None = None,
        info_keys: Collection[str] | None = None,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        copy: bool = True,
        context: str = "forkserver",
        step_here: bool = True,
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
        same_step = autoreset_mode == AutoresetMode.SAME_STEP
        space = self.single_observation_space
        self._pool = WorldPool(env_fns, workers, space, same_step, info_keys, context, step_here)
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
        seeds = world_seeds(seed, self.num_envs)
        per_block = [(s, [options] * len(s)) for s in self._pool.split(seeds)]
        infos = [info for block in self._pool.run("reset", per_block) for info in block]
        return self._batch(), self.merged_infos(infos)

    def step(self, actions):
        """One control step of every world (``actions``: one per world, batched)."""
        actions = actions.tolist() if isinstance(actions, np.ndarray) else list(actions)  # cheap to send
        if len(actions) != self.num_envs:
            raise ValueError(f"step needs one action per world ({self.num_envs}), got {len(actions)}")
        pool = self._pool
        loose = pool.step(actions)
        results = pool.results
        rewards, terminations, truncations = results.rewards.copy(), results.terminated.copy(), results.truncated.copy()
        if not loose:
            return self._batch(), rewards, terminations, truncations, results.merged_info()
        infos: list[dict[str, Any]] = []
        for i in range(self.num_envs):
            info = pool.world_info(i, loose)
            if i in loose and loose[i][1] is not None:  # SAME_STEP: Gymnasium's layout of an episode's end
                _, final, reset_info = loose[i]
                info = {"final_info": info, "final_obs": final, **reset_info}
            infos.append(info)
        return self._batch(), rewards, terminations, truncations, self.merged_infos(infos)

    def merged_infos(self, infos: Sequence[dict[str, Any]]) -> dict[str, Any]:
        """The vector ``info`` of the worlds' ``infos`` (world ``i``: ``infos[i]``), laid out as
        Gymnasium's ``VectorEnv._add_info`` lays them out world by world (arrays over the
        worlds and ``_key`` masks). Where every world has the same keys, a key whose values
        are scalars of one type, or arrays of one shape and dtype, is laid out in one call
        (world by world costs a mask and several lookups per key and world, a sizeable part of
        a state-only batched step); any other key, and worlds with different keys, go world
        by world."""
        if any(info.keys() != infos[0].keys() for info in infos):
            merged: dict[str, Any] = {}
            for i, info in enumerate(infos):
                merged = self._add_info(merged, info, i)
            return merged
        merged = {}
        for key in infos[0]:
            values = [info[key] for info in infos]
            stacked = _stacked(key, values)
            if stacked is None:
                part: dict[str, Any] = {}
                for i, value in enumerate(values):
                    part = self._add_info(part, {key: value}, i)
                merged.update(part)
            else:
                merged[key], merged[f"_{key}"] = stacked, np.ones(self.num_envs, dtype=np.bool_)
        return merged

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


def _stacked(key: str, values: list[Any]) -> np.ndarray | None:
    """``values`` (one per world) as the array Gymnasium's ``_add_info`` builds for ``key``
    when every world has it: for scalars of one type (``int``, ``float``, ``bool``, NumPy
    numbers) or arrays of one shape and (not object) dtype; None for anything else."""
    first = values[0]
    kind = type(first)
    if key == "final_obs" or any(type(value) is not kind for value in values):
        return None
    if kind in (int, float, bool) or issubclass(kind, np.number):
        return np.array(values, dtype=kind)
    if (
        kind is np.ndarray
        and first.dtype != object
        and all(value.shape == first.shape and value.dtype == first.dtype for value in values)
    ):
        return np.array(values, dtype=first.dtype)
    return None


def worker_count(workers: int | None, num_envs: int) -> int:
    """Worker processes for ``num_envs`` worlds: ``workers``, or (None) one per CPU core but
    the calling process's, which steps a block itself."""
    if workers is None:
        return max(0, min(num_envs, multiprocessing.cpu_count()) - 1)
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 0:
        raise ValueError(f"workers must be an integer >= 0 (0: the worlds step in this process), got {workers!r}")
    return min(workers, num_envs)


def world_seeds(seed: int | Sequence[int | None] | None, n: int) -> list[int | None]:
    """One reset seed per world: ``seed + i`` for an int, the given list, or None each."""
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
