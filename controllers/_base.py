"""ControllerBase: the reset/step/diagnostics skeleton of the simple controllers.

Used by :class:`controllers.Passive` and :class:`controllers.ManualSearch`. The adaptive
harmonic controllers (FxLMS, HHC, QPAllocator) share the richer
:class:`controllers._harmonic.HarmonicControllerBase` (phase clock, limit projection with
anti-windup, divergence watchdog).

Phase convention (as in :mod:`acsr.scenarios`): the displacement input's fundamental is
``sin(phi)``; a dynamic torque ``M sin(h phi + p)`` has phase ``p`` relative to it.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from acsr.protocols import ControllerInfo

__all__ = ["ControllerBase"]


class ControllerBase:
    """Skeleton of a controller: keeps ``info``, a command buffer and the offset.

    Subclasses implement ``_reset(info)`` and ``step(...)``; ``diagnostics()`` returns
    ``self._diag`` (a dict the subclass updates in place).
    """

    info: ControllerInfo

    def reset(self, info: ControllerInfo) -> None:
        """Store ``info``, allocate the command buffer, call ``_reset``."""
        if not isinstance(info, ControllerInfo):
            raise ValueError(f"{type(self).__name__}.reset expects a ControllerInfo, got "
                             f"{type(info).__name__}")
        self.info = info
        self.offset = float(info.offset_torque_nm)
        self.limit = float(info.torque_limit_nm)
        self._command = np.full(info.n_actuators, self.offset)
        self._diag: dict[str, Any] = {}
        self._reset(info)

    def _reset(self, info: ControllerInfo) -> None:
        """Subclass hook."""

    def diagnostics(self) -> dict[str, Any]:
        """Scalars worth recording (a fresh dict)."""
        return dict(self._diag)

    def describe(self) -> dict[str, Any]:
        """JSON-able description (class name and public scalar settings)."""
        out: dict[str, Any] = {"name": type(self).__name__}
        for k, v in vars(self).items():
            if not k.startswith("_") and isinstance(v, (int, float, str, bool)):
                out[k] = v
        return out
