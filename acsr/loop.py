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
"""

from __future__ import annotations

import math
import time as _time
from typing import Any, Sequence

import numpy as np

from acsr.errors import CommandError, SimulationError
from acsr.params import check_value
from acsr.protocols import ControllerInfo, Drive
from acsr.results import Result
from acsr.scenarios import Scenario

__all__ = ["simulate", "run_open_loop", "controller_info", "SimulationError", "CommandError",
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


class _Setup:
    """Everything simulate and run_open_loop share: time base, drive, noise, faults."""

    def __init__(self, plant: Any, scenario: Scenario, sample_rate_hz: float,
                 record: str | Sequence[str], t0: float = 0.0) -> None:
        if not isinstance(scenario, Scenario):
            raise ValueError(f"scenario must be an acsr.Scenario, got {type(scenario).__name__}")
        self.fs = check_value("sample_rate_hz", sample_rate_hz, "Hz")
        self.dt = 1.0 / self.fs
        self.n = scenario.n_samples(self.fs)
        for attr in ("input_names", "output_names", "sensor_names", "reset", "advance"):
            if not hasattr(plant, attr):
                raise ValueError(f"plant {_plant_name(plant)} lacks {attr!r}; see "
                                 "acsr.protocols.Plant")
        self.output_names = tuple(plant.output_names)
        self.sensor_names = tuple(plant.sensor_names)
        self.n_act = len(plant.input_names)
        self.n_out = len(self.output_names)
        missing = [s for s in self.sensor_names if s not in self.output_names]
        if missing:
            raise ValueError(f"plant {_plant_name(plant)}: sensors {missing} not in outputs")
        self.sensor_idx = np.array([self.output_names.index(s) for s in self.sensor_names])
        self.n_sen = len(self.sensor_names)
        if isinstance(record, str):
            if record == "all":
                rec = self.output_names
            elif record == "sensors":
                rec = self.sensor_names
            else:
                rec = (record,)
        else:
            rec = tuple(record)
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
        rng = np.random.default_rng(scenario.seed)
        # measurements at t_0 .. t_n (the last one is recorded, not read by the controller)
        t_meas = t0 + np.arange(self.n + 1) * self.dt
        if scenario.noise > 0.0:
            self.noise = rng.normal(0.0, scenario.noise, (self.n + 1, self.n_sen))
        else:
            self.noise = None
        self.sensor_gain = scenario.fault_gains(t_meas, "sensor_gain", self.n_sen)
        self.sensor_bias = scenario.fault_gains(t_meas, "sensor_bias", self.n_sen)
        self.actuator_gain = scenario.fault_gains(t, "actuator_gain", self.n_act)

    def measurements(self, y_sensor: np.ndarray) -> np.ndarray:
        """Vectorised measurement of sensor outputs at t_0..t_n, shape (n + 1, n_sen)."""
        m = np.array(y_sensor, dtype=float)
        if self.sensor_gain is not None:
            m *= self.sensor_gain
        if self.sensor_bias is not None:
            m += self.sensor_bias
        if self.noise is not None:
            m += self.noise
        return m

    def metadata(self, plant: Any, controller: Any, scenario: Scenario) -> dict[str, Any]:
        return {
            "plant": describe(plant),
            "controller": describe(controller),
            "scenario": scenario.to_dict(),
            "sample_rate_hz": self.fs,
            "output_names": list(self.output_names),
            "sensor_names": list(self.sensor_names),
            "input_names": list(plant.input_names),
        }


def _check_block(setup: _Setup, outputs: np.ndarray, k0: int, plant: Any) -> None:
    """Raise SimulationError at the first non-finite output in rows k0.. of ``outputs``."""
    block = outputs[k0:]
    if np.isfinite(block).all():
        return
    row, cols = _first_nonfinite(block)
    k = k0 + row
    t = (k + 1) * setup.dt
    sig = {setup.output_names[c]: float(block[row, c]) for c in cols}
    good = outputs[k - 1] if k > 0 else None
    last = ({n: float(v) for n, v in zip(setup.output_names, good)} if good is not None
            else {})
    raise SimulationError(
        f"plant {_plant_name(plant)} produced non-finite outputs at t = {t:.6f} s: {sig}; "
        f"last finite outputs at t = {t - setup.dt:.6f} s: {last}", t, sig)


def run_open_loop(plant: Any, scenario: Scenario, commands: np.ndarray | None = None,
                  sample_rate_hz: float = 2000.0, record: str | Sequence[str] = "all",
                  controller_name: str | None = None, initial_state: np.ndarray | None = None,
                  t0: float = 0.0) -> Result:
    """Run the plant open loop with a known command sequence (passive, benchmarks).

    Uses the plant's ``advance_many`` (one compiled call) when present, otherwise a loop
    over ``advance``.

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
    """
    setup = _Setup(plant, scenario, sample_rate_hz, record, t0)
    n, n_act = setup.n, setup.n_act
    if commands is None:
        cmd = np.full((n, n_act), scenario.offset_torque_nm)
    else:
        cmd = np.asarray(commands, dtype=float).reshape(n, -1) if np.ndim(commands) == 1 \
            else np.asarray(commands, dtype=float)
        if cmd.shape != (n, n_act):
            raise ValueError(f"commands has shape {np.shape(commands)}; expected ({n}, {n_act})")
        if not np.isfinite(cmd).all():
            raise ValueError("commands contains non-finite values [N m]")
    applied = cmd if setup.actuator_gain is None else cmd * setup.actuator_gain
    if initial_state is None:
        state = np.asarray(plant.reset(scenario), dtype=float)
    else:
        state = np.array(initial_state, dtype=float)
    y0 = _initial_outputs(plant, state, setup.n_out)
    outputs = np.empty((n, setup.n_out))
    try:
        if hasattr(plant, "advance_many") and setup.force is None:
            # (advance_many carries no gearbox force input: force scenarios use advance)
            state, out = plant.advance_many(state, setup.t_start[0], setup.dt, applied,
                                            setup.phase_start,
                                            setup.omega, setup.orders, setup.amplitudes,
                                            setup.phases)
            outputs[:] = out
        else:
            orders, amps, phs, force = setup.orders, setup.amplitudes, setup.phases, setup.force
            for k in range(n):
                drive = Drive(setup.phase_start[k], setup.omega[k], orders, amps, phs, force)
                state, outputs[k] = plant.advance(state, setup.t_start[k], setup.dt,
                                                  applied[k], drive)
    except (RuntimeError, ArithmeticError) as exc:
        if isinstance(exc, SimulationError):
            raise
        raise SimulationError(f"plant {_plant_name(plant)} failed in an open-loop run of "
                              f"{scenario.duration_s} s: {exc}",
                              float(getattr(exc, "time", math.nan)),
                              _failure_state(plant, exc)) from exc
    _check_block(setup, outputs, 0, plant)
    y_all = np.vstack([y0[None, :], outputs])  # outputs at t_0..t_n
    meas_end = setup.measurements(y_all[:, setup.sensor_idx])[1:]
    signals = {name: outputs[:, i] for name, i in zip(setup.record_names, setup.record_idx)}
    signals["measurement"] = meas_end
    signals["command"] = cmd
    signals["rotor_phase"] = setup.phase_end
    signals["rotor_speed"] = setup.omega
    meta = setup.metadata(plant, None, scenario)
    meta["final_state"] = np.asarray(state, dtype=float).tolist()
    if controller_name is not None:
        meta["controller"] = {"name": controller_name}
    return Result(setup.t_start + setup.dt, signals, meta)


def controller_info(plant: Any, scenario: Scenario, sample_rate_hz: float,
                    harmonics: tuple[int, ...] = (1, 2, 3, 4, 5),
                    torque_limit_nm: float = 6.0, rms_torque_limit_nm: float = 2.1,
                    seed: int | None = None) -> ControllerInfo:
    """The :class:`~acsr.protocols.ControllerInfo` that :func:`simulate` gives a controller.

    ``secondary_path`` and ``plant_data`` come from ``plant.controller_info_data()`` (keys
    ``secondary_path`` and anything else, which goes to ``plant_data``).
    """
    data = dict(plant.controller_info_data()) if hasattr(plant, "controller_info_data") else {}
    secondary = data.pop("secondary_path", None)
    plant_data = dict(data.pop("plant_data", {}))
    plant_data.update(data)
    plant_data.setdefault("sensor_names", tuple(plant.sensor_names))
    plant_data.setdefault("input_names", tuple(plant.input_names))
    return ControllerInfo(
        sample_rate_hz=float(sample_rate_hz),
        harmonics=tuple(int(h) for h in harmonics),
        n_actuators=len(plant.input_names),
        n_sensors=len(plant.sensor_names),
        torque_limit_nm=torque_limit_nm,
        rms_torque_limit_nm=rms_torque_limit_nm,
        offset_torque_nm=scenario.offset_torque_nm,
        nominal_frequency_hz=scenario.frequency_hz,
        secondary_path=secondary,
        plant_data=plant_data,
        seed=scenario.seed if seed is None else seed,
    )


def simulate(plant: Any, controller: Any, scenario: Scenario | None = None,
             sample_rate_hz: float = 2000.0, progress: bool = False,
             record: str | Sequence[str] = "all", harmonics: tuple[int, ...] = (1, 2, 3, 4, 5),
             torque_limit_nm: float = 6.0, rms_torque_limit_nm: float = 2.1,
             diagnostics_every: int | None = None) -> Result:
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
    sample_rate_hz : float
        Controller sample rate = command hold interval [Hz].
    progress : bool
        Show a tqdm progress bar.
    record : "all" | "sensors" | sequence of str
        Plant outputs to record (the measurement and command are always recorded).
    harmonics : tuple[int, ...]
        Orders the controller is asked to control (ControllerInfo.harmonics).
    torque_limit_nm : float
        Peak command per actuator [N m] (KBMS 17x01C: 6 N m); a command beyond it (or
        non-finite) raises :class:`CommandError` naming the controller and time.
    rms_torque_limit_nm : float
        Continuous RMS torque limit passed to the controller [N m] (2.1 N m).
    diagnostics_every : int | None
        Record ``controller.diagnostics()`` every this many samples; default: about
        100 Hz (``max(1, round(fs / 100))``).

    Returns
    -------
    Result

    Raises
    ------
    ValueError
        Bad arguments, before any work starts.
    SimulationError
        Non-finite plant outputs, a plant integrator failure (re-raised with context), or a
        bad command (:class:`CommandError`).
    """
    scenario = Scenario() if scenario is None else scenario
    check_value("torque_limit_nm", torque_limit_nm, "N m")
    if abs(scenario.offset_torque_nm) > torque_limit_nm:
        raise ValueError(f"Scenario.offset_torque_nm = {scenario.offset_torque_nm} N m exceeds "
                         f"torque_limit_nm = {torque_limit_nm} N m")
    if controller is None:
        if not progress:
            return run_open_loop(plant, scenario, None, sample_rate_hz, record)
    for attr in ("reset", "step", "diagnostics"):
        if controller is not None and not callable(getattr(controller, attr, None)):
            raise ValueError(f"controller {type(controller).__name__} lacks {attr}(); see "
                             "acsr.protocols.Controller")
    setup = _Setup(plant, scenario, sample_rate_hz, record)
    n, dt, n_act, n_out = setup.n, setup.dt, setup.n_act, setup.n_out
    info = controller_info(plant, scenario, setup.fs, harmonics, torque_limit_nm,
                           rms_torque_limit_nm)
    if diagnostics_every is None:
        diagnostics_every = max(1, int(round(setup.fs / 100.0)))
    if int(diagnostics_every) != diagnostics_every or diagnostics_every < 1:
        raise ValueError(f"diagnostics_every = {diagnostics_every!r} - positive integer samples")
    cname = type(controller).__name__ if controller is not None else "Passive"

    state = np.asarray(plant.reset(scenario), dtype=float)
    if controller is not None:
        controller.reset(info)

    outputs = np.empty((n, n_out))
    commands = np.empty((n, n_act))
    meas = np.empty((n + 1, setup.n_sen))
    y = _initial_outputs(plant, state, n_out)
    sidx = setup.sensor_idx
    noise, sgain, sbias, again = setup.noise, setup.sensor_gain, setup.sensor_bias, \
        setup.actuator_gain
    orders, amps, phs, force = setup.orders, setup.amplitudes, setup.phases, setup.force
    phase_start, omega_arr, t_start = setup.phase_start, setup.omega, setup.t_start
    two_pi = 2.0 * math.pi
    lim = torque_limit_nm * (1.0 + 1e-9)
    offset_cmd = np.full(n_act, scenario.offset_torque_nm)
    advance = plant.advance
    step = controller.step if controller is not None else None
    diag_every = int(diagnostics_every)
    diag_rows: list[dict[str, Any]] = []
    diag_t: list[float] = []

    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=n, desc=f"simulate {cname}", unit="sample", leave=False)
    check_every = 256
    wall0 = _time.perf_counter()
    k = 0
    try:
        for k in range(n):
            m = y[sidx]
            if sgain is not None:
                m = m * sgain[k]
            if sbias is not None:
                m = m + sbias[k]
            if noise is not None:
                m = m + noise[k]
            meas[k] = m
            t = t_start[k]
            if step is None:
                u = offset_cmd
            else:
                phi = phase_start[k]
                u = step(t, phi % two_pi, omega_arr[k], m)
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
                    if k:  # a non-finite plant output is the plant's fault: say so first
                        _check_block(setup, outputs[:k], 0, plant)
                    _raise_command(cname, t, u, m, n_act, torque_limit_nm)
            commands[k] = u
            ua = u if again is None else u * again[k]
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
            if step is not None and k % diag_every == 0:
                diag_t.append(t)
                diag_rows.append(controller.diagnostics())
            if (k + 1) % check_every == 0:
                _check_block(setup, outputs[: k + 1], k + 1 - check_every, plant)
                if bar is not None:
                    bar.update(check_every)
    finally:
        if bar is not None:
            bar.close()
    _check_block(setup, outputs, (n // check_every) * check_every if n >= check_every else 0,
                 plant)
    wall = _time.perf_counter() - wall0
    meas[n] = _measure_at(setup, outputs[-1, sidx], n)
    signals = {name: outputs[:, i] for name, i in zip(setup.record_names, setup.record_idx)}
    signals["measurement"] = meas[1:]
    signals["command"] = commands
    signals["rotor_phase"] = setup.phase_end
    signals["rotor_speed"] = setup.omega
    meta = setup.metadata(plant, controller, scenario)
    meta["controller_info"] = {
        "harmonics": list(info.harmonics), "torque_limit_nm": info.torque_limit_nm,
        "rms_torque_limit_nm": info.rms_torque_limit_nm,
        "offset_torque_nm": info.offset_torque_nm, "seed": info.seed,
    }
    meta["wall_time_s"] = wall
    meta["final_state"] = np.asarray(state, dtype=float).tolist()
    diag_time, diags = _collect_diagnostics(diag_t, diag_rows)
    return Result(t_start + dt, signals, meta, diag_time, diags)


def _measure_at(setup: _Setup, y_sensor: np.ndarray, k: int) -> np.ndarray:
    m = np.array(y_sensor, dtype=float)
    if setup.sensor_gain is not None:
        m *= setup.sensor_gain[k]
    if setup.sensor_bias is not None:
        m += setup.sensor_bias[k]
    if setup.noise is not None:
        m += setup.noise[k]
    return m


class _BadCommand(Exception):
    pass


def _raise_command(cname: str, t: float, u: Any, m: np.ndarray, n_act: int,
                   limit: float) -> None:
    if not np.isfinite(m).all():
        raise SimulationError(f"non-finite measurement {m.tolist()} at t = {t:.6f} s fed to "
                              f"controller {cname}", t, {"measurement": float(np.nan)})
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
    out = {k: np.empty(len(rows)) for k in keys}
    for i, row in enumerate(rows):
        for k in keys:
            v = row.get(k)
            out[k][i] = float(v) if _is_scalar(v) else (out[k][i - 1] if i else math.nan)
    return np.asarray(times), out


def _is_scalar(v: Any) -> bool:
    return isinstance(v, (int, float, bool, np.integer, np.floating, np.bool_)) or (
        isinstance(v, np.ndarray) and v.ndim == 0)
