"""What the gearbox does: displacement (and optional force) harmonics, rotor speed, noise.

A :class:`Scenario` describes one test: the gearbox displacement input as a fundamental at
the blade-passing frequency plus harmonics, the rotor-speed schedule, the controller's mean
(offset) torque, measurement noise with its seed, and optional sensor / actuator faults.
``Scenario()`` is the thesis's test (Section 6.1.1, 6.1.2, 6.2): 0.18 mm at 20 Hz with a
-1 N m offset torque and small input harmonics (2nd..5th at 4, 3, 2, 1 % of the
fundamental) since the measured LVDT input had them.

Conventions
-----------
The blade-passing phase is ``phi(t) = 2 pi f0 * integral_0^t r(s) ds`` with ``f0 =
frequency_hz`` and ``r(t)`` the speed ratio of the schedule. The displacement input is::

    x(t) = amplitude_m * [ sin(phi) + sum_k ratio_k * sin(order_k * phi + phase_k) ]

so the fundamental has phase 0: controller and result phases are relative to the
fundamental of the displacement input.

Speed schedules are small frozen dataclasses with ``ratio(t)`` and ``integral(t)``
(vectorised over ``t`` [s]): :class:`ConstantSpeed`, :class:`SpeedRamp`, :class:`SpeedStep`.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any, NamedTuple, Union

import numpy as np

from acsr.params import check_value
from acsr.protocols import Drive

__all__ = [
    "Scenario",
    "Harmonic",
    "ConstantSpeed",
    "SpeedRamp",
    "SpeedStep",
    "Fault",
    "Samples",
    "SpeedSchedule",
]

_TWO_PI = 2.0 * math.pi


# --------------------------------------------------------------------------------------
# Rotor speed schedules
# --------------------------------------------------------------------------------------
@dataclass(frozen=True)
class ConstantSpeed:
    """Constant rotor speed.

    Attributes
    ----------
    ratio_value : float
        Speed as a fraction of nominal [-], default 1.
    """

    ratio_value: float = 1.0

    def __post_init__(self) -> None:
        check_value("ConstantSpeed.ratio_value", self.ratio_value, "-")

    def ratio(self, t: np.ndarray | float) -> np.ndarray:
        """Speed ratio r(t) [-] at times ``t`` [s]."""
        return np.full(np.shape(t), self.ratio_value, dtype=float)

    def integral(self, t: np.ndarray | float) -> np.ndarray:
        """``integral_0^t r(s) ds`` [s] at times ``t`` [s]."""
        return self.ratio_value * np.asarray(t, dtype=float)

    def to_dict(self) -> dict[str, Any]:
        """JSON-able form, ``{"kind": "constant", ...}``."""
        return {"kind": "constant", **asdict(self)}


@dataclass(frozen=True)
class SpeedRamp:
    """Linear change of rotor speed, e.g. -10 % over 2 s starting at ``start_s``.

    Attributes
    ----------
    change : float
        Fractional speed change at the end of the ramp [-], e.g. -0.10.
    start_s : float
        Ramp start [s].
    duration_s : float
        Ramp duration [s]; the speed then stays at ``1 + change``.
    """

    change: float = -0.10
    start_s: float = 0.5
    duration_s: float = 2.0

    def __post_init__(self) -> None:
        check_value("SpeedRamp.change", self.change, "-", "finite")
        check_value("SpeedRamp.start_s", self.start_s, "s", "nonnegative")
        check_value("SpeedRamp.duration_s", self.duration_s, "s")
        if 1.0 + self.change <= 0.0:
            raise ValueError(f"SpeedRamp.change = {self.change} - must keep the speed > 0")

    def ratio(self, t: np.ndarray | float) -> np.ndarray:
        """Speed ratio r(t) [-] at times ``t`` [s]."""
        s = np.clip((np.asarray(t, dtype=float) - self.start_s) / self.duration_s, 0.0, 1.0)
        return 1.0 + self.change * s

    def integral(self, t: np.ndarray | float) -> np.ndarray:
        """``integral_0^t r(s) ds`` [s] at times ``t`` [s] (piecewise exact)."""
        t = np.asarray(t, dtype=float)
        tau = np.clip(t - self.start_s, 0.0, self.duration_s)  # time spent in the ramp
        after = np.maximum(t - self.start_s - self.duration_s, 0.0)
        return t + self.change * (0.5 * tau**2 / self.duration_s + after)

    def to_dict(self) -> dict[str, Any]:
        """JSON-able form, ``{"kind": "ramp", ...}``."""
        return {"kind": "ramp", **asdict(self)}


@dataclass(frozen=True)
class SpeedStep:
    """Step change of rotor speed, e.g. +5 % at ``time_s``.

    Attributes
    ----------
    change : float
        Fractional speed change [-], e.g. 0.05.
    time_s : float
        Step time [s].
    """

    change: float = 0.05
    time_s: float = 0.5

    def __post_init__(self) -> None:
        check_value("SpeedStep.change", self.change, "-", "finite")
        check_value("SpeedStep.time_s", self.time_s, "s", "nonnegative")
        if 1.0 + self.change <= 0.0:
            raise ValueError(f"SpeedStep.change = {self.change} - must keep the speed > 0")

    def ratio(self, t: np.ndarray | float) -> np.ndarray:
        """Speed ratio r(t) [-] at times ``t`` [s]."""
        return np.where(np.asarray(t, dtype=float) >= self.time_s, 1.0 + self.change, 1.0)

    def integral(self, t: np.ndarray | float) -> np.ndarray:
        """``integral_0^t r(s) ds`` [s] at times ``t`` [s]."""
        t = np.asarray(t, dtype=float)
        return t + self.change * np.maximum(t - self.time_s, 0.0)

    def to_dict(self) -> dict[str, Any]:
        """JSON-able form, ``{"kind": "step", ...}``."""
        return {"kind": "step", **asdict(self)}


#: Any rotor-speed schedule: ``ratio(t)`` [-] and ``integral(t)`` [s], vectorised.
SpeedSchedule = Union[ConstantSpeed, SpeedRamp, SpeedStep]
_SCHEDULES = {"constant": ConstantSpeed, "ramp": SpeedRamp, "step": SpeedStep}


# --------------------------------------------------------------------------------------
# Harmonics and faults
# --------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Harmonic:
    """One input harmonic relative to the fundamental.

    Attributes
    ----------
    order : int
        Multiple of the blade-passing frequency [-], >= 2.
    ratio : float
        Amplitude as a fraction of the fundamental amplitude [-].
    phase_rad : float
        Phase relative to the fundamental [rad].
    """

    order: int
    ratio: float
    phase_rad: float = 0.0

    def __post_init__(self) -> None:
        if isinstance(self.order, bool) or int(self.order) != self.order or self.order < 2:
            raise ValueError(f"Harmonic.order = {self.order!r} - must be an integer >= 2")
        object.__setattr__(self, "order", int(self.order))
        object.__setattr__(self, "ratio",
                           check_value("Harmonic.ratio", self.ratio, "-", "nonnegative"))
        object.__setattr__(self, "phase_rad",
                           check_value("Harmonic.phase_rad", self.phase_rad, "rad", "finite"))


@dataclass(frozen=True)
class Fault:
    """A sensor or actuator fault from ``time_s`` onwards.

    Attributes
    ----------
    kind : {"sensor_gain", "sensor_bias", "actuator_gain"}
        ``sensor_gain``: measurement multiplied by ``value`` [-]; ``sensor_bias``:
        ``value`` added to the measurement [sensor unit, N]; ``actuator_gain``: the
        torque reaching the plant is the command times ``value`` [-] (0 = dead motor).
    time_s : float
        Onset [s].
    value : float
        Gain [-] or bias [N].
    channel : int | None
        Sensor or actuator index; None = all channels.
    """

    kind: str
    time_s: float
    value: float
    channel: int | None = None

    def __post_init__(self) -> None:
        if self.kind not in ("sensor_gain", "sensor_bias", "actuator_gain"):
            raise ValueError(f"Fault.kind = {self.kind!r} - expected 'sensor_gain', "
                             "'sensor_bias' or 'actuator_gain'")
        check_value("Fault.time_s", self.time_s, "s", "nonnegative")
        check_value("Fault.value", self.value, "-", "finite")
        if self.channel is not None and (int(self.channel) != self.channel or self.channel < 0):
            raise ValueError(f"Fault.channel = {self.channel!r} - must be a non-negative int")


def _default_harmonics() -> tuple[Harmonic, ...]:
    # Section 6.1.2: the measured input contained harmonics; 4, 3, 2, 1 % (2nd..5th).
    return tuple(Harmonic(k, r) for k, r in ((2, 0.04), (3, 0.03), (4, 0.02), (5, 0.01)))


def _as_harmonic(h: Any) -> Harmonic:
    if isinstance(h, Harmonic):
        return h
    if isinstance(h, dict):
        return Harmonic(**h)
    try:
        return Harmonic(*h)
    except TypeError:
        raise ValueError(f"Scenario.harmonics entry {h!r}: expected Harmonic or "
                         "(order, ratio[, phase_rad])") from None


class Samples(NamedTuple):
    """Per-sample time base of a scenario.

    Attributes
    ----------
    time : np.ndarray
        Sample instants ``k / fs`` [s], shape (n,).
    phase : np.ndarray
        Unwrapped blade-passing phase at each instant [rad], shape (n,).
    omega : np.ndarray
        Blade-passing rate held over each interval [rad/s], shape (n,).
    """

    time: np.ndarray
    phase: np.ndarray
    omega: np.ndarray


# --------------------------------------------------------------------------------------
# Scenario
# --------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Scenario:
    """One gearbox excitation test. ``Scenario()`` is the thesis's test (Section 6.1-6.2).

    Attributes
    ----------
    frequency_hz : float
        Blade-passing (fundamental) frequency at nominal rotor speed [Hz].
    amplitude_m : float
        Fundamental displacement amplitude of the gearbox input [m] (0.18 mm, 6.1.1).
    duration_s : float
        Simulated time [s].
    harmonics : tuple[Harmonic, ...]
        Input harmonics relative to the fundamental; entries may be given as
        ``(order, ratio)`` or ``(order, ratio, phase_rad)``. Default 2nd..5th at 4, 3, 2,
        1 % with phase 0 (Section 6.1.2).
    offset_torque_nm : float
        Mean motor torque the controller adds its dynamic torque to [N m] (-1 N m, 6.2).
    rotor_speed : ConstantSpeed | SpeedRamp | SpeedStep
        Rotor-speed schedule; the fundamental is ``frequency_hz * ratio(t)``.
    noise : float
        Standard deviation of white measurement noise added to every sensor channel
        [sensor unit; N for F_net].
    seed : int
        Seed of the noise generator (``np.random.default_rng(seed)``).
    force_amplitude_n : float
        Optional gearbox force input at the fundamental [N] for force-driven plants; the
        harmonics scale it by the same ratios. 0 = displacement input only.
    faults : tuple[Fault, ...]
        Sensor / actuator faults.
    hub_loads : tuple
        Optional rotor-hub loads for airframe plants: empty, or one row per order of
        :attr:`orders` (fundamental first), each six complex amplitudes (F_x, F_y, F_z
        [N], M_x, M_y, M_z [N m]) in the sine convention of
        :class:`~acsr.protocols.Drive` (``|H| sin(order phi + angle(H))``). Single-strut
        plants ignore it. :attr:`hub_load_array` gives the (n, 6) complex array.
    """

    frequency_hz: float = 20.0
    amplitude_m: float = 0.18e-3
    duration_s: float = 2.0
    harmonics: tuple[Harmonic, ...] = field(default_factory=_default_harmonics)
    offset_torque_nm: float = -1.0
    rotor_speed: SpeedSchedule = field(default_factory=ConstantSpeed)
    noise: float = 0.0
    seed: int = 0
    force_amplitude_n: float = 0.0
    faults: tuple[Fault, ...] = ()
    hub_loads: tuple = ()

    def __post_init__(self) -> None:
        for name, unit, check in (("frequency_hz", "Hz", "positive"),
                                  ("amplitude_m", "m", "nonnegative"),
                                  ("duration_s", "s", "positive"),
                                  ("offset_torque_nm", "N m", "finite"),
                                  ("noise", "N", "nonnegative"),
                                  ("force_amplitude_n", "N", "nonnegative")):
            object.__setattr__(self, name,
                               check_value(f"Scenario.{name}", getattr(self, name), unit, check))
        harmonics = tuple(_as_harmonic(h) for h in self.harmonics)
        orders = [h.order for h in harmonics]
        if len(set(orders)) != len(orders):
            raise ValueError(f"Scenario.harmonics: repeated orders {orders}")
        object.__setattr__(self, "harmonics", harmonics)
        if not isinstance(self.rotor_speed, (ConstantSpeed, SpeedRamp, SpeedStep)):
            raise ValueError(f"Scenario.rotor_speed = {self.rotor_speed!r} - expected "
                             "ConstantSpeed, SpeedRamp or SpeedStep")
        if isinstance(self.seed, bool) or int(self.seed) != self.seed or self.seed < 0:
            raise ValueError(f"Scenario.seed = {self.seed!r} - must be a non-negative integer")
        object.__setattr__(self, "seed", int(self.seed))
        faults = tuple(f if isinstance(f, Fault) else Fault(**f) for f in self.faults)
        object.__setattr__(self, "faults", faults)
        object.__setattr__(self, "hub_loads", _check_hub_loads(self.hub_loads,
                                                               1 + len(harmonics)))

    # ---- harmonic content -----------------------------------------------------------
    @property
    def orders(self) -> np.ndarray:
        """Harmonic orders of the input, fundamental first [-], shape (n,), float."""
        return np.array([1.0] + [float(h.order) for h in self.harmonics])

    @property
    def amplitudes(self) -> np.ndarray:
        """Displacement amplitude of each order [m], shape (n,)."""
        return self.amplitude_m * np.array([1.0] + [h.ratio for h in self.harmonics])

    @property
    def phases(self) -> np.ndarray:
        """Phase of each order relative to the fundamental [rad], shape (n,)."""
        return np.array([0.0] + [h.phase_rad for h in self.harmonics])

    @property
    def force_amplitudes(self) -> np.ndarray | None:
        """Gearbox force amplitude of each order [N], or None without a force input."""
        if self.force_amplitude_n == 0.0:
            return None
        return self.force_amplitude_n * np.array([1.0] + [h.ratio for h in self.harmonics])

    @property
    def hub_load_array(self) -> np.ndarray | None:
        """Hub loads per order, complex, shape (n_orders, 6) [N, N m], or None."""
        if not self.hub_loads:
            return None
        return np.array(self.hub_loads, dtype=complex)

    # ---- time base -------------------------------------------------------------------
    def n_samples(self, sample_rate_hz: float) -> int:
        """Number of sample intervals in ``duration_s`` at ``sample_rate_hz`` [Hz]."""
        fs = check_value("sample_rate_hz", sample_rate_hz, "Hz")
        n = int(round(self.duration_s * fs))
        if n < 1:
            raise ValueError(f"Scenario.duration_s = {self.duration_s} s is shorter than one "
                             f"sample at {fs} Hz")
        return n

    def sample_times(self, sample_rate_hz: float) -> np.ndarray:
        """Sample instants ``t_k = k / fs``, k = 0..n-1 [s], shape (n,)."""
        return np.arange(self.n_samples(sample_rate_hz)) / float(sample_rate_hz)

    def samples(self, sample_rate_hz: float) -> "Samples":
        """Per-sample arrays at ``sample_rate_hz`` [Hz]: sample instants [s], unwrapped
        blade-passing phase there [rad] and the rate held over each interval [rad/s]."""
        t = self.sample_times(sample_rate_hz)
        return Samples(t, self.phase(t), self.interval_rates(t, 1.0 / float(sample_rate_hz)))

    def drives(self, sample_rate_hz: float):
        """Yield the :class:`~acsr.protocols.Drive` of every sample interval."""
        smp = self.samples(sample_rate_hz)
        orders, amps, phases, force = (self.orders, self.amplitudes, self.phases,
                                       self.force_amplitudes)
        hub = self.hub_load_array
        for phi, w in zip(smp.phase, smp.omega):
            yield Drive(float(phi), float(w), orders, amps, phases, force, hub)

    def phase(self, t: np.ndarray | float) -> np.ndarray:
        """Unwrapped blade-passing phase phi(t) [rad] at times ``t`` [s]."""
        return _TWO_PI * self.frequency_hz * self.rotor_speed.integral(t)

    def omega(self, t: np.ndarray | float) -> np.ndarray:
        """Instantaneous blade-passing angular rate [rad/s] at times ``t`` [s]."""
        return _TWO_PI * self.frequency_hz * self.rotor_speed.ratio(t)

    def frequency(self, t: np.ndarray | float) -> np.ndarray:
        """Instantaneous blade-passing frequency [Hz] at times ``t`` [s]."""
        return self.frequency_hz * self.rotor_speed.ratio(t)

    def interval_rates(self, t: np.ndarray, dt: float) -> np.ndarray:
        """Rate held over each interval [t, t + dt] [rad/s]: the mean, so that the phase
        at the end of every interval is exact, shape like ``t``."""
        return (self.phase(np.asarray(t) + dt) - self.phase(t)) / dt

    def drive(self, phase0: float, omega: float) -> Drive:
        """The :class:`~acsr.protocols.Drive` of one interval starting at ``phase0`` [rad]
        with rate ``omega`` [rad/s]."""
        return Drive(float(phase0), float(omega), self.orders, self.amplitudes, self.phases,
                     self.force_amplitudes, self.hub_load_array)

    def displacement(self, t: np.ndarray | float) -> np.ndarray:
        """Gearbox displacement x(t) [m] at times ``t`` [s] (for plots and checks)."""
        phi = np.asarray(self.phase(t))[..., None]
        return np.sum(self.amplitudes * np.sin(self.orders * phi + self.phases), axis=-1)

    # ---- faults ----------------------------------------------------------------------
    def fault_gains(self, t: np.ndarray, kind: str, n_channels: int) -> np.ndarray | None:
        """Per-sample gain (or bias) of ``kind`` faults, shape (len(t), n_channels), or None
        if there is no such fault. Gains multiply, biases add."""
        selected = [f for f in self.faults if f.kind == kind]
        if not selected:
            return None
        bias = kind == "sensor_bias"
        out = np.full((len(t), n_channels), 0.0 if bias else 1.0)
        for f in selected:
            if f.channel is not None and f.channel >= n_channels:
                raise ValueError(f"Fault.channel = {f.channel} but the plant has only "
                                 f"{n_channels} channel(s) for {kind}")
            cols = slice(None) if f.channel is None else slice(f.channel, f.channel + 1)
            active = np.asarray(t) >= f.time_s
            if bias:
                out[active, cols] += f.value
            else:
                out[active, cols] *= f.value
        return out

    # ---- serialisation ---------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """A JSON-able dict (SI units) that :meth:`from_dict` reads back."""
        return {
            "frequency_hz": self.frequency_hz,
            "amplitude_m": self.amplitude_m,
            "duration_s": self.duration_s,
            "harmonics": [asdict(h) for h in self.harmonics],
            "offset_torque_nm": self.offset_torque_nm,
            "rotor_speed": self.rotor_speed.to_dict(),
            "noise": self.noise,
            "seed": self.seed,
            "force_amplitude_n": self.force_amplitude_n,
            "faults": [asdict(f) for f in self.faults],
            "hub_loads": [[[c.real, c.imag] for c in row] for row in self.hub_loads],
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "Scenario":
        """Inverse of :meth:`to_dict`."""
        data = dict(data)
        speed = dict(data.pop("rotor_speed", {"kind": "constant"}))
        kind = speed.pop("kind", "constant")
        if kind not in _SCHEDULES:
            raise ValueError(f"Scenario.rotor_speed.kind = {kind!r} - expected one of "
                             f"{sorted(_SCHEDULES)}")
        data["rotor_speed"] = _SCHEDULES[kind](**speed)
        data["harmonics"] = tuple(Harmonic(**h) for h in data.get("harmonics", ()))
        data["faults"] = tuple(Fault(**f) for f in data.get("faults", ()))
        data["hub_loads"] = tuple(tuple(complex(re, im) for re, im in row)
                                  for row in data.get("hub_loads", ()))
        return cls(**data)


def _check_hub_loads(hub_loads: Any, n_orders: int) -> tuple:
    """Validate ``Scenario.hub_loads``: empty, or (n_orders, 6) finite complex [N, N m]."""
    if hub_loads is None or (not isinstance(hub_loads, np.ndarray) and len(hub_loads) == 0):
        return ()
    try:
        arr = np.array(hub_loads, dtype=complex)
    except (TypeError, ValueError):
        raise ValueError(f"Scenario.hub_loads = {hub_loads!r}: expected (n_orders, 6) complex "
                         "[N, N m]") from None
    if arr.size == 0:
        return ()
    if arr.shape != (n_orders, 6):
        raise ValueError(f"Scenario.hub_loads has shape {arr.shape}; expected ({n_orders}, 6) "
                         "complex [N, N m]: one row per order (fundamental first), columns "
                         "F_x, F_y, F_z, M_x, M_y, M_z")
    if not np.isfinite(arr).all():
        raise ValueError("Scenario.hub_loads must be finite [N, N m]")
    return tuple(tuple(complex(c) for c in row) for row in arr)
