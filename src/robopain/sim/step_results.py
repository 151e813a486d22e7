"""Every world's step results in shared memory, so that a worker hands them back unpickled.

A worker of :class:`robopain.sim.vector.WorldPool` used to pickle each world's reward,
flags and ``info`` dict into its answer, and the main process to unpickle and merge them:
for a cheap state-only world that round trip cost as much as a third of a batched step.
:class:`StepResults` holds, for ``n`` worlds in one shared buffer, the rewards
(``float64 (n,)``), the ``terminated`` and ``truncated`` flags (``bool (n,)``) and the
``info`` values of a fixed :class:`InfoLayout` (``(n, *shape)`` per key). A world whose
``info`` does not fit the layout (another key, a value of another type or shape) sends that
``info`` through the pipe as before; nothing is lost, only that world's step costs more.

The layout is what a world's ``info`` holds at every step: the same keys, each value a
Python ``int``, ``float`` or ``bool``, a NumPy number, or a NumPy array of one shape and
(not object) dtype, the values Gymnasium's ``VectorEnv._add_info`` lays out as arrays. Its
merged ``info`` (:meth:`StepResults.merged_info`) is the one ``_add_info`` builds world by
world: each key's array, then its ``_key`` mask (all True), keys in the layout's order.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

#: Bytes of shared memory for the ``info`` values of each world: a layout that needs more
#: per world is not used (every ``info`` then goes through the pipe).
INFO_BYTES_PER_WORLD = 4096

_SCALAR_TYPES = (int, float, bool)
#: Every column of ``info`` values starts at a multiple of this many bytes (NumPy reads any
#: dtype aligned there).
COLUMN_ALIGNMENT = 16


def _aligned(nbytes: int) -> int:
    return -(-nbytes // COLUMN_ALIGNMENT) * COLUMN_ALIGNMENT


@dataclass(frozen=True)
class InfoField:
    """One ``info`` key of a layout: its value's exact type (``int``, ``float``, ``bool``,
    a NumPy number type or ``np.ndarray``), and the dtype and shape of its array per world."""

    key: str
    kind: type
    dtype: np.dtype
    shape: tuple[int, ...]

    @property
    def nbytes(self) -> int:
        return self.dtype.itemsize * math.prod(self.shape)


@dataclass(frozen=True)
class InfoLayout:
    """The keys of an ``info`` dict and the type of each value, in the dict's order."""

    fields: tuple[InfoField, ...]

    @classmethod
    def of(cls, info: dict[str, Any]) -> InfoLayout | None:
        """The layout of ``info``, or None where a value is not a scalar or array Gymnasium
        lays out as an array (a string, a dict, an object array, ``np.bool_``...)."""
        fields = []
        for key, value in info.items():
            kind = type(value)
            if key == "final_obs":  # Gymnasium keeps it as an object array
                return None
            if kind in _SCALAR_TYPES or issubclass(kind, np.number):
                fields.append(InfoField(key, kind, np.dtype(kind), ()))
            elif kind is np.ndarray and value.dtype != object:
                fields.append(InfoField(key, kind, value.dtype, value.shape))
            else:
                return None
        return cls(tuple(fields))

    def columns_nbytes(self, n: int) -> int:
        """Bytes of the columns of ``n`` worlds, each column starting on a ``COLUMN_ALIGNMENT`` boundary."""
        return sum(_aligned(n * field.nbytes) for field in self.fields)


class StepResults:
    """The rewards, flags and laid-out ``info`` values of ``n`` worlds in shared memory.

    Made in the main process (``ctx``: the workers' multiprocessing context) and handed
    to each worker when it starts; every process writes its own worlds' rows and the main
    process reads them all. ``use_layout`` must be called with the same layout in every
    process before an ``info`` is written.
    """

    def __init__(self, n: int, ctx: Any, info_bytes_per_world: int = INFO_BYTES_PER_WORLD) -> None:
        self.n = n
        self.info_bytes_per_world = info_bytes_per_world
        self._flags = ctx.RawArray("b", 2 * n)
        self._rewards = ctx.RawArray("d", n)
        self._info_buffer = ctx.RawArray("b", n * info_bytes_per_world) if info_bytes_per_world else None
        self._bind()
        self.layout: InfoLayout | None = None
        self._columns: list[tuple[str, type, np.ndarray, tuple[int, ...], np.dtype]] = []

    def _bind(self) -> None:
        flags = np.frombuffer(self._flags, dtype=np.bool_).reshape(2, self.n)
        self.terminated, self.truncated = flags[0], flags[1]
        self.rewards = np.frombuffer(self._rewards, dtype=np.float64)

    def __getstate__(self) -> dict[str, Any]:  # the shared buffers travel, their numpy views are remade
        return {key: self.__dict__[key] for key in ("n", "info_bytes_per_world", "_flags", "_rewards", "_info_buffer")}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._bind()
        self.layout, self._columns = None, []

    def use_layout(self, layout: InfoLayout) -> bool:
        """Lay the ``info`` values out as ``layout`` says; False (and no layout) where its
        values do not fit in this buffer's bytes per world."""
        if self._info_buffer is None or layout.columns_nbytes(self.n) > len(self._info_buffer):
            self.layout, self._columns = None, []
            return False
        buffer, offset, columns = memoryview(self._info_buffer).cast("B"), 0, []
        for field in layout.fields:
            size = self.n * field.nbytes
            column = np.frombuffer(buffer[offset : offset + size], dtype=field.dtype).reshape(self.n, *field.shape)
            columns.append((field.key, field.kind, column, field.shape, field.dtype))
            offset += _aligned(size)
        self.layout, self._columns = layout, columns
        return True

    def write(self, i: int, reward: float, terminated: bool, truncated: bool, info: dict[str, Any]) -> bool:
        """World ``i``'s step: its reward and flags always; its ``info`` values where they fit
        the layout (True), else nothing of the ``info`` (False: it must be sent another way)."""
        self.rewards[i], self.terminated[i], self.truncated[i] = reward, terminated, truncated
        return self.write_info(i, info)

    def write_info(self, i: int, info: dict[str, Any]) -> bool:
        """World ``i``'s ``info`` values, if ``info`` fits the layout (True); else False."""
        columns = self._columns
        if self.layout is None or len(info) != len(columns):
            return False
        try:
            for key, kind, column, shape, dtype in columns:
                value = info[key]
                if type(value) is not kind or (kind is np.ndarray and (value.shape != shape or value.dtype != dtype)):
                    return False
                column[i] = value
        except (KeyError, OverflowError):  # another key; an int beyond int64
            return False
        return True

    def info(self, i: int) -> dict[str, Any]:
        """World ``i``'s ``info`` as it was written: values of their own types, arrays copied."""
        info: dict[str, Any] = {}
        for key, kind, column, _, _ in self._columns:
            value = column[i]
            if kind is np.ndarray:
                info[key] = value.copy()
            elif kind in _SCALAR_TYPES:
                info[key] = value.item()
            else:
                info[key] = value  # a NumPy scalar of the key's type
        return info

    def merged_info(self) -> dict[str, Any]:
        """The vector ``info`` of every world's laid-out values (copies): each key's array,
        then its ``_key`` mask, as Gymnasium's ``VectorEnv._add_info`` lays them out."""
        merged: dict[str, Any] = {}
        for key, _, column, _, _ in self._columns:
            merged[key] = column.copy()
            merged[f"_{key}"] = np.ones(self.n, dtype=np.bool_)
        return merged
