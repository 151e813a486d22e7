"""Which PyTorch device a trainer runs on: one ``device`` setting shared by every trainer.

A setting is ``"auto"`` (CUDA when this machine has it, else the CPU), ``"cpu"``, ``"cuda"``
or ``"cuda:N"``. Configs check a setting's spelling when they are built
(:func:`check_device_setting`), so a typo fails before any work; whether CUDA is there is
checked when the trainer starts (:func:`resolve_device`), on the machine that runs it (a
Ray worker may have a GPU its driver lacks). On the CPU every trainer computes what it
computed before the setting existed: the setting decides only where tensors live.
"""

from __future__ import annotations

import re

import torch

AUTO = "auto"
_SETTING = re.compile(r"^(auto|cpu|cuda(:\d+)?)$")


def check_device_setting(setting: str, name: str = "device") -> None:
    """Raise ``ValueError`` naming ``name`` unless ``setting`` is a device setting's spelling."""
    if not isinstance(setting, str) or not _SETTING.match(setting):
        raise ValueError(f"{name} must be 'auto', 'cpu', 'cuda' or 'cuda:N', got {setting!r}")


def check_gpu_share(share: float, name: str) -> None:
    """Raise ``ValueError`` naming ``name`` unless ``share`` is what Ray accepts as a task's GPUs:
    a fraction in (0, 1] (that many tasks share one GPU) or a whole number."""
    if not (0 < share <= 1 or (share > 1 and float(share).is_integer())):
        raise ValueError(f"{name} must be in (0, 1] or a whole number of GPUs, got {share}")


def resolve_device(setting: str, name: str = "device") -> torch.device:
    """The device ``setting`` names on this machine (``auto``: ``cuda`` if available, else ``cpu``).

    Raises ``ValueError`` for a bad spelling and ``RuntimeError`` when CUDA is named but absent
    (or the index is beyond this machine's GPUs), saying which settings would run here."""
    check_device_setting(setting, name)
    if setting == AUTO:
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    device = torch.device(setting)
    if device.type == "cuda":
        if not torch.cuda.is_available():
            raise RuntimeError(
                f"{name}={setting!r} needs CUDA, which this machine's PyTorch {torch.__version__} does not see; "
                f"use {name}='auto' or 'cpu'"
            )
        if device.index is not None and device.index >= torch.cuda.device_count():
            raise RuntimeError(
                f"{name}={setting!r}: this machine has {torch.cuda.device_count()} CUDA device(s), "
                f"cuda:0 to cuda:{torch.cuda.device_count() - 1}"
            )
    return device


def module_device(module: torch.nn.Module) -> torch.device:
    """The device of ``module``'s parameters (the CPU for one without any)."""
    return next(module.parameters(), torch.empty(0)).device


def wants_gpu(setting: str) -> bool:
    """Whether a job with this setting should ask a scheduler (Ray) for a GPU: it names CUDA,
    or says ``auto`` where the scheduling process sees CUDA."""
    check_device_setting(setting)
    return setting.startswith("cuda") or (setting == AUTO and torch.cuda.is_available())
