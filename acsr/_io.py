"""Small I/O helpers shared by results and experiments: JSON conversion, atomic writes,
pyplot."""

from __future__ import annotations

import contextlib
import math
import os
import tempfile
from pathlib import Path
from typing import Any, Callable, Iterator

import numpy as np

__all__ = ["to_jsonable", "pyplot", "atomic_path", "atomic_write_text", "atomic_write_bytes"]


def to_jsonable(obj: Any, fallback: Callable[[Any], Any] | None = None) -> Any:
    """numpy scalars/arrays, tuples and Paths -> plain JSON types.

    NaN becomes ``None`` (JSON null) and +-inf the strings ``"inf"`` / ``"-inf"``, so
    nothing non-standard reaches the JSON file. Objects of any other type go through
    ``fallback`` (e.g. ``repr``) when given, else are returned as they are (and
    ``json.dumps`` then refuses them loudly).
    """
    if isinstance(obj, dict):
        return {str(k): to_jsonable(v, fallback) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_jsonable(v, fallback) for v in obj]
    if isinstance(obj, np.ndarray):
        return to_jsonable(obj.tolist(), fallback)
    if isinstance(obj, (np.bool_, bool)):
        return bool(obj)
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        v = float(obj)
        if not math.isfinite(v):
            return None if math.isnan(v) else ("inf" if v > 0 else "-inf")
        return v
    if isinstance(obj, Path):
        return str(obj)
    if obj is None or isinstance(obj, (str, int)):
        return obj
    return fallback(obj) if fallback is not None else obj


@contextlib.contextmanager
def atomic_path(path: str | Path, suffix: str | None = None) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; on success rename it over ``path``.

    The temporary file lives in the same folder (so the rename is atomic on POSIX) and
    keeps ``path``'s suffix (or ``suffix``), so writers that choose a format by suffix
    (``savefig``, ``np.savez``) see the right one. If the body raises, the temporary
    file is removed and ``path`` is left as it was: a reader sees the old complete file
    or the new complete file, never a partial one. The data is flushed to disk
    (``fsync``) before the rename.
    """
    path = Path(path)
    if not path.name:
        raise ValueError(f"atomic_path: path = {str(path)!r} names no file")
    path.parent.mkdir(parents=True, exist_ok=True)
    sfx = path.suffix if suffix is None else suffix
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=f".tmp{sfx}", dir=path.parent)
    os.close(fd)
    tmp_path = Path(tmp)
    try:
        yield tmp_path
        with open(tmp_path, "rb+") as fh:
            os.fsync(fh.fileno())
        os.chmod(tmp_path, 0o666 & ~_umask())  # mkstemp's 0600 -> what open() would give
        os.replace(tmp_path, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            tmp_path.unlink()
        raise


def _umask() -> int:
    """The process's file-creation mask (read by setting and restoring it)."""
    mask = os.umask(0)
    os.umask(mask)
    return mask


def atomic_write_bytes(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically (see :func:`atomic_path`); return ``path``.

    :func:`atomic_path`'s steps on the one descriptor ``mkstemp`` opens (write, ``fsync``,
    mode, close, rename) instead of three opens of the temporary file: a sweep writes one
    such file per finished run while its workers compute."""
    path = Path(path)
    if not path.name:
        raise ValueError(f"atomic_write_bytes: path = {str(path)!r} names no file")
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=f".tmp{path.suffix}",
                               dir=path.parent)
    try:
        with open(fd, "wb", closefd=True) as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
            os.fchmod(fh.fileno(), 0o666 & ~_umask())  # mkstemp's 0600 -> what open() gives
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise
    return path


def atomic_write_text(path: str | Path, text: str, encoding: str = "utf-8") -> Path:
    """Write ``text`` to ``path`` atomically (see :func:`atomic_path`); return ``path``."""
    return atomic_write_bytes(path, text.encode(encoding))


def pyplot():
    """matplotlib.pyplot with the non-interactive Agg backend when there is no display."""
    import matplotlib

    if not os.environ.get("DISPLAY") and not os.environ.get("MPLBACKEND"):
        matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt
