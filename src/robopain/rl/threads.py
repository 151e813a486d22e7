"""Torch threads that leave a vector env's worker processes their CPUs.

While a vector env's workers step their worlds, a learner's own torch threads (the
policy's forward pass, the pain reward's detector) run beside them. Torch's threads wait
for work by spinning, as the batched env's workers wait for their next step by polling
(:data:`robopain.sim.vector.SPIN_SECONDS`): with more threads and processes than CPUs,
each takes CPU time the others need: on 2 cores, a batched env with the detector's pain
reward on 2 torch threads steps slower than the same envs in this process alone
(``benchmarks/rl_throughput.py`` measures both, and the learners end to end).

:func:`threads_beside_workers` is how many threads this process can use while the workers
step (the CPUs they leave, at least one); :class:`WorkerAwareThreads` gives an SB3 learner
that many while it collects a rollout and its full count back while it trains (when the
workers wait); :func:`torch_threads` sets a count for a block of code.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager

import torch
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env import SubprocVecEnv, VecEnv, VecEnvWrapper


def env_worker_processes(venv: VecEnv) -> int:
    """Worker processes that step ``venv``'s envs (0: they step in this process), looked up
    through SB3 wrappers: a :class:`robopain.rl.batched_vec_env.BatchedVecEnv`'s workers, a
    ``SubprocVecEnv``'s one process per env."""
    while isinstance(venv, VecEnvWrapper):
        venv = venv.venv
    if isinstance(venv, SubprocVecEnv):
        return len(venv.processes)
    workers = getattr(venv, "workers", 0)  # BatchedVecEnv (imported by name only: no cycle, no cost)
    return workers if isinstance(workers, int) else 0


def available_cpus() -> int:
    """CPUs this process may run on."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


def threads_beside_workers(venv: VecEnv, threads: int | None = None) -> int:
    """Torch threads for this process while ``venv``'s workers step: ``threads`` (default:
    torch's count now), at most the CPUs the workers leave, and at least one."""
    threads = torch.get_num_threads() if threads is None else threads
    return max(1, min(threads, available_cpus() - env_worker_processes(venv)))


@contextmanager
def torch_threads(threads: int) -> Iterator[None]:
    """Torch uses ``threads`` threads inside the block, and its count before after it."""
    before = torch.get_num_threads()
    if threads != before:
        torch.set_num_threads(threads)
    try:
        yield
    finally:
        if threads != before:
            torch.set_num_threads(before)


class WorkerAwareThreads(BaseCallback):
    """An SB3 learner's torch threads: :func:`threads_beside_workers` of its env while it
    collects a rollout, and the count it started with while it trains and after."""

    def __init__(self) -> None:
        super().__init__()
        self._train_threads = torch.get_num_threads()
        self._rollout_threads = self._train_threads

    def _on_training_start(self) -> None:
        self._train_threads = torch.get_num_threads()
        self._rollout_threads = threads_beside_workers(self.training_env, self._train_threads)

    def _on_rollout_start(self) -> None:
        torch.set_num_threads(self._rollout_threads)

    def _on_rollout_end(self) -> None:
        torch.set_num_threads(self._train_threads)

    def _on_training_end(self) -> None:
        torch.set_num_threads(self._train_threads)

    def _on_step(self) -> bool:
        return True
