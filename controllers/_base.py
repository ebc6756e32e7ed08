"""Shared controller helpers: harmonic references, torque limits, a divergence watchdog.

Small, documented pieces every controller in :mod:`controllers` may use:

HarmonicReference     sin/cos of each controlled order from the rotor (tachometer) phase
clip_torque           enforce the peak torque limit (and report whether it clipped)
TorqueLimiter         peak + running-RMS (thermal) limit with a slew limit, stateful
DivergenceWatchdog    trips when a signal or a parameter vector blows up or goes non-finite
ControllerBase        reset/step/diagnostics skeleton holding the ControllerInfo

Phase convention (as in :mod:`acsr.scenarios`): the displacement input's fundamental is
``sin(phi)``; a dynamic torque ``M sin(h phi + p)`` has phase ``p`` relative to it.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from acsr.params import check_value
from acsr.protocols import ControllerInfo

__all__ = [
    "HarmonicReference",
    "clip_torque",
    "TorqueLimiter",
    "DivergenceWatchdog",
    "ControllerBase",
    "sinusoid",
]


class HarmonicReference:
    """Reference signals ``[sin(h phi), cos(h phi)]`` for the orders ``harmonics``.

    Parameters
    ----------
    harmonics : tuple[int, ...]
        Orders of the blade-passing frequency [-].

    Notes
    -----
    :meth:`evaluate` writes into a preallocated buffer (no allocation per sample); the
    layout is ``[sin(h1 phi), ..., sin(hn phi), cos(h1 phi), ..., cos(hn phi)]``.
    """

    def __init__(self, harmonics: tuple[int, ...]) -> None:
        if not harmonics or any(int(h) != h or h < 1 for h in harmonics):
            raise ValueError(f"harmonics = {harmonics!r} - positive integer orders")
        self.orders = np.asarray(harmonics, dtype=float)
        self.n = len(harmonics)
        self._buf = np.empty(2 * self.n)
        self._arg = np.empty(self.n)

    def evaluate(self, phase: float) -> np.ndarray:
        """References at rotor phase ``phase`` [rad], shape (2n,); the buffer is reused,
        copy it to keep it."""
        np.multiply(self.orders, phase, out=self._arg)
        np.sin(self._arg, out=self._buf[: self.n])
        np.cos(self._arg, out=self._buf[self.n:])
        return self._buf

    def complex(self, phase: float) -> np.ndarray:
        """``exp(i h phi)`` for each order, shape (n,)."""
        return np.exp(1j * self.orders * phase)


def sinusoid(phase: float, magnitude_nm: float, phase_rad: float, order: int = 1) -> float:
    """Dynamic torque ``magnitude * sin(order * phase + phase_rad)`` [N m]."""
    return magnitude_nm * math.sin(order * phase + phase_rad)


def clip_torque(command: np.ndarray, limit_nm: float) -> tuple[np.ndarray, bool]:
    """Clip each actuator command to ``[-limit_nm, limit_nm]`` [N m].

    Returns
    -------
    np.ndarray, bool
        The clipped command (new array) and whether any element was clipped. A
        non-finite command is not clipped: it is returned as is for the loop to reject.
    """
    c = np.asarray(command, dtype=float)
    clipped = np.clip(c, -limit_nm, limit_nm)
    return clipped, bool(np.any(clipped != c))


class TorqueLimiter:
    """Peak, slew and running-RMS (thermal) limits on a torque command.

    Parameters
    ----------
    peak_nm : float
        Peak |torque| [N m].
    rms_nm : float | None
        RMS limit [N m] over ``rms_window_s``; when the running RMS exceeds it the dynamic
        part (command minus ``offset_nm``) is scaled down. None = no RMS limit.
    offset_nm : float
        Mean torque the dynamic part is measured from [N m].
    sample_rate_hz : float
        Sample rate [Hz].
    rms_window_s : float
        Time constant of the running mean square [s].
    slew_nm_per_s : float | None
        Maximum rate of change [N m/s]; None = no slew limit.
    """

    def __init__(self, peak_nm: float, sample_rate_hz: float, rms_nm: float | None = None,
                 offset_nm: float = 0.0, rms_window_s: float = 1.0,
                 slew_nm_per_s: float | None = None) -> None:
        self.peak = check_value("TorqueLimiter.peak_nm", peak_nm, "N m")
        self.fs = check_value("TorqueLimiter.sample_rate_hz", sample_rate_hz, "Hz")
        self.rms = None if rms_nm is None else check_value("TorqueLimiter.rms_nm", rms_nm, "N m")
        self.offset = check_value("TorqueLimiter.offset_nm", offset_nm, "N m", "finite")
        self.alpha = 1.0 / max(1.0, check_value("TorqueLimiter.rms_window_s", rms_window_s,
                                                "s") * self.fs)
        self.slew = None if slew_nm_per_s is None else check_value(
            "TorqueLimiter.slew_nm_per_s", slew_nm_per_s, "N m/s") / self.fs
        self.reset()

    def reset(self) -> None:
        """Forget the running mean square and the previous command."""
        self.mean_square = 0.0
        self.previous: np.ndarray | None = None
        self.active = False

    def __call__(self, command: np.ndarray) -> np.ndarray:
        """Return the limited command [N m] (new array); ``active`` tells if it limited."""
        c = np.array(command, dtype=float)
        self.active = False
        if self.rms is not None:
            # the whole command (offset included) heats the motor
            ms = float(np.max(c * c))
            self.mean_square += self.alpha * (ms - self.mean_square)
            if self.mean_square > self.rms**2:
                scale = self.rms / math.sqrt(self.mean_square)
                c = self.offset + (c - self.offset) * scale
                self.active = True
        if self.slew is not None and self.previous is not None:
            lo, hi = self.previous - self.slew, self.previous + self.slew
            if np.any((c < lo) | (c > hi)):
                self.active = True
            c = np.clip(c, lo, hi)
        c, clipped = clip_torque(c, self.peak)
        self.active |= clipped
        self.previous = c
        return c


class DivergenceWatchdog:
    """Detects a diverging adaptive loop.

    Trips when a watched vector goes non-finite, when its norm exceeds ``max_norm``, or
    when the running mean square of the monitored error grows beyond ``growth`` times its
    reference level (the mean square over the first ``reference_s`` seconds). A tripped
    watchdog stays tripped until :meth:`reset`; the controller should then fall back to
    its offset torque and report ``watchdog_tripped`` in its diagnostics.

    Parameters
    ----------
    sample_rate_hz : float
        Sample rate [Hz].
    growth : float
        Allowed growth of the error mean square over its reference [-] (e.g. 100 = +20 dB).
    reference_s : float
        Duration that sets the reference level [s].
    window_s : float
        Time constant of the running mean square [s].
    max_norm : float
        Bound on the norm of a watched parameter vector [its unit].
    """

    def __init__(self, sample_rate_hz: float, growth: float = 100.0, reference_s: float = 0.25,
                 window_s: float = 0.25, max_norm: float = 1e6) -> None:
        self.fs = check_value("DivergenceWatchdog.sample_rate_hz", sample_rate_hz, "Hz")
        self.growth = check_value("DivergenceWatchdog.growth", growth, "-")
        self.n_ref = max(1, int(check_value("DivergenceWatchdog.reference_s", reference_s, "s")
                                * self.fs))
        self.alpha = 1.0 / max(1.0, check_value("DivergenceWatchdog.window_s", window_s, "s")
                               * self.fs)
        self.max_norm = check_value("DivergenceWatchdog.max_norm", max_norm, "-")
        self.reset()

    def reset(self) -> None:
        """Clear the trip and the reference level."""
        self.tripped = False
        self.reason = ""
        self._count = 0
        self._ref_sum = 0.0
        self.reference = math.nan
        self.mean_square = 0.0

    def update(self, error: np.ndarray | float, parameters: np.ndarray | None = None,
               t: float = math.nan) -> bool:
        """Feed one sample of the monitored error (and optionally the adapted parameters);
        return True if tripped."""
        if self.tripped:
            return True
        e2 = float(np.sum(np.square(error)))
        if not math.isfinite(e2):
            return self._trip(f"non-finite error at t = {t:.6f} s")
        if parameters is not None:
            norm = float(np.linalg.norm(parameters))
            if not math.isfinite(norm) or norm > self.max_norm:
                return self._trip(f"parameter norm {norm:.3g} at t = {t:.6f} s exceeds "
                                  f"{self.max_norm:.3g}")
        self.mean_square += self.alpha * (e2 - self.mean_square)
        self._count += 1
        if self._count <= self.n_ref:
            self._ref_sum += e2
            if self._count == self.n_ref:
                self.reference = self._ref_sum / self.n_ref
        elif self.reference > 0 and self.mean_square > self.growth * self.reference:
            return self._trip(f"error mean square {self.mean_square:.3g} at t = {t:.6f} s is "
                              f"{self.mean_square / self.reference:.3g}x its initial level")
        return False

    def _trip(self, reason: str) -> bool:
        self.tripped = True
        self.reason = reason
        return True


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
