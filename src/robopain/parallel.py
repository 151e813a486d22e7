"""Run independent jobs sequentially or on Ray (a local instance, or a cluster by address).

``run_jobs(fn, jobs, executor, address, num_gpus)`` yields ``(job, fn(*job))`` as each
finishes. On Ray every job is a one-CPU task that also asks for ``num_gpus`` GPUs (a share,
0.25, lets four jobs use one GPU; 0: none, and Ray hides the GPUs from it); ``fn`` must be
importable (a module-level function) and its arguments picklable.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator
from typing import Any, Literal

import torch

Executor = Literal["sequential", "ray"]


def run_jobs(
    fn: Callable[..., Any],
    jobs: Iterable[tuple],
    executor: Executor = "sequential",
    address: str | None = None,
    num_gpus: float = 0,
) -> Iterator[tuple[tuple, Any]]:
    if num_gpus < 0:
        raise ValueError(f"num_gpus must be >= 0, got {num_gpus}")
    jobs = list(jobs)
    if executor == "sequential":
        for job in jobs:
            yield job, fn(*job)
    elif executor == "ray":
        yield from _run_on_ray(fn, jobs, address, num_gpus)
    else:
        raise ValueError(f"executor must be 'sequential' or 'ray', got {executor!r}")


def init_ray(address: str | None, hint: str = "pip install 'robopain[ray]' (or run without Ray)"):
    """Connect this process to Ray: the cluster at ``address`` (``host:port``, or ``auto`` for
    the one ``RAY_ADDRESS`` or ``ray start`` on this machine names), or with ``None`` a new
    local instance, even when ``RAY_ADDRESS`` is set or a cluster is running here: work goes
    to a cluster only when the user names one. Returns the ``ray`` module."""
    try:
        import ray
    except ModuleNotFoundError:
        raise RuntimeError(f"this needs Ray: {hint}") from None
    ray.init(address=address or "local", ignore_reinit_error=True, include_dashboard=False, log_to_driver=False)
    return ray


def _run_on_ray(fn, jobs, address, num_gpus):
    if not jobs:
        return
    ray = init_ray(address)
    remote = ray.remote(num_cpus=1, num_gpus=num_gpus)(_one_thread(fn))
    pending = {remote.remote(*job): job for job in jobs}
    while pending:
        ready, _ = ray.wait(list(pending), num_returns=1)
        job = pending.pop(ready[0])
        yield job, ray.get(ready[0])


def _one_thread(fn):
    """``fn`` with torch limited to one thread (each Ray task owns one CPU)."""

    def wrapped(*args):
        torch.set_num_threads(1)
        return fn(*args)

    wrapped.__name__ = getattr(fn, "__name__", "job")
    return wrapped
