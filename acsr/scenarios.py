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

import json
import math
from dataclasses import asdict, dataclass, field, fields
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
    "FAULT_KINDS",
    "Samples",
    "SpeedSchedule",
]

_TWO_PI = 2.0 * math.pi


def _is_integer(v: Any) -> bool:
    """An int-valued real number (int, integral float or numpy integer), not a bool."""
    if isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, float, np.integer,
                                                                 np.floating)):
        return False
    return math.isfinite(float(v)) and float(v) == int(v)


#: exact value types :func:`_fields_dict` takes as they are (what ``asdict`` would give
#: back unchanged: its deep copy of an atomic value is the value itself)
_ATOMIC = frozenset({float, int, bool, str, type(None)})
_FIELD_NAMES: dict[type, tuple[str, ...]] = {}


def _fields_dict(obj: Any) -> dict[str, Any]:
    """``dataclasses.asdict(obj)`` of a flat dataclass, without its recursion (a
    scenario's parts are written several times per run): the fields by name; any value
    that is not a plain scalar goes through ``asdict`` as before."""
    names = _FIELD_NAMES.get(type(obj))
    if names is None:
        names = _FIELD_NAMES[type(obj)] = tuple(f.name for f in fields(obj))
    out = {k: getattr(obj, k) for k in names}
    if any(type(v) not in _ATOMIC for v in out.values()):
        return asdict(obj)
    return out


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
        return {"kind": "constant", **_fields_dict(self)}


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
        return {"kind": "ramp", **_fields_dict(self)}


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
        return {"kind": "step", **_fields_dict(self)}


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
        if not _is_integer(self.order) or self.order < 2:
            raise ValueError(f"Harmonic.order = {self.order!r} - must be an integer >= 2")
        object.__setattr__(self, "order", int(self.order))
        object.__setattr__(self, "ratio",
                           check_value("Harmonic.ratio", self.ratio, "-", "nonnegative"))
        object.__setattr__(self, "phase_rad",
                           check_value("Harmonic.phase_rad", self.phase_rad, "rad", "finite"))


#: Fault kinds by what they act on; see :class:`Fault` for each kind's ``value``.
SENSOR_FAULTS = ("sensor_gain", "sensor_bias", "sensor_dropout", "sensor_nan", "sensor_stuck",
                 "sensor_spikes", "sensor_saturation", "sensor_latency", "sensor_polarity")
TACHOMETER_FAULTS = ("tach_loss", "tach_phase_slip", "tach_zero_speed",
                     "tach_implausible_speed")
ACTUATOR_FAULTS = ("actuator_gain", "actuator_dead", "actuator_free", "actuator_bias",
                   "actuator_stuck", "actuator_polarity")
FAULT_KINDS = SENSOR_FAULTS + TACHOMETER_FAULTS + ACTUATOR_FAULTS
# kind -> (unit of value, check, default value); None = the kind takes no value
_FAULT_VALUE: dict[str, tuple[str, str, float] | None] = {
    "sensor_gain": ("-", "finite", 1.0), "sensor_bias": ("sensor unit", "finite", 0.0),
    "sensor_dropout": ("sensor unit", "finite", 0.0), "sensor_nan": None,
    "sensor_stuck": None, "sensor_spikes": ("sensor unit", "positive", math.nan),
    "sensor_saturation": ("sensor unit", "positive", math.nan),
    "sensor_latency": ("s", "nonnegative", math.nan), "sensor_polarity": None,
    "tach_loss": None, "tach_phase_slip": ("rad", "finite", math.nan),
    "tach_zero_speed": None, "tach_implausible_speed": ("-", "positive", math.nan),
    "actuator_gain": ("-", "finite", 1.0), "actuator_dead": None, "actuator_free": None,
    "actuator_bias": ("N m", "finite", math.nan), "actuator_stuck": None,
    "actuator_polarity": None,
}
#: Fraction of the samples that carry a spike in a ``sensor_spikes`` fault [-] (assumed:
#: isolated glitches, 1 in 50 samples; the spike signs are random, seeded).
SPIKE_FRACTION = 0.02


@dataclass(frozen=True)
class Fault:
    """A sensor, tachometer or actuator fault active over ``[time_s, end_s)``.

    Sensor faults act on the measurement the controller reads (the recorded plant
    outputs stay true), tachometer faults on the rotor phase and speed the controller
    reads (the plant is driven by the true ones), actuator faults on the torque that
    reaches the plant (the recorded ``command`` is the controller's).

    ============================  ==================================================
    kind                          effect (``value`` and its unit)
    ============================  ==================================================
    ``sensor_gain``               measurement times ``value`` [-]
    ``sensor_bias``               ``value`` added [sensor unit, N for F_net]
    ``sensor_dropout``            channel reads ``value`` (default 0) [sensor unit]
    ``sensor_nan``                channel reads NaN (no value)
    ``sensor_stuck``              channel holds its last reading before the onset
    ``sensor_spikes``             +-``value`` added on 2 % of the samples (seeded)
    ``sensor_saturation``         reading clipped to +-``value`` [sensor unit]
    ``sensor_latency``            reading delayed by ``value`` [s] (whole samples)
    ``sensor_polarity``           reading sign inverted (no value)
    ``tach_loss``                 phase reading frozen at the onset, speed reads 0
    ``tach_phase_slip``           ``value`` [rad] added to the phase reading
    ``tach_zero_speed``           speed reads 0 (phase still true)
    ``tach_implausible_speed``    speed reading times ``value`` [-]
    ``actuator_gain``             torque reaching the plant times ``value`` [-]
    ``actuator_dead``             no torque reaches the plant (motor without power)
    ``actuator_free``             the thesis's "runs free" (Appendix A): no torque,
                                  the rotor turns freely; same effect as ``dead`` on a
                                  torque-input plant, kept for the record's wording
    ``actuator_bias``             ``value`` [N m] added to the torque
    ``actuator_stuck``            torque held at its value before the onset
    ``actuator_polarity``         torque sign inverted (no value)
    ============================  ==================================================

    Attributes
    ----------
    kind : str
        One of :data:`FAULT_KINDS` (table above).
    time_s : float
        Onset [s].
    value : float | None
        The kind's value (table above); None = its default. Giving a value to a kind
        that takes none is an error (it would be ignored).
    channel : int | None
        Sensor (sensor faults) or actuator (actuator faults) index; None = all channels.
        Tachometer faults take no channel.
    end_s : float | None
        End [s] (exclusive); None = to the end of the run.
    """

    kind: str
    time_s: float
    value: float | None = None
    channel: int | None = None
    end_s: float | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.kind, str) or self.kind not in _FAULT_VALUE:
            raise ValueError(f"Fault.kind = {self.kind!r} - expected one of {list(FAULT_KINDS)}")
        object.__setattr__(self, "time_s",
                           check_value("Fault.time_s", self.time_s, "s", "nonnegative"))
        spec = _FAULT_VALUE[self.kind]
        if spec is None:
            if self.value is not None:
                raise ValueError(f"Fault.value = {self.value!r} given for kind {self.kind!r}, "
                                 "which takes no value (it would be ignored)")
        else:
            unit, check, default = spec
            if self.value is None:
                if math.isnan(default):
                    raise ValueError(f"Fault.value is required for kind {self.kind!r} "
                                     f"[{unit}]")
                object.__setattr__(self, "value", default)
            else:
                object.__setattr__(self, "value", check_value(
                    f"Fault.value ({self.kind})", self.value, unit, check))
        if self.channel is not None:
            if self.kind in TACHOMETER_FAULTS:
                raise ValueError(f"Fault.channel = {self.channel!r} given for the tachometer "
                                 f"fault {self.kind!r}, which has no channel")
            if isinstance(self.channel, bool) or not isinstance(self.channel, (int, np.integer)) \
                    or self.channel < 0:
                raise ValueError(f"Fault.channel = {self.channel!r} - must be a non-negative "
                                 "integer index [-]")
            object.__setattr__(self, "channel", int(self.channel))
        if self.end_s is not None:
            end = check_value("Fault.end_s", self.end_s, "s", "positive")
            if not end > self.time_s:
                raise ValueError(f"Fault.end_s = {end} s must be after Fault.time_s = "
                                 f"{self.time_s} s")
            object.__setattr__(self, "end_s", end)

    @property
    def target(self) -> str:
        """``"sensor"``, ``"tachometer"`` or ``"actuator"``."""
        return self.kind.split("_", 1)[0].replace("tach", "tachometer")

    def active(self, t: np.ndarray | float) -> np.ndarray:
        """Whether the fault is active at times ``t`` [s] (``time_s <= t < end_s``)."""
        t = np.asarray(t, dtype=float)
        on = t >= self.time_s
        return on if self.end_s is None else on & (t < self.end_s)

    def to_dict(self) -> dict[str, Any]:
        """JSON-able form (None entries omitted) that ``Fault(**d)`` reads back."""
        return {k: v for k, v in _fields_dict(self).items() if v is not None}


def _harmonic_from_dict(h: dict[str, Any]) -> Harmonic:
    unknown = set(h) - {"order", "ratio", "phase_rad"}
    if unknown or "order" not in h or "ratio" not in h:
        raise ValueError(f"Scenario.harmonics entry {h!r}: keys 'order', 'ratio' [-] and "
                         "optionally 'phase_rad' [rad]")
    return Harmonic(**h)


def _default_harmonics() -> tuple[Harmonic, ...]:
    # Section 6.1.2: the measured input contained harmonics; 4, 3, 2, 1 % (2nd..5th).
    return tuple(Harmonic(k, r) for k, r in ((2, 0.04), (3, 0.03), (4, 0.02), (5, 0.01)))


def _as_harmonic(h: Any) -> Harmonic:
    if isinstance(h, Harmonic):
        return h
    if isinstance(h, dict):
        return _harmonic_from_dict(h)
    try:
        return Harmonic(*h)
    except TypeError:
        raise ValueError(f"Scenario.harmonics entry {h!r}: expected Harmonic or "
                         "(order, ratio[, phase_rad])") from None


def _as_sequence(name: str, value: Any) -> tuple[Any, ...]:
    if isinstance(value, (str, bytes, dict)) or not hasattr(value, "__iter__"):
        raise ValueError(f"{name} = {value!r} - expected a sequence (tuple or list)")
    return tuple(value)


def _as_fault(f: Any) -> Fault:
    if isinstance(f, Fault):
        return f
    if isinstance(f, dict):
        unknown = set(f) - {"kind", "time_s", "value", "channel", "end_s"}
        if unknown:
            raise ValueError(f"Scenario.faults entry {f!r}: unknown key(s) {sorted(unknown)}")
        if "kind" not in f or "time_s" not in f:
            raise ValueError(f"Scenario.faults entry {f!r}: 'kind' and 'time_s' [s] are "
                             "required")
        return Fault(**f)
    raise ValueError(f"Scenario.faults entry {f!r}: expected a Fault or a dict")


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
        harmonics = tuple(_as_harmonic(h) for h in _as_sequence("Scenario.harmonics",
                                                                 self.harmonics))
        orders = [h.order for h in harmonics]
        if len(set(orders)) != len(orders):
            raise ValueError(f"Scenario.harmonics: repeated orders {orders}")
        object.__setattr__(self, "harmonics", harmonics)
        if not isinstance(self.rotor_speed, (ConstantSpeed, SpeedRamp, SpeedStep)):
            raise ValueError(f"Scenario.rotor_speed = {self.rotor_speed!r} - expected "
                             "ConstantSpeed, SpeedRamp or SpeedStep")
        if not _is_integer(self.seed) or self.seed < 0:
            raise ValueError(f"Scenario.seed = {self.seed!r} - must be a non-negative integer")
        object.__setattr__(self, "seed", int(self.seed))
        object.__setattr__(self, "faults", tuple(_as_fault(f) for f in _as_sequence(
            "Scenario.faults", self.faults)))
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
            active = f.active(t)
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
            "harmonics": [_fields_dict(h) for h in self.harmonics],
            "offset_torque_nm": self.offset_torque_nm,
            "rotor_speed": self.rotor_speed.to_dict(),
            "noise": self.noise,
            "seed": self.seed,
            "force_amplitude_n": self.force_amplitude_n,
            "faults": [f.to_dict() for f in self.faults],
            "hub_loads": [[[c.real, c.imag] for c in row] for row in self.hub_loads],
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "Scenario":
        """Inverse of :meth:`to_dict`; an unknown key is an error naming it."""
        if not isinstance(data, dict):
            raise ValueError(f"Scenario.from_dict: expected a dict, got {type(data).__name__}")
        data = dict(data)
        known = {f.name for f in fields(cls)}
        unknown = set(data) - known
        if unknown:
            raise ValueError(f"Scenario: unknown key(s) {sorted(unknown)}; known: "
                             f"{sorted(known)}")
        speed = data.pop("rotor_speed", {"kind": "constant"})
        if not isinstance(speed, dict):
            raise ValueError(f"Scenario.rotor_speed = {speed!r}: expected a table/dict with "
                             "'kind'")
        speed = dict(speed)
        kind = speed.pop("kind", "constant")
        if kind not in _SCHEDULES:
            raise ValueError(f"Scenario.rotor_speed.kind = {kind!r} - expected one of "
                             f"{sorted(_SCHEDULES)}")
        try:
            data["rotor_speed"] = _SCHEDULES[kind](**speed)
        except TypeError as exc:
            raise ValueError(f"Scenario.rotor_speed ({kind}): {exc}") from None
        data["harmonics"] = tuple(h if not isinstance(h, dict) else _harmonic_from_dict(h)
                                  for h in _as_sequence("Scenario.harmonics",
                                                        data.get("harmonics", ())))
        data["faults"] = tuple(_as_sequence("Scenario.faults", data.get("faults", ())))
        data["hub_loads"] = tuple(tuple(complex(re, im) for re, im in row)
                                  for row in data.get("hub_loads", ()))
        return cls(**data)

    # ---- TOML ------------------------------------------------------------------------
    def to_toml(self) -> str:
        """TOML text (SI units) that :meth:`from_toml` / :meth:`load_toml` read back:
        top-level scalars, ``[rotor_speed]``, ``[[harmonics]]`` and ``[[faults]]``."""
        from acsr.params import _toml_value as _float_value

        def _toml_value(v: Any) -> str:  # integers stay integers (channel, order, seed)
            if isinstance(v, (int, np.integer)) and not isinstance(v, bool):
                return str(int(v))
            return _float_value(v)

        d = self.to_dict()
        lines = [f"{k} = {_toml_value(v)}" for k, v in d.items()
                 if not isinstance(v, (dict, list))]
        if d["hub_loads"]:  # (n_orders, 6) of [re, im] pairs, an array of arrays
            lines.append("hub_loads = " + json.dumps(d["hub_loads"]))
        lines += ["", "[rotor_speed]"] + [f"{k} = {_toml_value(v)}"
                                          for k, v in d["rotor_speed"].items()]
        for table in ("harmonics", "faults"):
            for entry in d[table]:
                lines += ["", f"[[{table}]]"] + [f"{k} = {_toml_value(v)}"
                                                 for k, v in entry.items()]
        return "\n".join(lines) + "\n"

    @classmethod
    def from_toml(cls, text: str) -> "Scenario":
        """A scenario from TOML text (the layout of :meth:`to_toml`; every key optional)."""
        import tomllib

        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise ValueError(f"Scenario TOML: {exc}") from None
        return cls.from_dict(data)

    @classmethod
    def load_toml(cls, path: Any) -> "Scenario":
        """Read a scenario from a TOML file; errors name the file."""
        from pathlib import Path

        path = Path(path)
        try:
            return cls.from_toml(path.read_text())
        except (OSError, ValueError) as exc:
            raise ValueError(f"{path}: {exc}") from None

    def save_toml(self, path: Any) -> Any:
        """Write :meth:`to_toml` to ``path`` atomically; return the path."""
        from acsr._io import atomic_write_text

        return atomic_write_text(path, self.to_toml())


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
