"""The package's run-time errors, importable by every layer (plants, controllers, loop):
they live here rather than in :mod:`acsr.loop` so that a plant can raise them without
depending on the loop (re-exported by :mod:`acsr.loop` and :mod:`acsr`).

``SimulationError`` is raised for a diverging or non-finite simulation, a plant
integrator failure or a bad controller command; raised by :func:`acsr.simulate` it carries
the partial :class:`~acsr.results.Result` of the run up to the failure (``result``), so
that no work is lost. ``CommandError`` is the controller-command case.
"""

from __future__ import annotations

import math
from typing import Any

__all__ = ["SimulationError", "CommandError"]


class SimulationError(RuntimeError):
    """A diverging or non-finite simulation, or a controller command beyond its limits.

    Attributes
    ----------
    time : float
        Simulation time at which the problem was detected [s].
    signals : dict[str, float]
        The offending signals (or state) and their values.
    result : acsr.results.Result | None
        The run up to the failure (signals of every sample completed before ``time``,
        ``metadata["failed"] = True`` with the error and its time), when the loop
        raised it; None otherwise.
    """

    def __init__(self, message: str, time: float = math.nan,
                 signals: dict[str, float] | None = None, result: Any = None) -> None:
        super().__init__(message)
        self.time = time
        self.signals = dict(signals or {})
        self.result = result


class CommandError(SimulationError):
    """A controller returned a non-finite command, the wrong shape, or one beyond the
    torque limit."""
