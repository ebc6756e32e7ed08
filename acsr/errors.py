"""The package's run-time errors, importable by every layer (plants, controllers, loop).

SimulationError   a diverging or non-finite run, or a command beyond its limits
CommandError      a controller command that is non-finite, mis-shaped or beyond the limit

They live here rather than in :mod:`acsr.loop` so that a plant can raise them without
depending on the loop (re-exported by :mod:`acsr.loop` and :mod:`acsr`).
"""

from __future__ import annotations

import math

__all__ = ["SimulationError", "CommandError"]


class SimulationError(RuntimeError):
    """A diverging or non-finite simulation, or a controller command beyond its limits.

    Attributes
    ----------
    time : float
        Simulation time at which the problem was detected [s].
    signals : dict[str, float]
        The offending signals (or state) and their values.
    """

    def __init__(self, message: str, time: float = math.nan,
                 signals: dict[str, float] | None = None) -> None:
        super().__init__(message)
        self.time = time
        self.signals = dict(signals or {})


class CommandError(SimulationError):
    """A controller returned a non-finite command, the wrong shape, or one beyond the
    torque limit."""
