"""The sampled-data closed loop: scenario -> (plant <-> controller) -> Result.

At each sample instant ``t_k = k / fs`` the controller reads the measurement (the plant's
sensor outputs at ``t_k`` plus noise and faults) and returns a command; the command is held
(zero-order hold) while the plant integrates the interval ``[t_k, t_k + dt]`` with its
compiled integrator. ``controller=None`` is the passive device (the scenario's offset
torque only); it uses the plant's one-call ``advance_many`` when the plant has one.

Recording (see :mod:`acsr.results`): row k of every signal belongs to the end of interval k,
``time[k] = (k + 1) dt``: plant outputs at that instant, the measurement derived from them
(read by the controller at the next step), the command held over the interval, the
unwrapped blade-passing phase at ``time[k]`` and the rate held over the interval.

The measurement at ``t_0 = 0`` comes from the plant's optional ``outputs(state)`` method
(outputs of a state, without integrating); a plant without it gives zeros at ``t_0``.

Noise and faults act in one place, :class:`acsr._faults.FaultModel`, for the closed and
the open loop alike: sensor faults on the measurement, tachometer faults on the phase and
speed the controller reads, actuator faults on the torque that reaches the plant (the
``command`` recorded is the controller's; ``applied_torque``, ``tach_phase`` and
``tach_speed`` are recorded when such faults exist).

Limits and baseline come from the plant (:func:`plant_limits`: its
``controller_info_data()`` keys ``torque_limit_nm``, ``rms_torque_limit_nm``,
``baseline_stiffness_n_per_m``, ``baseline_damping_n_s_per_m``; the Table 5.2 rig's for a
plant that publishes none). A requested limit may lower the plant's, not exceed it.

A run that fails (non-finite plant output, found at the sample where it appears; plant
integrator failure; controller exception; bad command) keeps what it has: the
:class:`SimulationError` carries ``result``, the signals of every completed sample with
``metadata["failed"] = True``, the error and its time; ``on_error="return"`` returns that
result instead of raising.
"""

from __future__ import annotations

import inspect
import math
import time as _time
from typing import Any, Sequence

import numpy as np

from acsr._faults import FaultModel
from acsr.errors import CommandError, SimulationError
from acsr.params import check_value
from acsr.protocols import ControllerInfo, Drive
from acsr.results import Result
from acsr.scenarios import Scenario

__all__ = ["simulate", "simulate_many", "BlockRequest", "run_open_loop", "passive_result",
           "controller_info", "plant_limits", "RIG_LIMITS",
           "SimulationError", "CommandError",
           "describe"]


def describe(obj: Any) -> dict[str, Any]:
    """A JSON-able description of a plant or controller: its class name and, where it
    has one, ``describe()`` / ``to_dict()`` / ``params.to_dict()``."""
    if obj is None:
        return {"name": "Passive (offset torque only)"}
    out: dict[str, Any] = {"name": type(obj).__name__, "module": type(obj).__module__}
    for attr in ("describe", "to_dict"):
        fn = getattr(obj, attr, None)
        if callable(fn):
            try:
                d = fn()
            except TypeError:
                continue
            if isinstance(d, dict):
                out.update(d)
                return out
    params = getattr(obj, "params", None)
    if params is not None and hasattr(params, "to_dict"):
        out["params"] = params.to_dict()
    return out


def _plant_name(plant: Any) -> str:
    return type(plant).__name__


def _first_nonfinite(block: np.ndarray) -> tuple[int, list[int]]:
    bad = ~np.isfinite(block)
    row = int(np.argmax(bad.any(axis=1)))
    return row, [int(c) for c in np.flatnonzero(bad[row])]


def _failure_state(plant: Any, exc: BaseException) -> dict[str, float]:
    """The named state a plant's exception carries (``exc.state``), if any."""
    state = getattr(exc, "state", None)
    if state is None or not hasattr(plant, "state_names"):
        return {}
    return {n: float(v) for n, v in zip(plant.state_names, np.ravel(state))}


def _initial_outputs(plant: Any, state: np.ndarray, n_out: int) -> np.ndarray:
    fn = getattr(plant, "outputs", None)
    if callable(fn):
        try:
            y = np.asarray(fn(state), dtype=float).reshape(-1)
            if y.shape == (n_out,):
                return y
        except TypeError:
            pass
    return np.zeros(n_out)



#: Table 5.2 rig (KBMS 17x01C motor, 14.6 kN/mm flex plate, eq 6.1's 40 kN s/m): the
#: limits and baseline used for a plant that publishes none of its own.
RIG_LIMITS = {"torque_limit_nm": 6.0, "rms_torque_limit_nm": 2.1,
              "baseline_stiffness_n_per_m": 14.6e6, "baseline_damping_n_s_per_m": 40e3}
# contract key -> older keys plants already publish (ResonantEHA: MotorParams ratings)
_LIMIT_ALIASES = {"torque_limit_nm": ("peak_torque",),
                  "rms_torque_limit_nm": ("continuous_torque",),
                  "baseline_stiffness_n_per_m": ("strut_stiffness",),
                  "baseline_damping_n_s_per_m": ()}


def plant_limits(plant: Any) -> dict[str, Any]:
    """Torque limits and baseline strut of ``plant`` from its ``controller_info_data()``.

    Keys (the contract): ``torque_limit_nm`` (peak per actuator [N m]),
    ``rms_torque_limit_nm`` (continuous per actuator [N m]), ``baseline_stiffness_n_per_m``
    [N/m], ``baseline_damping_n_s_per_m`` [N s/m]; for plants that publish the motor
    ratings and strut under their parameter names, ``peak_torque``, ``continuous_torque``
    and ``strut_stiffness`` are read. Whatever the plant publishes neither way falls back
    to :data:`RIG_LIMITS` (the Table 5.2 proof-of-concept rig); ``source`` says which
    entries came from the plant (``"plant"``) and which from the rig.
    """
    data = dict(plant.controller_info_data()) if hasattr(plant, "controller_info_data") else {}
    out: dict[str, Any] = {}
    source: dict[str, str] = {}
    for key, default in RIG_LIMITS.items():
        for name in (key,) + _LIMIT_ALIASES[key]:
            if name in data and data[name] is not None:
                out[key] = check_value(f"{_plant_name(plant)}.controller_info_data()[{name!r}]",
                                       data[name], "N m" if "torque" in key else
                                       ("N/m" if "stiff" in key else "N s/m"))
                source[key] = "plant"
                break
        else:
            out[key] = default
            source[key] = "Table 5.2 rig (plant publishes none)"
    out["source"] = source
    return out


def _resolve_limits(plant: Any, torque_limit_nm: float | None,
                    rms_torque_limit_nm: float | None) -> tuple[float, float, dict[str, Any]]:
    lim = plant_limits(plant)
    peak, rms = lim["torque_limit_nm"], lim["rms_torque_limit_nm"]
    if torque_limit_nm is not None:
        req = check_value("torque_limit_nm", torque_limit_nm, "N m")
        if req > peak * (1 + 1e-12):
            raise ValueError(f"torque_limit_nm = {req} N m exceeds the motor's peak torque of "
                             f"{peak} N m ({_plant_name(plant)}, "
                             f"{lim['source']['torque_limit_nm']})")
        peak = req
    if rms_torque_limit_nm is not None:
        req = check_value("rms_torque_limit_nm", rms_torque_limit_nm, "N m")
        if req > lim["rms_torque_limit_nm"] * (1 + 1e-12):
            raise ValueError(f"rms_torque_limit_nm = {req} N m exceeds the motor's continuous "
                             f"torque of {lim['rms_torque_limit_nm']} N m ({_plant_name(plant)})")
        rms = req
    return peak, rms, lim


def _check_harmonics(harmonics: Any, scenario: Scenario, fs: float) -> tuple[int, ...]:
    """Controlled orders: a non-empty sequence of distinct integers >= 1 whose highest
    frequency (at the scenario's fastest rotor speed) lies below Nyquist."""
    if isinstance(harmonics, (str, bytes)) or not hasattr(harmonics, "__iter__"):
        raise ValueError(f"harmonics = {harmonics!r} - a sequence of integer orders [-]")
    hs = tuple(harmonics)
    if not hs:
        raise ValueError("harmonics = () - at least one order [-]")
    for h in hs:
        if isinstance(h, (bool, np.bool_)) or not isinstance(h, (int, np.integer, float,
                                                                  np.floating)) \
                or not math.isfinite(float(h)) or float(h) != int(h) or h < 1:
            raise ValueError(f"harmonics = {harmonics!r} - entry {h!r} is not an integer "
                             "order >= 1 [-] (non-integers are not truncated)")
    hs = tuple(int(h) for h in hs)
    if len(set(hs)) != len(hs):
        raise ValueError(f"harmonics = {harmonics!r} - repeated orders")
    _check_nyquist("harmonics", max(hs), scenario, fs)
    return hs


def _check_nyquist(name: str, order: float, scenario: Scenario, fs: float) -> None:
    t = np.linspace(0.0, scenario.duration_s, 257)
    f_max = float(np.max(scenario.frequency(t))) * order
    if not f_max < fs / 2.0:
        raise ValueError(f"{name}: order {order:g} at up to {f_max:.6g} Hz is at or above the "
                         f"Nyquist frequency {fs / 2.0:.6g} Hz of sample_rate_hz = {fs} Hz")


class _Setup:
    """Everything simulate and run_open_loop share: time base, drive, noise, faults."""

    def __init__(self, plant: Any, scenario: Scenario, sample_rate_hz: float,
                 record: str | Sequence[str], t0: float = 0.0) -> None:
        if not isinstance(scenario, Scenario):
            raise ValueError(f"scenario must be an acsr.Scenario, got {scenario!r} "
                             f"({type(scenario).__name__}); e.g. Scenario(frequency_hz=20.0)")
        self.fs = check_value("sample_rate_hz", sample_rate_hz, "Hz")
        self.dt = 1.0 / self.fs
        self.n = scenario.n_samples(self.fs)
        for attr in ("input_names", "output_names", "sensor_names", "reset", "advance"):
            if not hasattr(plant, attr):
                raise ValueError(f"plant {_plant_name(plant)} lacks {attr!r}; see "
                                 "acsr.protocols.Plant")
        if scenario.force_amplitude_n > 0.0 and not getattr(plant, "accepts_force_input",
                                                             False):
            raise ValueError(f"Scenario.force_amplitude_n = {scenario.force_amplitude_n} N but "
                             f"plant {_plant_name(plant)} is displacement-driven (it declares "
                             "no accepts_force_input): the force would be ignored")
        if len(scenario.hub_loads) and not getattr(plant, "accepts_hub_loads", False):
            raise ValueError(f"Scenario.hub_loads given ({len(scenario.hub_loads)} orders) but "
                             f"plant {_plant_name(plant)} takes no hub loads (it declares no "
                             "accepts_hub_loads): they would be ignored")
        if scenario.amplitude_m > 0.0 and not getattr(plant, "accepts_displacement_input",
                                                      True):
            raise ValueError(f"Scenario.amplitude_m = {scenario.amplitude_m} m but plant "
                             f"{_plant_name(plant)} is driven by hub loads, not a gearbox "
                             "displacement: it would be ignored (plants.hub_load_scenario "
                             "sets amplitude_m = 0)")
        if not len(scenario.hub_loads) and getattr(plant, "accepts_hub_loads", False) \
                and not getattr(plant, "accepts_displacement_input", True):
            raise ValueError(f"plant {_plant_name(plant)} is driven by hub loads and the "
                             "scenario has none (Scenario.hub_loads empty): build it with "
                             "plants.hub_load_scenario(hub, orders, ...)")
        _check_nyquist("Scenario.harmonics", float(np.max(scenario.orders)), scenario, self.fs)
        self.output_names = tuple(plant.output_names)
        self.sensor_names = tuple(plant.sensor_names)
        self.n_act = len(plant.input_names)
        self.n_out = len(self.output_names)
        missing = [s for s in self.sensor_names if s not in self.output_names]
        if missing:
            raise ValueError(f"plant {_plant_name(plant)}: sensors {missing} not in outputs")
        self.sensor_idx = np.array([self.output_names.index(s) for s in self.sensor_names])
        # the same columns as a slice where they are contiguous (a view, not a gather)
        i0 = int(self.sensor_idx[0]) if self.sensor_idx.size else 0
        self.sensor_cols = (slice(i0, i0 + self.sensor_idx.size)
                            if np.array_equal(self.sensor_idx,
                                              np.arange(i0, i0 + self.sensor_idx.size))
                            else self.sensor_idx)
        self.n_sen = len(self.sensor_names)
        if isinstance(record, str):
            if record == "all":
                rec = self.output_names
            elif record == "sensors":
                rec = self.sensor_names
            else:
                rec = (record,)
        elif hasattr(record, "__iter__"):
            rec = tuple(record)
        else:
            raise ValueError(f"record = {record!r} - 'all', 'sensors' or a sequence of output "
                             "names")
        unknown = [r for r in rec if r not in self.output_names]
        if unknown:
            raise ValueError(f"record: unknown output(s) {unknown}; plant outputs are "
                             f"{list(self.output_names)}")
        self.record_idx = np.array([self.output_names.index(r) for r in rec], dtype=int)
        self.record_names = tuple(rec)

        t = check_value("t0", t0, "s", "finite") + np.arange(self.n) * self.dt  # starts
        self.t_start = t
        self.phase_start = scenario.phase(t)  # unwrapped
        self.phase_end = scenario.phase(t + self.dt)
        self.omega = (self.phase_end - self.phase_start) / self.dt  # exact end phase
        self.orders = scenario.orders
        self.amplitudes = scenario.amplitudes
        self.phases = scenario.phases
        self.force = scenario.force_amplitudes
        # measurements at t_0 .. t_n (the last one is recorded, not read by the controller)
        t_meas = t0 + np.arange(self.n + 1) * self.dt
        self.faults = FaultModel(scenario, t_meas, t, self.phase_start, self.omega,
                                 self.n_sen, self.n_act, self.dt, scenario.offset_torque_nm)

    def signals(self, outputs: np.ndarray, meas: np.ndarray, commands: np.ndarray,
                applied: np.ndarray | None, n: int) -> dict[str, np.ndarray]:
        """The recorded signals of the first ``n`` samples (see :mod:`acsr.results`)."""
        sig = {name: outputs[:n, i] for name, i in zip(self.record_names, self.record_idx)}
        sig["measurement"] = meas[1:n + 1]
        sig["command"] = commands[:n]
        sig["rotor_phase"] = self.phase_end[:n]
        sig["rotor_speed"] = self.omega[:n]
        fm = self.faults
        if fm.has_tach:  # what the controller read at the start of each interval
            sig["tach_phase"] = fm.tach_phase[:n]
            sig["tach_speed"] = fm.tach_speed[:n]
        if applied is not None and fm.has_actuator_faults:
            sig["applied_torque"] = applied[:n]
        return sig

    def metadata(self, plant: Any, controller: Any, scenario: Scenario) -> dict[str, Any]:
        return {
            "plant": describe(plant),
            "controller": describe(controller),
            "scenario": scenario.to_dict(),
            "sample_rate_hz": self.fs,
            "output_names": list(self.output_names),
            "sensor_names": list(self.sensor_names),
            "input_names": list(plant.input_names),
            "faults": self.faults.windows,
            "units": _signal_units(plant, self.output_names, self.sensor_names),
        }


def _signal_units(plant: Any, outputs: Sequence[str], sensors: Sequence[str]
                  ) -> dict[str, str]:
    """Units of the recorded plant signals from the plant's ``output_units`` (a mapping
    output name -> unit; a plant without one records none), and of ``measurement`` when
    every sensor has the same unit (:meth:`acsr.results.Result.units` reads them)."""
    known = getattr(plant, "output_units", None) or {}
    out = {str(n): str(known[n]) for n in outputs if n in known}
    su = {out.get(s) for s in sensors}
    if len(su) == 1 and None not in su:
        out["measurement"] = su.pop()
    return out


def _nonfinite_error(setup: _Setup, outputs: np.ndarray, k: int, plant: Any
                     ) -> SimulationError:
    """SimulationError for the non-finite output row ``k`` (end of interval k)."""
    row = outputs[k]
    cols = [int(c) for c in np.flatnonzero(~np.isfinite(row))]
    t = (k + 1) * setup.dt + setup.t_start[0]
    sig = {setup.output_names[c]: float(row[c]) for c in cols}
    last = ({n: float(v) for n, v in zip(setup.output_names, outputs[k - 1])} if k > 0
            else {})
    return SimulationError(
        f"plant {_plant_name(plant)} produced non-finite outputs at t = {t:.6f} s: {sig}; "
        f"last finite outputs at t = {t - setup.dt:.6f} s: {last}", t, sig)


def _failed_result(setup: _Setup, plant: Any, controller: Any, scenario: Scenario,
                   exc: SimulationError, outputs: np.ndarray, meas: np.ndarray,
                   commands: np.ndarray, applied: np.ndarray | None, n_done: int,
                   extra: dict[str, Any]) -> Result:
    """The run up to the failure: the ``n_done`` completed samples, marked failed."""
    meta = setup.metadata(plant, controller, scenario)
    meta.update(extra)
    meta.update({"failed": True, "error": str(exc), "error_type": type(exc).__name__,
                 "error_time_s": float(exc.time), "completed_samples": int(n_done)})
    sig = setup.signals(outputs, meas, commands, applied, n_done)
    return Result(setup.t_start[:n_done] + setup.dt, sig, meta)


def run_open_loop(plant: Any, scenario: Scenario, commands: np.ndarray | None = None,
                  sample_rate_hz: float = 2000.0, record: str | Sequence[str] = "all",
                  controller_name: str | None = None, initial_state: np.ndarray | None = None,
                  t0: float = 0.0) -> Result:
    """Run the plant open loop with a known command sequence (passive, benchmarks).

    Uses the plant's ``advance_many`` (one compiled call) when present, otherwise a loop
    over ``advance``. Noise and faults act as in :func:`simulate` (the same
    :class:`~acsr._faults.FaultModel`): actuator faults on the torque that reaches the
    plant, sensor faults on the recorded ``measurement``.

    Parameters
    ----------
    plant : Plant
        The plant (acsr.protocols.Plant).
    scenario : Scenario
        Excitation, duration and offset torque.
    commands : np.ndarray | None
        Command per interval, shape (n, n_actuators) or (n,) [N m]; None = the scenario's
        offset torque throughout.
    sample_rate_hz : float
        Sample (hold) rate [Hz].
    record : "all" | "sensors" | sequence of str
        Plant outputs to keep.
    controller_name : str | None
        Name stored in the metadata.
    initial_state : np.ndarray | None
        Start from this plant state instead of ``plant.reset(scenario)`` (e.g. to hold a
        setting after a search, continuing the rig's state).
    t0 : float
        Start time [s]; the scenario's phase and schedules are evaluated from ``t0`` for
        ``scenario.duration_s``.

    Returns
    -------
    Result

    Raises
    ------
    SimulationError
        Non-finite plant outputs or a plant failure; ``exc.result`` holds the samples
        before the first non-finite one (a failed ``advance_many`` call returns nothing,
        so its partial result is empty).
    """
    setup = _Setup(plant, scenario, sample_rate_hz, record, t0)
    n, n_act = setup.n, setup.n_act
    if commands is None:
        cmd = np.full((n, n_act), scenario.offset_torque_nm)
    else:
        try:
            arr = np.asarray(commands, dtype=float)
        except (TypeError, ValueError):
            raise ValueError(f"commands = {commands!r} - numeric array [N m]") from None
        cmd = arr.reshape(n, -1) if arr.ndim == 1 and arr.size == n else arr
        if cmd.shape != (n, n_act):
            raise ValueError(f"commands has shape {np.shape(commands)}; expected ({n}, {n_act})")
        if not np.isfinite(cmd).all():
            raise ValueError("commands contains non-finite values [N m]")
    fm = setup.faults
    applied = fm.applied(0, n, cmd) if fm.has_actuator_faults else cmd
    if initial_state is None:
        state = np.asarray(plant.reset(scenario), dtype=float)
    else:
        state = np.array(initial_state, dtype=float)
    y0 = _initial_outputs(plant, state, setup.n_out)
    cols = setup.sensor_cols
    hist = np.empty((n + 1, setup.n_sen))
    hist[0] = y0[cols]
    meta_extra = {"final_state": None}
    done = 0
    outputs = None
    try:
        if hasattr(plant, "advance_many") and setup.force is None:
            # (advance_many carries no gearbox force input: force scenarios use advance)
            state, out = plant.advance_many(state, setup.t_start[0], setup.dt, applied,
                                            setup.phase_start,
                                            setup.omega, setup.orders, setup.amplitudes,
                                            setup.phases)
            outputs = np.asarray(out, dtype=float)  # (kept, not copied)
            if outputs.shape != (n, setup.n_out):
                raise ValueError(f"plant {_plant_name(plant)}.advance_many returned outputs "
                                 f"of shape {np.shape(out)}; expected ({n}, {setup.n_out})")
            done = n
        else:
            outputs = np.full((n, setup.n_out), np.nan)
            orders, amps, phs, force = setup.orders, setup.amplitudes, setup.phases, setup.force
            for k in range(n):
                drive = Drive(setup.phase_start[k], setup.omega[k], orders, amps, phs, force)
                state, outputs[k] = plant.advance(state, setup.t_start[k], setup.dt,
                                                  applied[k], drive)
                done = k + 1
        if not np.isfinite(outputs[:done]).all():  # (one pass; the row only if needed)
            done = int(np.argmax(~np.isfinite(outputs[:done]).all(axis=1)))
            raise _nonfinite_error(setup, outputs, done, plant)
    except (RuntimeError, ArithmeticError) as exc:
        if not isinstance(exc, SimulationError):
            exc = SimulationError(f"plant {_plant_name(plant)} failed in an open-loop run of "
                                  f"{scenario.duration_s} s: {exc}",
                                  float(getattr(exc, "time", math.nan)),
                                  _failure_state(plant, exc))
        if outputs is None:
            outputs = np.full((n, setup.n_out), np.nan)
        hist[1:done + 1] = outputs[:done, cols]
        meas = np.full((n + 1, setup.n_sen), np.nan)
        meas[:done + 1] = fm.measure(0, done + 1, hist)
        exc.result = _failed_result(setup, plant, None, scenario, exc, outputs, meas, cmd,
                                    applied, done, {})
        raise exc from exc.__cause__ if exc.__cause__ else None
    hist[1:] = outputs[:, cols]
    # no sensor faults or noise: the measurement is the sensor outputs (hist is not
    # used again, so it is the record itself, as FaultModel.measure_one does per sample)
    clean = not fm.has_sensor_faults and fm.noise is None
    meas = hist if clean else fm.measure(0, n + 1, hist)
    signals = setup.signals(outputs, meas, cmd, applied, n)
    meta = setup.metadata(plant, None, scenario)
    meta_extra["final_state"] = np.asarray(state, dtype=float).tolist()
    meta.update(meta_extra)
    meta["failed"] = False
    if controller_name is not None:
        meta["controller"] = {"name": controller_name}
    return Result(setup.t_start + setup.dt, signals, meta)


def passive_result(plant: Any, scenario: Scenario, outputs: np.ndarray,
                   final_state: np.ndarray, sample_rate_hz: float = 2000.0,
                   record: str | Sequence[str] = "all") -> Result | None:
    """The :class:`Result` :func:`run_open_loop` returns for the passive run (the
    scenario's offset torque throughout, ``initial_state`` and ``t0`` not given) of
    ``plant``, from that run's plant ``outputs`` (n, n_outputs) and ``final_state``
    computed elsewhere (e.g. ``plants.simulate_batch`` for many plants at once; the same
    compiled integration, so the same bits). None when the outputs are not finite or the
    scenario has faults or a gearbox force (:func:`run_open_loop` handles those, and
    raises as it does)."""
    setup = _Setup(plant, scenario, sample_rate_hz, record)
    n = setup.n
    out = np.asarray(outputs, dtype=float)
    if setup.faults.windows or setup.force is not None or out.shape != (n, setup.n_out) \
            or not np.isfinite(out).all():
        return None
    cmd = np.full((n, setup.n_act), scenario.offset_torque_nm)
    state0 = np.asarray(plant.reset(scenario), dtype=float)
    hist = np.empty((n + 1, setup.n_sen))
    hist[0] = _initial_outputs(plant, state0, setup.n_out)[setup.sensor_idx]
    hist[1:] = out[:, setup.sensor_idx]
    meas = setup.faults.measure(0, n + 1, hist)
    signals = setup.signals(out, meas, cmd, cmd, n)
    meta = setup.metadata(plant, None, scenario)
    meta["final_state"] = np.asarray(final_state, dtype=float).tolist()
    meta["failed"] = False
    return Result(setup.t_start + setup.dt, signals, meta)


def controller_info(plant: Any, scenario: Scenario, sample_rate_hz: float,
                    harmonics: tuple[int, ...] = (1, 2, 3, 4, 5),
                    torque_limit_nm: float | None = None,
                    rms_torque_limit_nm: float | None = None,
                    seed: int | None = None) -> ControllerInfo:
    """The :class:`~acsr.protocols.ControllerInfo` that :func:`simulate` gives a controller.

    ``secondary_path`` and ``plant_data`` come from ``plant.controller_info_data()`` (keys
    ``secondary_path`` and anything else, which goes to ``plant_data``). The torque limits
    are the plant's (:func:`plant_limits`); a requested limit may lower them, not exceed
    them (``ValueError``).
    """
    if not isinstance(scenario, Scenario):
        raise ValueError(f"scenario must be an acsr.Scenario, got {scenario!r}")
    fs = check_value("sample_rate_hz", sample_rate_hz, "Hz")
    hs = _check_harmonics(harmonics, scenario, fs)
    peak, rms, _ = _resolve_limits(plant, torque_limit_nm, rms_torque_limit_nm)
    if abs(scenario.offset_torque_nm) > peak:
        raise ValueError(f"Scenario.offset_torque_nm = {scenario.offset_torque_nm} N m exceeds "
                         f"torque_limit_nm = {peak} N m")
    data = dict(plant.controller_info_data()) if hasattr(plant, "controller_info_data") else {}
    secondary = data.pop("secondary_path", None)
    plant_data = dict(data.pop("plant_data", {}))
    plant_data.update(data)
    plant_data.setdefault("sensor_names", tuple(plant.sensor_names))
    plant_data.setdefault("input_names", tuple(plant.input_names))
    return ControllerInfo(
        sample_rate_hz=fs,
        harmonics=hs,
        n_actuators=len(plant.input_names),
        n_sensors=len(plant.sensor_names),
        torque_limit_nm=peak,
        rms_torque_limit_nm=min(rms, peak),
        offset_torque_nm=scenario.offset_torque_nm,
        nominal_frequency_hz=scenario.frequency_hz,
        secondary_path=secondary,
        plant_data=plant_data,
        seed=scenario.seed if seed is None else seed,
    )


def simulate(plant: Any, controller: Any, scenario: Scenario | None = None,
             sample_rate_hz: float = 2000.0, progress: bool = False,
             record: str | Sequence[str] = "all", harmonics: tuple[int, ...] = (1, 2, 3, 4, 5),
             torque_limit_nm: float | None = None, rms_torque_limit_nm: float | None = None,
             diagnostics_every: int | None = None, on_error: str = "raise",
             block_stepping: bool = True) -> Result:
    """Run ``controller`` on ``plant`` through ``scenario``; return the :class:`Result`.

    Parameters
    ----------
    plant : Plant
        Implements :class:`acsr.protocols.Plant`.
    controller : Controller | None
        Implements :class:`acsr.protocols.Controller`; None = passive (offset torque only,
        one ``advance_many`` call when the plant has it).
    scenario : Scenario | None
        The test; default ``Scenario()`` (the thesis's 0.18 mm, 20 Hz, -1 N m test).
        Its noise and faults act through one :class:`~acsr._faults.FaultModel`.
    sample_rate_hz : float
        Controller sample rate = command hold interval [Hz].
    progress : bool
        Show a tqdm progress bar.
    record : "all" | "sensors" | sequence of str
        Plant outputs to record (the measurement and command are always recorded).
    harmonics : tuple[int, ...]
        Orders the controller is asked to control (ControllerInfo.harmonics): integers
        >= 1, below Nyquist at the fastest rotor speed.
    torque_limit_nm : float | None
        Peak command per actuator [N m]; None = the plant's motor peak torque
        (:func:`plant_limits`; the Table 5.2 rig's 6 N m for a plant that publishes
        none). A value above the plant's is refused. A command beyond it (or
        non-finite) is a :class:`CommandError` naming the controller and time.
    rms_torque_limit_nm : float | None
        Continuous RMS torque limit passed to the controller [N m]; None = the plant's.
    diagnostics_every : int | None
        Record ``controller.diagnostics()`` every this many samples; default: about
        100 Hz (``max(1, round(fs / 100))``).
    on_error : {"raise", "return"}
        On a failure, raise :class:`SimulationError` (its ``result`` attribute holds the
        run up to the failure) or return that failed :class:`Result`
        (``metadata["failed"]`` True, ``error``, ``error_time_s``).
    block_stepping : bool
        Use the block-stepped loop where it applies (default): a controller whose
        ``block_stepper()`` returns a stepper (HHC, QPAllocator: the command between
        revolution updates is a fixed synthesis, :mod:`controllers.blockstep`) on a plant
        with ``block_advance`` (``advance_many(..., first_index=k)`` reproducing
        ``advance`` bit for bit), in a scenario without faults or gearbox force. Between
        revolutions the plant then runs a block at a time (one compiled call) and the
        controller consumes the block's measurements in one compiled call; the sample
        that completes a revolution, and any sample the stepper does not call regular
        (a non-finite or implausible measurement, a tachometer jump), go through
        ``controller.step`` as in the per-sample loop. The result equals the per-sample
        loop's bit for bit (``tests/test_block_loop.py``); ``metadata["loop"]`` says
        which ran (``"block"`` or ``"per_sample"``). FxLMS (adapting every sample) on a
        plant with a compiled one-sample advance (``sample_kernel()``, one actuator)
        runs the loop between revolutions in one compiled call, controller and plant
        (:mod:`controllers.fxlms_block`), equal to the per-sample loop bit for bit
        (``tests/test_fxlms_block.py``; ``"compiled"``). False: per sample throughout.

    Returns
    -------
    Result
        ``metadata["failed"]`` (False for a complete run), ``metadata["events"]`` (fault
        windows and the controller's detections, fallbacks and re-engagements with their
        times, from ``controller.events()`` when it has one), ``metadata["limits"]``.

    Raises
    ------
    ValueError
        Bad arguments, before any work starts.
    SimulationError
        Non-finite plant outputs (found at the sample where they appear), a plant
        integrator failure (re-raised with context), a controller exception, or a bad
        command (:class:`CommandError`).
    """
    gen = _simulate_steps(plant, controller, scenario, sample_rate_hz, progress, record,
                          harmonics, torque_limit_nm, rms_torque_limit_nm, diagnostics_every,
                          on_error, block_stepping)
    try:
        request = next(gen)
        while True:
            request = gen.send(request.run())
    except StopIteration as stop:
        return stop.value


class BlockRequest:
    """One block of the block-stepped loop (:func:`simulate`), handed by the run to whoever
    advances its plant: samples ``first .. stop - 1`` of the run from ``state`` with the
    planned ``commands`` (stop - first, n_a) [N m], on the run's time base (``t0``, ``dt``
    [s]) and drive (``phase0``, ``omega``: the whole run's sample-start phases [rad] and
    rates [rad/s]; ``orders``, ``amplitudes``, ``phases``). The reply is what
    :meth:`run` returns: ``(final_state, outputs (stop - first, n_outputs))``, or None
    when the plant failed over the block (the run then takes those samples one at a
    time and reports the failure at its sample). :func:`simulate_many` answers many runs'
    requests in one batch; an answer must equal :meth:`run`'s."""

    __slots__ = ("plant", "state", "t0", "dt", "commands", "first", "stop", "phase0",
                 "omega", "orders", "amplitudes", "phases")

    def __init__(self, plant: Any, state: np.ndarray, t0: float, dt: float,
                 commands: np.ndarray, first: int, stop: int, phase0: np.ndarray,
                 omega: np.ndarray, orders: np.ndarray, amplitudes: np.ndarray,
                 phases: np.ndarray) -> None:
        self.plant, self.state, self.t0, self.dt = plant, state, t0, dt
        self.commands, self.first, self.stop = commands, first, stop
        self.phase0, self.omega = phase0, omega
        self.orders, self.amplitudes, self.phases = orders, amplitudes, phases

    def run(self) -> tuple[np.ndarray, np.ndarray] | None:
        """The block on the plant's own ``advance_many`` (``first_index = first``)."""
        k, kend = self.first, self.stop
        try:
            st1, out = self.plant.advance_many(self.state, self.t0, self.dt, self.commands,
                                               self.phase0[k:kend], self.omega[k:kend],
                                               self.orders, self.amplitudes, self.phases,
                                               first_index=k)
        except (RuntimeError, ArithmeticError, ValueError):
            return None
        return st1, out


class FusedRequest:
    """One call of FxLMS's compiled closed loop (:meth:`controllers.fxlms_block.
    FxLMSBlockStepper.run`: samples ``k0`` .. at most ``k1 - 1``, controller and plant),
    handed by the run to whoever runs it: :meth:`run` (what :func:`simulate` does), or
    :func:`simulate_many`'s ``advance_blocks``, which may run many runs' calls side by
    side (:class:`acsr._fxlms_batch.FxLMSLanes`: their plants on the lane kernel) and
    must reply what :meth:`run` returns, ``(done, code, state, revolutions,
    clip_count)`` -- or code 4 with nothing done for sample ``k0 + done`` (paused: the
    run asks again from there) -- or the exception :meth:`run` raised."""

    __slots__ = ("stepper", "fused", "state", "k0", "k1", "t_start", "dt", "phase0",
                 "omega", "orders", "amplitudes", "phases", "wrapped", "speeds", "hist",
                 "noise", "sidx", "outputs", "meas", "resume")

    def __init__(self, stepper: Any, fused: tuple, state: np.ndarray, k0: int, k1: int,
                 t_start: np.ndarray, dt: float, phase0: np.ndarray, omega: np.ndarray,
                 orders: np.ndarray, amplitudes: np.ndarray, phases: np.ndarray,
                 wrapped: np.ndarray, speeds: np.ndarray, hist: np.ndarray,
                 noise: np.ndarray | None, sidx: np.ndarray, outputs: np.ndarray,
                 meas: np.ndarray, resume: bool) -> None:
        self.stepper, self.fused, self.state, self.k0, self.k1 = stepper, fused, state, k0, k1
        self.t_start, self.dt, self.phase0, self.omega = t_start, dt, phase0, omega
        self.orders, self.amplitudes, self.phases = orders, amplitudes, phases
        self.wrapped, self.speeds, self.hist, self.noise = wrapped, speeds, hist, noise
        self.sidx, self.outputs, self.meas, self.resume = sidx, outputs, meas, resume

    def lane_inputs(self) -> tuple:
        """The arguments of ``stepper.lane_args`` (the run's side of a lane)."""
        return (self.k0, self.k1, self.wrapped, self.speeds, self.hist, self.noise,
                self.sidx, self.outputs, self.meas, self.resume)

    def run(self) -> Any:
        """The call on the run's own compiled loop (its exception as the reply)."""
        try:
            return self.stepper.run(*self.fused, self.state, self.k0, self.k1, self.t_start,
                                    self.dt, self.phase0, self.omega, self.orders,
                                    self.amplitudes, self.phases, self.wrapped, self.speeds,
                                    self.hist, self.noise, self.sidx, self.outputs,
                                    self.meas, resume=self.resume)
        except Exception as exc:  # noqa: BLE001 - raised in the run, as before
            return exc


def simulate_many(runs: Sequence[dict[str, Any]],
                  advance_blocks: Any = None) -> list[Result | BaseException]:
    """Many :func:`simulate` runs advanced side by side, their plant blocks in batches.

    ``runs``: the keyword arguments of one :func:`simulate` call each (``plant``,
    ``controller``, ``scenario`` and any options). Each run executes exactly as
    :func:`simulate` (same code: its per-sample steps, controller updates and checks),
    except that the blocks of its block-stepped loop are collected: when every live run
    waits on a block, ``advance_blocks(requests)`` (a list of :class:`BlockRequest` and,
    for FxLMS's compiled loop, :class:`FusedRequest`) returns the replies in order, each
    equal to ``request.run()`` (e.g. one lane-kernel call for many runs' plants:
    ``acsr.study``'s batcher, which hands the FxLMS calls to
    :class:`acsr._fxlms_batch.FxLMSLanes`); None: each request's own ``run()``.
    Returns per run its :class:`Result` or the exception :func:`simulate` would have
    raised (a :class:`SimulationError` carries ``result``).
    """
    gens = []
    out: list[Any] = [None] * len(runs)
    pending: dict[int, BlockRequest] = {}
    for i, kw in enumerate(runs):
        kw = dict(kw)
        args = (kw.pop("plant"), kw.pop("controller"), kw.pop("scenario", None))
        unknown = sorted(set(kw) - set(_SIMULATE_KW))
        if unknown:
            raise ValueError(f"simulate_many: runs[{i}] has unknown option(s) {unknown}; "
                             f"simulate takes {list(_SIMULATE_KW)}")
        opts = {**_SIMULATE_KW, **kw}
        gens.append(_simulate_steps(*args, *(opts[k] for k in _SIMULATE_KW)))
        _resume(gens, out, pending, i, None, first=True)
    while pending:
        idx = list(pending)
        reqs = [pending.pop(i) for i in idx]
        replies = [r.run() for r in reqs] if advance_blocks is None else advance_blocks(reqs)
        for i, reply in zip(idx, replies):
            _resume(gens, out, pending, i, reply)
    return out


#: simulate's options after (plant, controller, scenario), with their defaults, in order
#: (read from its signature, so that the two cannot drift apart)
_SIMULATE_KW = {name: p.default
                for name, p in list(inspect.signature(simulate).parameters.items())[3:]}


def _resume(gens: list[Any], out: list[Any], pending: dict[int, BlockRequest], i: int,
            reply: Any, first: bool = False) -> None:
    try:
        pending[i] = next(gens[i]) if first else gens[i].send(reply)
    except StopIteration as stop:
        out[i] = stop.value
    except Exception as exc:  # noqa: BLE001 - what simulate raises, for the caller
        out[i] = exc


def _simulate_steps(plant: Any, controller: Any, scenario: Scenario | None,
                    sample_rate_hz: float, progress: bool, record: str | Sequence[str],
                    harmonics: tuple[int, ...], torque_limit_nm: float | None,
                    rms_torque_limit_nm: float | None, diagnostics_every: int | None,
                    on_error: str, block_stepping: bool):
    """:func:`simulate` as a generator: it yields a :class:`BlockRequest` for each block
    of the block-stepped loop, is sent the reply, and returns the Result."""
    scenario = Scenario() if scenario is None else scenario
    if on_error not in ("raise", "return"):
        raise ValueError(f"on_error = {on_error!r} - 'raise' or 'return'")
    if not isinstance(progress, (bool, np.bool_)):
        raise ValueError(f"progress = {progress!r} - True or False")
    if not isinstance(block_stepping, (bool, np.bool_)):
        raise ValueError(f"block_stepping = {block_stepping!r} - True or False")
    for attr in ("reset", "step", "diagnostics"):
        if controller is not None and not callable(getattr(controller, attr, None)):
            raise ValueError(f"controller {type(controller).__name__} lacks {attr}(); see "
                             "acsr.protocols.Controller")
    setup = _Setup(plant, scenario, sample_rate_hz, record)
    info = controller_info(plant, scenario, setup.fs, harmonics, torque_limit_nm,
                           rms_torque_limit_nm)
    limits = plant_limits(plant)
    limits_meta = {"torque_limit_nm": info.torque_limit_nm,
                   "rms_torque_limit_nm": info.rms_torque_limit_nm,
                   "baseline_stiffness_n_per_m": limits["baseline_stiffness_n_per_m"],
                   "baseline_damping_n_s_per_m": limits["baseline_damping_n_s_per_m"],
                   "source": limits["source"]}
    if diagnostics_every is None:
        diagnostics_every = max(1, int(round(setup.fs / 100.0)))
    if isinstance(diagnostics_every, (bool, np.bool_)) or not isinstance(
            diagnostics_every, (int, np.integer)) or diagnostics_every < 1:
        raise ValueError(f"diagnostics_every = {diagnostics_every!r} - positive integer samples")
    if controller is None and not progress:
        try:
            r = run_open_loop(plant, scenario, None, sample_rate_hz, record)
        except SimulationError as exc:
            if exc.result is not None:
                exc.result.metadata["limits"] = limits_meta
            if on_error == "return" and exc.result is not None:
                return exc.result
            raise
        r.metadata["limits"] = limits_meta
        r.metadata["events"] = _fault_events(setup)
        return r
    n, dt, n_act, n_out = setup.n, setup.dt, setup.n_act, setup.n_out
    cname = type(controller).__name__ if controller is not None else "Passive"

    state = np.asarray(plant.reset(scenario), dtype=float)
    if controller is not None:
        controller.reset(info)

    outputs = np.full((n, n_out), np.nan)
    commands = np.full((n, n_act), np.nan)
    meas = np.full((n + 1, setup.n_sen), np.nan)
    hist = np.empty((n + 1, setup.n_sen))  # true sensor outputs at t_0..t_n
    y = _initial_outputs(plant, state, n_out)
    sidx = setup.sensor_idx
    hist[0] = y[sidx]
    fm = setup.faults
    measure_one = fm.measure_one
    act_faults = fm.has_actuator_faults
    applied = np.full((n, n_act), np.nan) if act_faults else None
    orders, amps, phs, force = setup.orders, setup.amplitudes, setup.phases, setup.force
    phase_start, omega_arr, t_start = setup.phase_start, setup.omega, setup.t_start
    tach_phase, tach_speed = fm.tach_phase, fm.tach_speed
    two_pi = 2.0 * math.pi
    torque_limit = info.torque_limit_nm
    lim = torque_limit * (1.0 + 1e-9)
    offset_cmd = np.full(n_act, scenario.offset_torque_nm)
    advance = plant.advance
    step = controller.step if controller is not None else None
    diag_every = int(diagnostics_every)
    diag_rows: list[dict[str, Any]] = []
    diag_t: list[float] = []
    isfinite = math.isfinite
    # block-stepped loop (see block_stepping): the stepper, and the block whose plant
    # outputs run ahead of the controller (samples pend_k .. pend_end - 1 still for step)
    stepper = None
    if block_stepping and step is not None and not fm.windows and setup.force is None \
            and getattr(plant, "block_advance", False) \
            and callable(getattr(controller, "block_stepper", None)):
        stepper = controller.block_stepper()
    # a stepper of an adapting controller (FxLMS) runs the loop itself, plant included,
    # on the plant's compiled one-sample advance (controllers.fxlms_block)
    fused = None
    if stepper is not None and getattr(stepper, "fused", False):
        sk = getattr(plant, "sample_kernel", None)
        # the kernel must be that of the object whose advance() the loop calls (a wrapper
        # that forwards sample_kernel but has an advance of its own is stepped per sample)
        same = getattr(getattr(plant, "advance", None), "__self__", None) is \
            getattr(sk, "__self__", False)
        if callable(sk) and same and n_act == 1 and not act_faults \
                and not fm.has_sensor_faults:
            from acsr._fxlms_loop import loop_kernel_for

            fn, plant_args = sk()
            kern = loop_kernel_for(fn)
            fused = None if kern is None else (kern, plant_args)
        if fused is None:
            stepper = None
    loop_kind = "per_sample" if stepper is None else ("compiled" if fused else "block")
    if stepper is not None:
        wrapped = np.mod(tach_phase, two_pi)  # the phase step() is given, as below
        advance_many = plant.advance_many
        t_run0 = float(t_start[0]) if n else 0.0
    pend_end = 0
    pre_u = None  # a command the compiled loop computed for a sample it hands back
    fused_stop = -1  # the sample the compiled loop last stopped before (step()'s)
    fused_resume = -1  # a revolution sample the next compiled call resumes
    blk_k0 = 0
    blk_state0 = blk_state1 = blk_cmds = None
    # the command step() returned for sample k - 1 (a revolution update) whose plant
    # sample is left to open the next block (None: none pending, see below)
    head = None
    # a sample the last plan stopped before (not regular, e.g. the revolution's update)
    # once the block up to it was consumed whole: the plan from it would be empty
    irregular = -1

    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=n, desc=f"simulate {cname}", unit="sample", leave=False)
    wall0 = _time.perf_counter()
    k = 0
    try:
        while k < n:
            if fused is not None and k != fused_stop and stepper.ready():
                kf = min(n, k + _MAX_BLOCK)
                reply = yield FusedRequest(stepper, fused, state, k, kf, t_start, dt,
                                           phase_start, omega_arr, orders, amps, phs,
                                           wrapped, tach_speed, hist, fm.noise, sidx,
                                           outputs, meas, k == fused_resume)
                if isinstance(reply, BaseException):  # raised by stepper.run, as before
                    raise reply
                done, code, state, revs, clips = reply
                fused_resume = -1
                # the loop stopped before sample k + done (e.g. one completing a
                # revolution): that sample is step()'s, a second call there would return
                # at once having done nothing
                fused_stop = k + done if code == 0 and k + done < kf else -1
                if done:
                    commands[k:k + done] = stepper.commands(done)
                    rows = list(range((-k) % diag_every, done, diag_every))
                    if rows:
                        diag_t.extend(t_start[k + j] for j in rows)
                        diag_rows.extend(stepper.diagnostics_at(rows, revs, clips,
                                                                controller.diagnostics()))
                    if bar is not None:
                        bar.update((k + done) // 256 * 256 - k // 256 * 256)
                    k += done
                if code == 4:  # paused by a batch (simulate_many) before sample k: again
                    continue
                if code == 3:
                    # sample k completes a revolution, its update done up to the estimator
                    # step: step()'s revolution update, then the rest of the sample in the
                    # next compiled call (or here, when the update left the regular path)
                    t = t_start[k]
                    m = meas[k]
                    speed_k = abs(tach_speed[k])  # (step's _screen passed it)
                    try:
                        controller._revolution(t, speed_k, m)
                        if stepper.ready():
                            fused_resume = k
                            continue
                        pre_u = controller._finish_sample(t, tach_phase[k] % two_pi,
                                                          speed_k, m)
                    except SimulationError:
                        raise
                    except Exception as exc:  # as step() raising, below
                        raise SimulationError(
                            f"controller {cname} raised {type(exc).__name__} at t = "
                            f"{t:.6f} s (measurement {np.asarray(m).tolist()}): {exc}",
                            t) from exc
                elif code:  # the plant failed over sample k: advance() reruns it and raises
                    pre_u = stepper.command(done)
                elif done:
                    continue
            if fused is None and stepper is not None and k >= pend_end and k != irregular \
                    and (head is not None or stepper.ready()):  # (head: ready just now)
                kb = min(n, k + _MAX_BLOCK)
                nb, bcmds = stepper.plan(wrapped[k:kb], tach_speed[k:kb])
                if nb > 0:
                    kend = k + nb
                    # the plant block opens with the pending update sample's (k0 = k - 1)
                    k0 = k if head is None else k - 1
                    pcmds = bcmds if head is None else np.concatenate((head[None, :], bcmds))
                    reply = yield BlockRequest(plant, state, t_run0, dt, pcmds, k0, kend,
                                               phase_start, omega_arr, orders, amps, phs)
                    ok = reply is not None
                    if ok:
                        st1, out = reply
                        ok = bool(np.isfinite(out).all())
                    if not ok:  # the per-sample loop finds the failure at its sample
                        stepper = None
                    else:
                        if head is not None:  # the update sample k0, as per sample
                            head = None
                            if k0 % diag_every == 0:
                                diag_t.append(t_start[k0])
                                diag_rows.append(controller.diagnostics())
                        outputs[k0:kend] = out
                        hist[k0 + 1:kend + 1] = out[:, sidx]
                        mb = fm.measure(k, kend, hist)
                        meas[k:kend] = mb
                        nc, revs, clips = stepper.consume(t_start[k:kend], wrapped[k:kend],
                                                          tach_speed[k:kend], mb)
                        commands[k:k + nc] = bcmds[:nc]
                        base = None
                        # the block's samples k + j with (k + j) % diag_every == 0
                        for j in range((-k) % diag_every, nc, diag_every):
                            if base is None:
                                base = controller.diagnostics()
                            diag_t.append(t_start[k + j])
                            diag_rows.append(stepper.diagnostics(revs[j], clips[j], base))
                        if nc < nb:  # sample k + nc is for step(); its plant output is known
                            blk_k0, blk_state0, blk_state1 = k0, state, st1
                            blk_cmds = np.array(pcmds)
                            pend_end = kend
                        state = st1 if nc == nb else state
                        irregular = kend if nc == nb and kend < kb else -1
                        if bar is not None:
                            bar.update((k + nc) // 256 * 256 - k0 // 256 * 256)
                        k += nc
                        continue
            flush = head is not None
            if flush:  # no block after all: the update sample's plant step on its own
                k -= 1
                pre_u, head = head, None
            m = measure_one(k, hist)
            meas[k] = m
            t = t_start[k]
            if step is None:
                u = offset_cmd
            elif pre_u is not None:  # step() ran for this sample in the compiled loop
                u, pre_u = pre_u, None
            else:
                try:
                    u = step(t, tach_phase[k] % two_pi, tach_speed[k], m)
                except SimulationError:
                    raise
                except Exception as exc:  # the controller's own failure, with context
                    raise SimulationError(
                        f"controller {cname} raised {type(exc).__name__} at t = {t:.6f} s "
                        f"(measurement {np.asarray(m).tolist()}): {exc}", t) from exc
                # command check: shape, finiteness, limit (NaN fails the comparisons)
                try:
                    if n_act == 1:
                        u0 = u[0]
                        if not (-lim <= u0 <= lim) or len(u) != 1:
                            raise _BadCommand
                    else:
                        if len(u) != n_act:
                            raise _BadCommand
                        for v in u:
                            if not (-lim <= v <= lim):
                                raise _BadCommand
                except (_BadCommand, TypeError, IndexError):
                    _raise_command(cname, t, u, n_act, torque_limit)
            commands[k] = u
            if act_faults:
                ua = fm.applied(k, k + 1, np.asarray(u, float)[None, :],
                                applied[k - 1] if k else None)[0]
                applied[k] = ua
            else:
                ua = u
            if k < pend_end:
                # the block ran the plant ahead with the planned command; keep its output
                # if step() returned that command, else rerun the block up to here
                if np.array_equal(np.asarray(ua, dtype=float), blk_cmds[k - blk_k0]):
                    if k == pend_end - 1:
                        state = blk_state1
                    hist[k + 1] = outputs[k, sidx]
                    if step is not None and k % diag_every == 0:
                        diag_t.append(t)
                        diag_rows.append(controller.diagnostics())
                    if bar is not None and (k + 1) % 256 == 0:
                        bar.update(256)
                    k += 1
                    continue
                state = blk_state0
                if k > blk_k0:
                    state, _ = advance_many(state, t_run0, dt, blk_cmds[:k - blk_k0],
                                            phase_start[blk_k0:k], omega_arr[blk_k0:k],
                                            orders, amps, phs, first_index=blk_k0)
                pend_end = 0
            if not flush and stepper is not None and fused is None and not act_faults \
                    and k + 1 < n and stepper.ready():
                # step() ran for sample k (a revolution update): its plant sample opens
                # the block planned from k + 1, one plant call for both (see head)
                head = commands[k]
                k += 1
                continue
            drive = Drive(phase_start[k], omega_arr[k], orders, amps, phs, force)
            try:
                state, y = advance(state, t, dt, ua, drive)
            except (RuntimeError, ArithmeticError) as exc:
                if isinstance(exc, SimulationError):
                    raise
                t_fail = float(getattr(exc, "time", t))
                sig = _failure_state(plant, exc)
                raise SimulationError(
                    f"plant {_plant_name(plant)} failed over [{t:.6f}, {t + dt:.6f}] s with "
                    f"{cname} commanding {np.asarray(u).tolist()} N m: {exc}", t_fail,
                    sig) from exc
            outputs[k] = y
            if not isfinite(outputs[k].sum()) and not np.isfinite(outputs[k]).all():
                raise _nonfinite_error(setup, outputs, k, plant)
            hist[k + 1] = outputs[k, sidx]
            if step is not None and k % diag_every == 0:
                diag_t.append(t)
                diag_rows.append(controller.diagnostics())
            if bar is not None and (k + 1) % 256 == 0:
                bar.update(256)
            k += 1
    except SimulationError as exc:
        # row k was not completed (its output is missing or non-finite)
        extra = {"limits": limits_meta, "controller_info": _info_meta(info),
                 "events": _events(setup, controller, upto=float(exc.time))}
        meas[k] = np.nan
        if k > 0:
            meas[k] = measure_one(k, hist)
        diag_time, diags = _collect_diagnostics(diag_t, diag_rows)
        res = _failed_result(setup, plant, controller, scenario, exc, outputs, meas,
                             commands, applied, k, extra)
        res.diagnostics_time, res.diagnostics = diag_time, diags
        exc.result = res
        if on_error == "return":
            return res
        raise
    finally:
        if bar is not None:
            bar.close()
    wall = _time.perf_counter() - wall0
    meas[n] = measure_one(n, hist)
    signals = setup.signals(outputs, meas, commands, applied, n)
    meta = setup.metadata(plant, controller, scenario)
    meta["controller_info"] = _info_meta(info)
    meta["limits"] = limits_meta
    meta["wall_time_s"] = wall
    meta["final_state"] = np.asarray(state, dtype=float).tolist()
    meta["failed"] = False
    meta["loop"] = loop_kind
    meta["events"] = _events(setup, controller)
    diag_time, diags = _collect_diagnostics(diag_t, diag_rows)
    return Result(t_start + dt, signals, meta, diag_time, diags)


def _info_meta(info: ControllerInfo) -> dict[str, Any]:
    return {"harmonics": list(info.harmonics), "torque_limit_nm": info.torque_limit_nm,
            "rms_torque_limit_nm": info.rms_torque_limit_nm,
            "offset_torque_nm": info.offset_torque_nm, "seed": info.seed}


def _fault_events(setup: _Setup) -> list[dict[str, Any]]:
    out = []
    for w in setup.faults.windows:
        out.append({"t": w["start_s"], "event": "fault_start", "source": "scenario",
                    "detail": w["kind"], "channel": w["channel"]})
        if w["end_s"] is not None:
            out.append({"t": w["end_s"], "event": "fault_end", "source": "scenario",
                        "detail": w["kind"], "channel": w["channel"]})
    return out


def _events(setup: _Setup, controller: Any, upto: float = math.inf) -> list[dict[str, Any]]:
    """Fault windows of the scenario and the controller's own events, by time."""
    out = [e for e in _fault_events(setup) if e["t"] <= upto]
    fn = getattr(controller, "events", None)
    if callable(fn):
        for e in fn():
            e = dict(e)
            e.setdefault("source", "controller")
            out.append(e)
    out.sort(key=lambda e: e["t"])
    return out


#: longest block of the block-stepped loop [samples] (a block ends at a revolution anyway)
_MAX_BLOCK = 8192


class _BadCommand(Exception):
    pass


def _raise_command(cname: str, t: float, u: Any, n_act: int, limit: float) -> None:
    try:
        arr = np.asarray(u, dtype=float)
    except (TypeError, ValueError):
        arr = np.zeros((0,))
    if arr.shape != (n_act,):
        raise CommandError(f"controller {cname} returned {u!r} (shape {arr.shape}) at "
                           f"t = {t:.6f} s; expected an array of shape ({n_act},) [N m]", t)
    raise CommandError(f"controller {cname} commanded {arr.tolist()} N m at t = {t:.6f} s: "
                       f"non-finite or beyond the torque limit of +/-{limit} N m", t,
                       {f"command[{i}]": float(v) for i, v in enumerate(arr)})


def _collect_diagnostics(times: list[float], rows: list[dict[str, Any]]
                         ) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Scalar numeric diagnostics -> arrays; keys from the first row, later gaps carry
    the previous value."""
    if not rows:
        return np.zeros(0), {}
    keys = [k for k, v in rows[0].items() if _is_scalar(v)]
    out: dict[str, np.ndarray] = {}
    for k in keys:
        col = [row.get(k) for row in rows]
        if all(type(v) in _PLAIN_SCALARS for v in col):  # the common case, one conversion
            out[k] = np.array(col, dtype=float)
            continue
        arr = out[k] = np.empty(len(rows))
        for i, v in enumerate(col):
            arr[i] = float(v) if _is_scalar(v) else (arr[i - 1] if i else math.nan)
    return np.asarray(times), out


#: exact types whose ``float(v)`` is what ``np.array([...], dtype=float)`` gives
_PLAIN_SCALARS = frozenset({float, int, bool, np.float64, np.float32, np.int64, np.int32,
                            np.bool_})


def _is_scalar(v: Any) -> bool:
    return isinstance(v, (int, float, bool, np.integer, np.floating, np.bool_)) or (
        isinstance(v, np.ndarray) and v.ndim == 0)
