"""Small I/O helpers shared by results and experiments: JSON conversion, pyplot."""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any, Callable

import numpy as np

__all__ = ["to_jsonable", "pyplot"]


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


def pyplot():
    """matplotlib.pyplot with the non-interactive Agg backend when there is no display."""
    import matplotlib

    if not os.environ.get("DISPLAY") and not os.environ.get("MPLBACKEND"):
        matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt
