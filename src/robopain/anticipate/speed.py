"""Inference speed and memory of the anticipator, stateful against sliding window (thesis 4.1).

One stream (batch 1), frames of the spec's size, on the CPU, both modes of the same
architecture in the same run:

* **speed**: ``StreamingAnticipator.step`` calls per second over ``steps`` frames
  after ``warmup`` frames (frames are random images; the weights do not change the cost).
* **peak inference memory** (bytes): weights + the peak of the live tensors of a
  stream (what it carries between frames - the recurrent state, or the window's
  frames - and each step's temporaries), from the tensor creations and releases
  PyTorch's profiler records (its memory timeline) over an episode's first
  ``2 * window`` frames. ``carried_bytes`` reports
  the state or window alone.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np
import torch
from torch.profiler import ProfilerActivity, profile

from robopain.anticipate.anticipator import MODES, AnticipatorSpec, CollisionAnticipator, StreamingAnticipator
from robopain.tables import markdown_table


def _stream_peak_bytes(stream: StreamingAnticipator, frames: np.ndarray) -> int:
    """Peak bytes of live tensors over an episode start: ``reset()``, then a step per frame.

    Every tensor the stream holds or makes (its state or window, and each step's
    temporaries) is allocated inside the profiled region, so the memory timeline sees
    both its allocation and its release.
    """
    with profile(activities=[ProfilerActivity.CPU], profile_memory=True, record_shapes=True, with_stack=True) as prof:
        stream.reset()
        for frame in frames:
            stream.step(frame)
    # the timeline of tensor creations and releases (PREEXISTING entries - the weights -
    # are left out; they are counted once, as weights_bytes)
    live = peak = 0
    for _, action, _, size in prof._memory_profile().timeline:
        if action.name == "CREATE":
            live += size
        elif action.name == "DESTROY":
            live -= size
        peak = max(peak, live)
    return peak


def measure_stream(model: CollisionAnticipator, steps: int = 1000, warmup: int = 50, seed: int = 0) -> dict[str, Any]:
    """Speed and peak memory of one stream of ``model`` (in its own mode)."""
    size = model.spec.image_size
    frames = np.random.default_rng(seed).integers(0, 256, size=(warmup + steps, size, size, 3), dtype=np.uint8)
    stream = StreamingAnticipator(model)
    stream.reset()
    for frame in frames[:warmup]:
        stream.step(frame)
    start = time.perf_counter()
    for frame in frames[warmup:]:
        stream.step(frame)
    seconds = time.perf_counter() - start
    weights = sum(p.numel() * p.element_size() for p in model.parameters())
    carried = stream.carried_bytes()
    live = _stream_peak_bytes(stream, frames[: 2 * model.window])
    return {
        "mode": model.mode,
        "window": model.window,
        "steps": steps,
        "steps_per_s": steps / seconds,
        "ms_per_step": 1000 * seconds / steps,
        "weights_bytes": weights,
        "carried_bytes": carried,
        "peak_live_bytes": live,
        "peak_bytes": weights + live,
    }


def compare_modes(
    spec: AnticipatorSpec | None = None,
    window: int = 5,
    steps: int = 1000,
    threads: int | None = 1,
    model: CollisionAnticipator | None = None,
) -> dict[str, Any]:
    """Both modes of one architecture (``model``'s weights when given), side by side, on
    ``threads`` torch threads (None: as set; the previous setting is restored)."""
    previous = torch.get_num_threads()
    results = {}
    try:
        if threads is not None:
            torch.set_num_threads(threads)
        used = torch.get_num_threads()
        for mode in MODES:
            candidate = CollisionAnticipator(spec or (model.spec if model else None), mode, window)
            if model is not None:
                candidate.load_state_dict(model.state_dict())
            results[mode] = measure_stream(candidate.eval(), steps)
    finally:
        torch.set_num_threads(previous)
    stateful, sliding = results["stateful"], results["window"]
    return {
        "torch_threads": used,
        "image_size": candidate.spec.image_size,
        "results": results,
        "speed_ratio": stateful["steps_per_s"] / sliding["steps_per_s"],
        "memory_ratio": stateful["peak_bytes"] / sliding["peak_bytes"],
        "targets": {"stateful_steps_per_s": 1000, "speed_ratio": 5.0, "memory_ratio": 0.2},
    }


#: The memory figures of each mode, in bytes (shown in KiB).
MEMORY_KEYS = ("weights_bytes", "carried_bytes", "peak_live_bytes", "peak_bytes")


def format_comparison(report: dict[str, Any]) -> str:
    """The comparison as a Markdown table."""
    lines = [
        f"CPU, one stream, {report['image_size']}x{report['image_size']} frames, "
        f"{report['torch_threads']} torch thread(s)",
        "",
        *markdown_table(
            ("mode", "steps/s", "ms/step", "weights KiB", "carried KiB", "peak live KiB", "peak KiB"),
            [
                (
                    mode if mode == "stateful" else f"window ({r['window']} frames)",
                    f"{r['steps_per_s']:,.0f}",
                    f"{r['ms_per_step']:.3f}",
                    *(f"{r[key] / 1024:,.1f}" for key in MEMORY_KEYS),
                )
                for mode, r in report["results"].items()
            ],
        ),  # fmt: skip
    ]
    targets = report["targets"]
    lines += [
        "",
        f"stateful / window speed: {report['speed_ratio']:.2f}x (target >= {targets['speed_ratio']:g}x); "
        f"stateful peak memory = {100 * report['memory_ratio']:.1f} % of the window's "
        f"(target <= {100 * targets['memory_ratio']:g} %)",
    ]
    return "\n".join(lines)
