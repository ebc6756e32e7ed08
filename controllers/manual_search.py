"""The thesis's manual magnitude/phase search (Section 6.2) as an algorithm.

Section 6.2: "The electric motor was used in torque control, where the magnitude and
relative phase of a sinusoidal input was fed into the motor. For each displacement input
frequency, the same torque frequency was demanded. The magnitude and phase of the torque
was varied at each frequency until a minimum net load force was confirmed ... The dynamic
torque magnitude was adjusted in 0.14 Nm increments and the torque phase in 5 degree
increments", on top of the constant -1 N m offset.

The command is ``T = offset + M sin(phi + P)`` with ``phi`` the blade-passing phase of the
displacement input ``x = X sin(phi)``; ``P`` is therefore the torque phase relative to the
displacement input. ``M`` lives on the grid ``i * 0.14`` N m (i >= 1) and ``P`` on the grid
``j * 5`` deg.

The procedure (what a person at the rig does; :func:`search_procedure`):

1. warm-up: run the passive device (offset only) for ``warmup_revolutions`` and measure its
   fundamental (the reference);
2. coarse phase sweep: at the starting magnitude, phases every ``coarse_phase_step_deg``
   (30 deg) round the full circle; keep the best;
3. fine phase sweep: 5 deg steps within +/- (coarse step - 5 deg) of the best;
4. magnitude sweep at the best phase: one 0.14 N m step up at a time while the force keeps
   falling, then down likewise;
5. phase refinement at that magnitude: 5 deg steps either way while the force keeps falling;
6. repeat 4-5 until a round changes nothing (at most ``max_rounds``), then hold the best
   -- or the offset torque alone if no trial beat the passive device.

Each trial is held for ``settle_revolutions`` (steady state) and then measured over
``measure_revolutions`` whole revolutions: the fundamental amplitude of the measured F_net
(sensor channel 0) by a DFT over whole revolutions. A grid point is never tried twice (the
person remembers the reading).

Two implementations share :func:`search_procedure`: the :class:`ManualSearch` controller
(runs inside :func:`acsr.simulate` at the sample rate), and :func:`manual_search`, which
runs the same procedure as open-loop plant runs (``advance_many``, one compiled call per
trial) for experiments.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any, Generator

import numpy as np

from acsr.params import check_value
from acsr.protocols import ControllerInfo, Drive
from controllers._base import ControllerBase

__all__ = [
    "ManualSearch",
    "SearchSettings",
    "SearchOutcome",
    "Trial",
    "search_procedure",
    "manual_search",
    "sinusoid_commands",
]

_TWO_PI = 2.0 * math.pi


@dataclass(frozen=True)
class SearchSettings:
    """Settings of the manual search (defaults: Section 6.2).

    Attributes
    ----------
    magnitude_step_nm : float
        Dynamic torque increment [N m] (0.14 N m, Section 6.2).
    phase_step_deg : float
        Phase increment [deg] (5 deg, Section 6.2); must divide 360.
    initial_magnitude_nm : float
        Starting magnitude [N m]; rounded to the grid.
    coarse_phase_step_deg : float
        Step of the first, full-circle phase sweep [deg]; a multiple of ``phase_step_deg``.
    settle_revolutions : int
        Revolutions each trial is held before measuring [-].
    measure_revolutions : int
        Whole revolutions over which the fundamental is measured [-].
    warmup_revolutions : int
        Passive revolutions before the first trial [-].
    max_rounds : int
        Maximum magnitude/phase refinement rounds [-].
    max_magnitude_nm : float | None
        Largest magnitude tried [N m]; default ``torque_limit - |offset|``.
    objective : {"fundamental", "rms"}
        What is minimised: the fundamental amplitude of F_net (default) or its RMS.
    min_improvement : float
        Fraction by which the best trial must beat the passive device to be held [-];
        otherwise the search holds the offset torque alone.
    """

    magnitude_step_nm: float = 0.14
    phase_step_deg: float = 5.0
    initial_magnitude_nm: float = 0.56
    coarse_phase_step_deg: float = 30.0
    settle_revolutions: int = 10
    measure_revolutions: int = 5
    warmup_revolutions: int = 10
    max_rounds: int = 6
    max_magnitude_nm: float | None = None
    objective: str = "fundamental"
    min_improvement: float = 0.01

    def __post_init__(self) -> None:
        check_value("SearchSettings.min_improvement", self.min_improvement, "-",
                    "unit_interval")
        check_value("SearchSettings.magnitude_step_nm", self.magnitude_step_nm, "N m")
        check_value("SearchSettings.phase_step_deg", self.phase_step_deg, "deg")
        check_value("SearchSettings.initial_magnitude_nm", self.initial_magnitude_nm, "N m")
        check_value("SearchSettings.coarse_phase_step_deg", self.coarse_phase_step_deg, "deg")
        n_phase = 360.0 / self.phase_step_deg
        if abs(n_phase - round(n_phase)) > 1e-9:
            raise ValueError(f"SearchSettings.phase_step_deg = {self.phase_step_deg} deg must "
                             "divide 360 deg")
        ratio = self.coarse_phase_step_deg / self.phase_step_deg
        if abs(ratio - round(ratio)) > 1e-9:
            raise ValueError(f"SearchSettings.coarse_phase_step_deg = "
                             f"{self.coarse_phase_step_deg} deg must be a multiple of "
                             f"phase_step_deg = {self.phase_step_deg} deg")
        for name in ("settle_revolutions", "measure_revolutions", "warmup_revolutions",
                     "max_rounds"):
            v = getattr(self, name)
            if isinstance(v, bool) or int(v) != v or v < (0 if name == "warmup_revolutions"
                                                         else 1):
                raise ValueError(f"SearchSettings.{name} = {v!r} revolutions must be a "
                                 "positive integer")
        if self.max_magnitude_nm is not None:
            check_value("SearchSettings.max_magnitude_nm", self.max_magnitude_nm, "N m")
        if self.objective not in ("fundamental", "rms"):
            raise ValueError(f"SearchSettings.objective = {self.objective!r} - expected "
                             "'fundamental' or 'rms'")

    @property
    def n_phases(self) -> int:
        """Number of phase grid points round the circle [-]."""
        return int(round(360.0 / self.phase_step_deg))

    def magnitude(self, i: int) -> float:
        """Magnitude of grid index ``i`` [N m]."""
        return i * self.magnitude_step_nm

    def phase_rad(self, j: int) -> float:
        """Phase of grid index ``j`` wrapped to (-180, 180] deg, in [rad]."""
        deg = (j % self.n_phases) * self.phase_step_deg
        if deg > 180.0:
            deg -= 360.0
        return math.radians(deg)


@dataclass(frozen=True)
class Trial:
    """One trial: grid point, torque and the measured value.

    Attributes
    ----------
    magnitude_nm : float
        Dynamic torque magnitude [N m].
    phase_deg : float
        Torque phase relative to the displacement input [deg].
    value : float
        Measured objective (fundamental amplitude or RMS of F_net) [N].
    shaft_reversed : bool | None
        Whether the pump-shaft torque changed sign during the measurement (the gear pump
        crossed its free play); None when the plant has no ``shaft_torque`` output.
    """

    magnitude_nm: float
    phase_deg: float
    value: float
    shaft_reversed: bool | None = None


@dataclass
class SearchOutcome:
    """What the search found.

    Attributes
    ----------
    magnitude_nm, phase_deg : float
        Best dynamic torque magnitude [N m] and phase [deg].
    value : float
        Objective at the best point [N].
    passive_value : float
        Objective of the passive device measured in the warm-up [N].
    improved : bool
        Whether the best trial beat the passive device; if not, the search holds the
        offset torque alone (magnitude 0), as a person would.
    trials : list[Trial]
        Every trial in order.
    plant_seconds : float
        Plant time spent (warm-up + trials) [s].
    """

    magnitude_nm: float = 0.0
    phase_deg: float = 0.0
    value: float = math.inf
    passive_value: float = math.nan
    improved: bool = True
    trials: list[Trial] = field(default_factory=list)
    plant_seconds: float = 0.0

    @property
    def phase_rad(self) -> float:
        """Best phase [rad]."""
        return math.radians(self.phase_deg)

    def to_dict(self) -> dict[str, Any]:
        """JSON-able form with the trial list and ``n_trials``."""
        d = asdict(self)
        d["trials"] = [asdict(t) for t in self.trials]
        d["n_trials"] = len(self.trials)
        return d


def search_procedure(settings: SearchSettings, max_magnitude_nm: float
                     ) -> Generator[tuple[int, int], float, tuple[int, int, float]]:
    """The grid search as a coroutine: yields grid indices ``(i, j)`` to try, receives
    the measured objective [N] via ``send``; returns ``(i, j, value)`` of the best.

    ``i`` indexes the magnitude ``i * magnitude_step_nm``, ``j`` the phase
    ``j * phase_step_deg``. See the module docstring for the procedure.
    """
    n_phase = settings.n_phases
    i_max = max(1, int(math.floor(max_magnitude_nm / settings.magnitude_step_nm + 1e-9)))
    i0 = min(i_max, max(1, int(round(settings.initial_magnitude_nm /
                                      settings.magnitude_step_nm))))
    seen: dict[tuple[int, int], float] = {}

    def key(i: int, j: int) -> tuple[int, int]:
        return i, j % n_phase

    # helper generator: evaluate (i, j), memoised
    def evaluate(i: int, j: int):
        k = key(i, j)
        if k not in seen:
            seen[k] = yield k
        return seen[k]

    best = (i0, 0, math.inf)

    def better(i, j, v, b):
        return (i, j % n_phase, v) if v < b[2] else b

    # 2. coarse phase sweep at the starting magnitude
    coarse = int(round(settings.coarse_phase_step_deg / settings.phase_step_deg))
    for j in range(0, n_phase, coarse):
        v = yield from evaluate(i0, j)
        best = better(i0, j, v, best)
    # 3. fine sweep around the best coarse phase
    jb = best[1]
    for dj in range(-(coarse - 1), coarse):
        if dj == 0:
            continue
        v = yield from evaluate(i0, jb + dj)
        best = better(i0, jb + dj, v, best)
    # 4-6. alternate magnitude and phase hill climbs on the grid
    for _ in range(settings.max_rounds):
        before = best
        i, j = best[0], best[1]
        for direction in (+1, -1):  # magnitude up, then down
            ii = i
            while 1 <= ii + direction <= i_max:
                ii += direction
                v = yield from evaluate(ii, j)
                if v < best[2]:
                    best = (ii, j % n_phase, v)
                else:
                    break
        i = best[0]
        for direction in (+1, -1):  # phase either way
            jj = best[1]
            while True:
                jj += direction
                v = yield from evaluate(i, jj)
                if v < best[2]:
                    best = (i, jj % n_phase, v)
                else:
                    break
        if best[:2] == before[:2]:
            break
    return best


def _objective_from_samples(y: np.ndarray, phase: np.ndarray, kind: str) -> float:
    """Fundamental amplitude (or RMS of the dynamic part) over the samples' whole
    revolutions: the fundamental by :func:`acsr.results.phase_fourier` over exactly the
    last ``R`` revolutions, ``R`` the samples' span rounded to whole revolutions (so that
    neither the static force nor the other harmonics leak into it when a revolution is
    not a whole number of samples), the RMS weighted by the phase increments."""
    dphi = np.diff(phase)
    yw = y[1:]
    span = float(dphi.sum())
    if kind == "rms":
        w = dphi / span
        mean = float(np.dot(w, yw))
        return float(math.sqrt(np.dot(w, (yw - mean) ** 2)))
    from acsr.results import phase_fourier

    revs = max(1, round(span / (2.0 * math.pi)))
    start = max(phase[-1] - 2.0 * math.pi * revs, phase[0])
    c, _ = phase_fourier(y, phase, np.array([start, phase[-1]]), 1)
    return float(abs(c[0, 0]))


class ManualSearch(ControllerBase):
    """The Section 6.2 manual search as a controller (see the module docstring).

    Parameters
    ----------
    settings : SearchSettings | None
        Search settings; default Section 6.2's 0.14 N m / 5 deg grid.
    sensor : int
        Measurement channel of F_net [-].

    Notes
    -----
    The sinusoid is evaluated at the middle of each hold interval, so the fundamental of
    the held (ZOH) torque has exactly the grid phase. Diagnostics: ``trials``,
    ``plant_seconds``, ``best_magnitude_nm``, ``best_phase_deg``, ``best_value_n``,
    ``magnitude_nm``, ``phase_deg`` (current trial), ``searching`` (1 until done),
    ``passive_value_n``.
    """

    def __init__(self, settings: SearchSettings | None = None, sensor: int = 0) -> None:
        self.settings = settings or SearchSettings()
        if int(sensor) != sensor or sensor < 0:
            raise ValueError(f"ManualSearch.sensor = {sensor!r} must be a channel index")
        self.sensor = int(sensor)

    def describe(self) -> dict[str, Any]:
        return {"name": "ManualSearch", "settings": asdict(self.settings),
                "sensor": self.sensor}

    def _reset(self, info: ControllerInfo) -> None:
        s = self.settings
        if self.sensor >= info.n_sensors:
            raise ValueError(f"ManualSearch.sensor = {self.sensor} but the plant has "
                             f"{info.n_sensors} sensor(s)")
        max_mag = s.max_magnitude_nm
        if max_mag is None:
            max_mag = info.torque_limit_nm - abs(info.offset_torque_nm)
        if max_mag <= 0:
            raise ValueError(f"ManualSearch: no torque left for a dynamic part (limit "
                             f"{info.torque_limit_nm} N m, offset {info.offset_torque_nm} N m)")
        if abs(info.offset_torque_nm) + max_mag > info.torque_limit_nm * (1 + 1e-12):
            raise ValueError(f"SearchSettings.max_magnitude_nm = {max_mag} N m plus the offset "
                             f"exceeds the torque limit {info.torque_limit_nm} N m")
        self._dt = 1.0 / info.sample_rate_hz
        self._gen = search_procedure(s, max_mag)
        self._outcome = SearchOutcome()
        self._magnitude = 0.0
        self._phase = 0.0
        self._warmup = True  # passive warm-up before the first trial
        self._stage = "settle"
        self._stage_revs = max(s.warmup_revolutions - s.measure_revolutions, 0)
        self._rev = 0  # revolutions completed in the current stage
        self._prev_phase: float | None = None
        self._unwrapped = 0.0
        self._rev_index = 0
        self._ys: list[float] = []
        self._ps: list[float] = []
        self._last = (0.0, 0.0)
        self._t = 0.0
        self._done = False
        if self._stage_revs == 0:
            self._start_measure()
        self._update_diag()

    def _start_measure(self) -> None:
        self._stage, self._rev = "measure", 0
        self._stage_revs = self.settings.measure_revolutions
        # seed with the last sample so every window sample is weighted by its increment
        self._ys = [self._last[0]]
        self._ps = [self._last[1]]

    def _next_trial(self, value: float | None) -> None:
        try:
            i, j = self._gen.send(value) if value is not None else next(self._gen)
        except StopIteration as stop:
            i, j, v = stop.value
            self._magnitude = self.settings.magnitude(i)
            self._phase = self.settings.phase_rad(j)
            if not v < (1.0 - self.settings.min_improvement) * self._outcome.passive_value:
                self._magnitude, self._phase, v = 0.0, 0.0, self._outcome.passive_value
                self._outcome.improved = False
            self._outcome.magnitude_nm = self._magnitude
            self._outcome.phase_deg = math.degrees(self._phase)
            self._outcome.value = v
            self._outcome.plant_seconds = self._t
            self._stage = "hold"
            self._done = True
            return
        self._magnitude = self.settings.magnitude(i)
        self._phase = self.settings.phase_rad(j)
        self._stage, self._rev = "settle", 0
        self._stage_revs = self.settings.settle_revolutions

    def _end_of_revolution(self) -> None:
        self._rev += 1
        if self._rev < self._stage_revs:
            return
        if self._stage == "settle":
            self._start_measure()
        elif self._stage == "measure":
            value = _objective_from_samples(np.asarray(self._ys), np.asarray(self._ps),
                                            self.settings.objective)
            if self._warmup:
                self._warmup = False
                self._outcome.passive_value = value
                self._next_trial(None)
            else:
                self._outcome.trials.append(Trial(self._magnitude, math.degrees(self._phase),
                                                  value))
                if value < self._outcome.value:
                    self._outcome.value = value
                    self._outcome.magnitude_nm = self._magnitude
                    self._outcome.phase_deg = math.degrees(self._phase)
                self._next_trial(value)
        self._update_diag()

    def step(self, t: float, rotor_phase: float, rotor_speed: float,
             measurement: np.ndarray) -> np.ndarray:
        """Return ``offset + M sin(phi_mid + P)`` [N m], shape (n_actuators,)."""
        self._t = t
        if self._prev_phase is None:
            self._unwrapped = rotor_phase
            self._rev_index = int(math.floor(rotor_phase / _TWO_PI + 1e-9))
        else:
            d = rotor_phase - self._prev_phase
            if d < -math.pi:
                d += _TWO_PI
            self._unwrapped += d
            r = int(math.floor(self._unwrapped / _TWO_PI + 1e-9))
            if r > self._rev_index:  # a revolution boundary: stages change here
                self._rev_index = r
                if not self._done:
                    self._end_of_revolution()
        self._prev_phase = rotor_phase
        y = float(measurement[self.sensor])
        if self._stage == "measure":
            self._ys.append(y)
            self._ps.append(self._unwrapped)
        self._last = (y, self._unwrapped)
        if self._warmup:
            dyn = 0.0
        else:
            dyn = self._magnitude * math.sin(rotor_phase + 0.5 * rotor_speed * self._dt
                                             + self._phase)
        self._command.fill(self.offset + dyn)
        return self._command

    def _update_diag(self) -> None:
        o = self._outcome
        self._diag = {
            "trials": len(o.trials),
            "plant_seconds": o.plant_seconds if self._done else self._t,
            "best_magnitude_nm": o.magnitude_nm,
            "best_phase_deg": o.phase_deg,
            "best_value_n": o.value if math.isfinite(o.value) else 0.0,
            "passive_value_n": o.passive_value if math.isfinite(o.passive_value) else 0.0,
            "magnitude_nm": self._magnitude,
            "phase_deg": math.degrees(self._phase),
            "searching": 0 if self._done else 1,
        }

    def diagnostics(self) -> dict[str, Any]:
        if not self._done:
            self._diag["plant_seconds"] = self._t
        return dict(self._diag)

    @property
    def outcome(self) -> SearchOutcome:
        """The search outcome so far (complete once ``diagnostics()['searching'] == 0``)."""
        return self._outcome


# --------------------------------------------------------------------------------------
# Offline: the same procedure as open-loop plant runs
# --------------------------------------------------------------------------------------
def sinusoid_commands(scenario: Any, t0: float, n: int, sample_rate_hz: float,
                      magnitude_nm: float, phase_rad: float, n_actuators: int = 1
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Commands ``offset + M sin(phi_mid + P)`` for ``n`` intervals from ``t0`` [s].

    Returns
    -------
    commands, phase0, omega : np.ndarray
        (n, n_actuators) [N m]; interval start phases (unwrapped) [rad] and held rates
        [rad/s], shape (n,).
    """
    dt = 1.0 / sample_rate_hz
    t = t0 + np.arange(n) * dt
    phase0 = scenario.phase(t)
    omega = (scenario.phase(t + dt) - phase0) / dt
    u = scenario.offset_torque_nm + magnitude_nm * np.sin(phase0 + 0.5 * omega * dt + phase_rad)
    return np.repeat(u[:, None], n_actuators, axis=1), phase0, omega


def _run_segment(plant: Any, state: np.ndarray, scenario: Any, t0: float, n: int,
                 fs: float, magnitude: float, phase: float, n_act: int
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    dt = 1.0 / fs
    cmd, phase0, omega = sinusoid_commands(scenario, t0, n, fs, magnitude, phase, n_act)
    if hasattr(plant, "advance_many"):
        state, out = plant.advance_many(state, t0, dt, cmd, phase0, omega, scenario.orders,
                                        scenario.amplitudes, scenario.phases)
    else:
        out = np.empty((n, len(plant.output_names)))
        for k in range(n):
            d = Drive(phase0[k], omega[k], scenario.orders, scenario.amplitudes,
                      scenario.phases, scenario.force_amplitudes)
            state, out[k] = plant.advance(state, t0 + k * dt, dt, cmd[k], d)
    if not np.isfinite(out).all():
        from acsr.loop import SimulationError

        k = int(np.argmax(~np.isfinite(out).all(axis=1)))
        raise SimulationError(f"manual_search: non-finite plant outputs at t = "
                              f"{t0 + (k + 1) * dt:.6f} s (M = {magnitude} N m, P = "
                              f"{math.degrees(phase):.1f} deg)", t0 + (k + 1) * dt)
    return state, out, phase0 + omega * dt  # phases at the end of each interval


def _samples_for(scenario: Any, t0: float, revolutions: int, fs: float) -> int:
    # number of samples over which the blade-passing phase advances ``revolutions`` turns
    f = float(scenario.frequency(t0))
    return max(3, int(round(revolutions * fs / f)))


def manual_search(plant: Any, scenario: Any, settings: SearchSettings | None = None,
                  sample_rate_hz: float = 2000.0, torque_limit_nm: float = 6.0,
                  sensor: str = "F_net", progress: bool = False,
                  seed: int | None = None) -> tuple[SearchOutcome, np.ndarray, float]:
    """Run the Section 6.2 search with open-loop plant runs (fast, for experiments).

    The plant state carries over from trial to trial as on the rig; each trial is
    ``settle_revolutions + measure_revolutions`` long and run in one ``advance_many``
    call. Measurement noise (``scenario.noise``, seeded) is added to the sensor before the
    DFT, as the controller would see it.

    Parameters
    ----------
    plant : Plant
        The plant.
    scenario : Scenario
        Excitation and offset torque; its ``duration_s`` is ignored (the search takes as
        long as it takes).
    settings : SearchSettings | None
        Search settings (default Section 6.2).
    sample_rate_hz : float
        Command hold rate [Hz].
    torque_limit_nm : float
        Peak torque [N m]; bounds the magnitude grid to ``limit - |offset|``.
    sensor : str
        Output whose fundamental is minimised.
    progress : bool
        tqdm bar over trials.
    seed : int | None
        Noise seed (default ``scenario.seed``).

    Returns
    -------
    SearchOutcome, np.ndarray, float
        The outcome, the final plant state and the final time [s] (to continue from).
    """
    s = settings or SearchSettings()
    fs = check_value("sample_rate_hz", sample_rate_hz, "Hz")
    check_value("torque_limit_nm", torque_limit_nm, "N m")
    if sensor not in plant.output_names:
        raise ValueError(f"manual_search: sensor {sensor!r} not in plant outputs "
                         f"{list(plant.output_names)}")
    max_mag = s.max_magnitude_nm
    if max_mag is None:
        max_mag = torque_limit_nm - abs(scenario.offset_torque_nm)
    if max_mag <= 0 or abs(scenario.offset_torque_nm) + max_mag > torque_limit_nm * (1 + 1e-12):
        raise ValueError(f"manual_search: max magnitude {max_mag} N m with offset "
                         f"{scenario.offset_torque_nm} N m does not fit the torque limit "
                         f"{torque_limit_nm} N m")
    idx = plant.output_names.index(sensor)
    shaft = (plant.output_names.index("shaft_torque") if "shaft_torque" in plant.output_names
             else None)
    n_act = len(plant.input_names)
    rng = np.random.default_rng(scenario.seed if seed is None else seed)
    state = np.asarray(plant.reset(scenario), dtype=float)
    t = 0.0
    outcome = SearchOutcome()

    def measure(out: np.ndarray, ph: np.ndarray, revolutions: int) -> float:
        y = out[:, idx]
        if scenario.noise > 0:
            y = y + rng.normal(0.0, scenario.noise, y.shape)
        m = _samples_for(scenario, t, revolutions, fs)
        return _objective_from_samples(y[-m - 1:], ph[-m - 1:], s.objective)

    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(desc=f"manual search {scenario.frequency_hz:g} Hz", unit="trial",
                   leave=False)
    try:
        n = _samples_for(scenario, t, max(s.warmup_revolutions, s.measure_revolutions), fs)
        state, out, ph = _run_segment(plant, state, scenario, t, n, fs, 0.0, 0.0, n_act)
        t += n / fs
        outcome.passive_value = measure(out, ph, min(s.measure_revolutions,
                                                     max(s.warmup_revolutions, 1)))
        gen = search_procedure(s, max_mag)
        value: float | None = None
        while True:
            try:
                i, j = gen.send(value) if value is not None else next(gen)
            except StopIteration as stop:
                bi, bj, bv = stop.value
                outcome.magnitude_nm = s.magnitude(bi)
                outcome.phase_deg = math.degrees(s.phase_rad(bj))
                outcome.value = bv
                if not bv < (1.0 - s.min_improvement) * outcome.passive_value:
                    outcome.magnitude_nm, outcome.phase_deg = 0.0, 0.0
                    outcome.value = outcome.passive_value
                    outcome.improved = False
                break
            mag, ph_rad = s.magnitude(i), s.phase_rad(j)
            n = _samples_for(scenario, t, s.settle_revolutions + s.measure_revolutions, fs)
            state, out, ph = _run_segment(plant, state, scenario, t, n, fs, mag, ph_rad, n_act)
            t += n / fs
            value = measure(out, ph, s.measure_revolutions)
            reversed_ = None
            if shaft is not None:
                m = _samples_for(scenario, t, s.measure_revolutions, fs)
                ts = out[-m:, shaft]
                reversed_ = bool(ts.max() > 0.0 and ts.min() < 0.0)
            outcome.trials.append(Trial(mag, math.degrees(ph_rad), value, reversed_))
            if bar is not None:
                bar.update(1)
    finally:
        if bar is not None:
            bar.close()
    outcome.plant_seconds = t
    return outcome, state, t
