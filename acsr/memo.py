"""A bounded memo for pure functions of arrays, shared by ``plants`` and ``controllers``
(public: neither may import the other's private modules).

The loops ask once per revolution for a few values that depend only on the rotor rate
the run measures (a constant-speed run sees a handful of roundings): secondary-path and
shaft-torque model evaluations, ZOH factors, HHC gains. :class:`Memo` keeps those results
by key and hands out independent copies, so a caller may modify what it gets.
"""

from __future__ import annotations

from typing import Any, Callable, Hashable

import numpy as np

__all__ = ["Memo", "array_key"]


def array_key(*parts: Any) -> tuple:
    """A hashable key of arrays and hashable values: an array by its dtype, shape and
    bytes (two arrays of equal values give the same key)."""
    # (a list, not a generator: the loops build a few keys per revolution)
    return tuple([(p.dtype.str, p.shape, p.tobytes()) if isinstance(p, np.ndarray) else p
                  for p in parts])


def _copy(value: Any) -> Any:
    if type(value) is tuple:  # (the kept results are mostly tuples of arrays)
        return tuple([_copy(v) for v in value])
    if isinstance(value, np.ndarray):
        return value.copy()
    if isinstance(value, tuple):
        return tuple(_copy(v) for v in value)
    return value


class Memo:
    """Results of a pure function kept by key: at most ``size`` entries (then all are
    dropped: the callers ask for a few keys, so a full memo means the keys changed).
    :meth:`get` returns a copy of the kept result (arrays, or tuples of arrays)."""

    def __init__(self, size: int) -> None:
        if isinstance(size, bool) or not isinstance(size, int) or size < 1:
            raise ValueError(f"Memo.size = {size!r} - positive integer entries")
        self.size = size
        self._kept: dict[Hashable, Any] = {}

    def get(self, key: Hashable, compute: Callable[[], Any]) -> Any:
        """The result kept under ``key``, else ``compute()`` (kept); a copy either way."""
        hit = self._kept.get(key)
        if hit is None:
            if len(self._kept) >= self.size:
                self._kept.clear()
            hit = self._kept[key] = _copy(compute())
        return _copy(hit)

    def __len__(self) -> int:
        return len(self._kept)
