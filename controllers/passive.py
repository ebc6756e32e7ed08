"""The passive device: the scenario's offset torque only."""

from __future__ import annotations

from typing import Any

import numpy as np

from acsr.protocols import ControllerInfo
from controllers._base import ControllerBase

__all__ = ["Passive"]


class Passive(ControllerBase):
    """Offset (mean) torque only: the Resonant EHA as a passive absorber (Section 6.1).

    ``simulate(plant, None, scenario)`` is the same run without the Python loop.
    """

    def _reset(self, info: ControllerInfo) -> None:
        self._diag = {"offset_torque_nm": self.offset}

    def step(self, t: float, rotor_phase: float, rotor_speed: float,
             measurement: np.ndarray) -> np.ndarray:
        """Return the offset torque [N m], shape (n_actuators,)."""
        return self._command

    def diagnostics(self) -> dict[str, Any]:
        return self._diag
