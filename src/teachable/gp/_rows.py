"""Row buffers: arrays that grow by appending one row at a time, handed out read-only."""

from __future__ import annotations

import numpy as np

__all__ = ["_Rows", "_RowsAttribute"]


class _Rows:
    """The rows of a 2-D (or 1-D) array that grows by appending, amortised O(row) per append.

    The rows live at the top of a larger buffer; :attr:`array` is a read-only view of them.
    An append writes only the next spare row, so an ``array`` handed out earlier keeps its
    values (it never sees the new row); any other change builds a new :class:`_Rows`.
    """

    __slots__ = ("_buffer", "_n")

    def __init__(self, array: np.ndarray) -> None:
        self._buffer = array            # owned: callers pass a fresh array
        self._n = array.shape[0]

    @property
    def array(self) -> np.ndarray:
        view = self._buffer[: self._n]
        view.flags.writeable = False
        return view

    def append(self, row) -> None:
        if self._n == self._buffer.shape[0]:
            rows = self._n + max(16, self._n // 4)
            grown = np.empty((rows, *self._buffer.shape[1:]))
            grown[: self._n] = self._buffer[: self._n]
            self._buffer = grown
        self._buffer[self._n] = row
        self._n += 1


class _RowsAttribute:
    """An attribute stored as :class:`_Rows`: reading gives the read-only array (or None),
    assigning an array (or None) stores a fresh copy."""

    def __set_name__(self, owner, name: str) -> None:
        self._slot = f"_{name.strip('_')}_rows"

    def __get__(self, obj, objtype=None) -> np.ndarray | None:
        if obj is None:
            return self
        rows = getattr(obj, self._slot, None)
        return None if rows is None else rows.array

    def __set__(self, obj, value: np.ndarray | None) -> None:
        setattr(obj, self._slot, None if value is None else _Rows(np.array(value, dtype=float)))
