"""Reading ``torch.save`` files safely: tensors and plain data only, clear errors.

Every checkpoint robopain reads (dynamics models, detectors, anticipators, policy
networks, sequence-benchmark runs) goes through :func:`read_torch_file`, which loads
with ``weights_only=True``: a file that holds any other Python object (a pickle that
would run code when loaded) is refused instead of executed. The files robopain writes
hold only dicts, lists, numbers, strings and tensors.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import torch


def read_torch_file(path: str | Path, what: str, hint: str, keys: tuple[str, ...] = ()) -> dict[str, Any]:
    """The dict saved in ``path`` (a ``what``, e.g. "policy checkpoint"), which must hold ``keys``.

    A missing file is a :class:`FileNotFoundError`; a damaged file, one holding anything
    but tensors and plain data, or a dict without ``keys`` is a :class:`ValueError`. Both
    name the file and end with ``hint`` (how to make a good one)."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{what} {path} does not exist; {hint}")
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as error:  # torch raises several types for damaged or unsafe files
        raise ValueError(
            f"{path} is not a readable {what} file: it is damaged or holds more than tensors and plain data "
            f"({type(error).__name__}: {str(error).splitlines()[0] if str(error) else ''}); {hint}"
        ) from error
    missing = [key for key in keys if not isinstance(payload, dict) or key not in payload]
    if not isinstance(payload, dict) or missing:
        raise ValueError(f"{path} is not a {what} file (missing {', '.join(missing) or 'a dict'}); {hint}")
    return payload
