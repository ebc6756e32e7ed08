"""The contracts between plants, controllers and the loop.

``plants`` and ``controllers`` never import each other; both implement the protocols
here, and :func:`acsr.loop.simulate` joins them.

Drive
    The gearbox motion over one sample interval, as harmonic series in the rotor phase:
    ``x(t) = sum_k amplitudes[k] * sin(orders[k] * (phase0 + omega * (t - t0)) + phases[k])``
    where ``omega`` is the blade-passing angular rate [rad/s] held over the interval and
    ``phase0`` the blade-passing phase at ``t0`` [rad]. Plants evaluate x, x_dot, x_ddot
    analytically inside their compiled integrator.
Plant
    ``reset(scenario) -> state``; ``advance(state, t0, dt, command, drive) ->
    (state, outputs)``; named ``input_names`` (actuator commands), ``output_names`` (all
    recorded outputs), ``sensor_names`` (the subset a controller measures),
    ``state_names``; ``controller_info_data()`` with the model knowledge a controller may
    use (e.g. the nominal secondary path). Optionally ``advance_many(state, t0, dt,
    commands, phase0, omega, orders, amplitudes, phases) -> (state, outputs)`` runs
    ``n`` samples open loop in one compiled call (``commands`` (n, n_act), ``phase0`` and
    ``omega`` (n,), outputs (n, n_out) at the end of each sample, a new array that the
    caller keeps: :func:`acsr.loop.run_open_loop` records it without a copy); the loop
    uses it when no controller has to run between samples (passive runs, batches,
    benchmarks).
Controller
    ``reset(info)`` once, ``step(t, rotor_phase, rotor_speed, measurement) -> command``
    each sample, ``diagnostics() -> dict`` of what is worth recording.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable, Mapping, NamedTuple, Protocol, runtime_checkable

import numpy as np

__all__ = ["Drive", "ControllerInfo", "Controller", "Plant", "SecondaryPathModel"]


class Drive(NamedTuple):
    """Gearbox displacement over one sample interval (see module docstring).

    Attributes
    ----------
    phase0 : float
        Blade-passing (fundamental) phase at the start of the interval [rad].
    omega : float
        Fundamental angular rate, constant over the interval [rad/s].
    orders : np.ndarray
        Harmonic orders, shape (n,), float (1.0 = fundamental).
    amplitudes : np.ndarray
        Displacement amplitude of each order [m], shape (n,).
    phases : np.ndarray
        Phase of each order [rad], shape (n,).
    force_amplitudes : np.ndarray | None
        Optional gearbox force input per order [N] (force-driven plants), shape (n,).
    hub_loads : np.ndarray | None
        Optional rotor-hub load vector per order for airframe plants, complex, shape
        (n, 6): forces F_x, F_y, F_z [N] and moments M_x, M_y, M_z [N m]; component j of
        order k is ``Im(hub_loads[k, j] * exp(1j * orders[k] * phi(t)))``, i.e.
        ``|H| sin(orders[k] phi + angle(H))`` like the displacement series.
    """

    phase0: float
    omega: float
    orders: np.ndarray
    amplitudes: np.ndarray
    phases: np.ndarray
    force_amplitudes: np.ndarray | None = None
    hub_loads: np.ndarray | None = None


#: frequencies [Hz], shape (m,) -> complex gains, shape (m, n_sensors, n_actuators),
#: sensor units per N m of command.
SecondaryPathModel = Callable[[np.ndarray], np.ndarray]


@dataclass(frozen=True)
class ControllerInfo:
    """What a controller is told once, in ``reset(info)``.

    Attributes
    ----------
    sample_rate_hz : float
        Controller sample rate [Hz].
    harmonics : tuple[int, ...]
        Orders of the blade-passing frequency to control, e.g. (1, 2, 3, 4, 5).
    n_actuators, n_sensors : int
        Channel counts.
    torque_limit_nm : float
        Peak |command| per actuator [N m]; a controller never exceeds it.
    rms_torque_limit_nm : float
        Continuous (thermal) RMS torque limit per actuator [N m].
    offset_torque_nm : float
        The scenario's mean (bias) torque [N m], to which a passive or safe controller
        falls back.
    nominal_frequency_hz : float
        Blade-passing frequency at nominal rotor speed [Hz].
    secondary_path : SecondaryPathModel | None
        The plant's nominal model of sensor response per unit command, if it has one.
    plant_data : Mapping[str, Any]
        Further model knowledge published by the plant (e.g. ``motor_inertia`` [kg m^2]),
        for model-based constraints; keys documented by each plant.
    seed : int | None
        Seed for any randomness in the controller (probe signals).
    """

    sample_rate_hz: float
    harmonics: tuple[int, ...] = (1, 2, 3, 4, 5)
    n_actuators: int = 1
    n_sensors: int = 1
    torque_limit_nm: float = 6.0
    rms_torque_limit_nm: float = 2.1
    offset_torque_nm: float = -1.0
    nominal_frequency_hz: float = 20.0
    secondary_path: SecondaryPathModel | None = None
    plant_data: Mapping[str, Any] = field(default_factory=dict)
    seed: int | None = None

    def __post_init__(self) -> None:
        from acsr.params import check_int, check_value

        for name, unit, check in (("sample_rate_hz", "Hz", "positive"),
                                  ("torque_limit_nm", "N m", "positive"),
                                  ("rms_torque_limit_nm", "N m", "positive"),
                                  ("offset_torque_nm", "N m", "finite"),
                                  ("nominal_frequency_hz", "Hz", "positive")):
            object.__setattr__(self, name, check_value(f"ControllerInfo.{name}",
                                                       getattr(self, name), unit, check))
        for name in ("n_actuators", "n_sensors"):
            object.__setattr__(self, name, check_int(f"ControllerInfo.{name}",
                                                     getattr(self, name), "-", 1))
        hs = self.harmonics
        if isinstance(hs, (str, bytes)) or not hasattr(hs, "__iter__") or not tuple(hs):
            raise ValueError(f"ControllerInfo.harmonics = {hs!r}: a non-empty sequence of "
                             "integer orders >= 1 [-]")
        hs = tuple(check_int("ControllerInfo.harmonics entry", h, "-", 1) for h in hs)
        if len(set(hs)) != len(hs):
            raise ValueError(f"ControllerInfo.harmonics = {self.harmonics!r}: repeated orders")
        object.__setattr__(self, "harmonics", hs)
        f_top = max(hs) * self.nominal_frequency_hz
        if not f_top < self.sample_rate_hz / 2.0:
            raise ValueError(f"ControllerInfo.harmonics = {hs}: order {max(hs)} at "
                             f"{f_top} Hz is at or above the Nyquist frequency "
                             f"{self.sample_rate_hz / 2.0} Hz")
        if self.rms_torque_limit_nm > self.torque_limit_nm:
            raise ValueError(f"ControllerInfo.rms_torque_limit_nm = {self.rms_torque_limit_nm} "
                             f"N m exceeds torque_limit_nm = {self.torque_limit_nm} N m")
        if self.secondary_path is not None and not callable(self.secondary_path):
            raise ValueError(f"ControllerInfo.secondary_path = {self.secondary_path!r}: a "
                             "callable f [Hz] -> (m, n_s, n_a) gains, or None")
        if not isinstance(self.plant_data, Mapping):
            raise ValueError(f"ControllerInfo.plant_data = {self.plant_data!r}: a mapping")
        if self.seed is not None:
            object.__setattr__(self, "seed", check_int("ControllerInfo.seed", self.seed, "-", 0))
        if abs(self.offset_torque_nm) > self.torque_limit_nm:
            raise ValueError(
                f"ControllerInfo.offset_torque_nm = {self.offset_torque_nm} N m exceeds "
                f"torque_limit_nm = {self.torque_limit_nm} N m"
            )


@runtime_checkable
class Controller(Protocol):
    """A sampled-data controller (see module docstring)."""

    def reset(self, info: ControllerInfo) -> None: ...

    def step(self, t: float, rotor_phase: float, rotor_speed: float,
             measurement: np.ndarray) -> np.ndarray: ...

    def diagnostics(self) -> dict[str, Any]: ...


@runtime_checkable
class Plant(Protocol):
    """A plant the loop can integrate one sample interval at a time."""

    input_names: tuple[str, ...]
    output_names: tuple[str, ...]
    sensor_names: tuple[str, ...]
    state_names: tuple[str, ...]

    def reset(self, scenario: Any) -> np.ndarray: ...

    def advance(self, state: np.ndarray, t0: float, dt: float, command: np.ndarray,
                drive: Drive) -> tuple[np.ndarray, np.ndarray]: ...

    def controller_info_data(self) -> dict[str, Any]: ...
