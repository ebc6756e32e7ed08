"""Closed-loop studies: one run of a controller on a plant, reduced to the named metrics.

``evaluate(plant, controller, scenario, model_plant=None, **options)`` runs the passive
reference and the closed loop and returns a :class:`StudyResult` whose ``metrics`` are the
figures of merit every experiment reports (:data:`METRICS`: name -> unit, meaning).
``model_plant`` is the nominal plant the controller is designed on: its
``controller_info_data()`` (secondary path, shaft-torque model, plant data) goes into the
:class:`~acsr.protocols.ControllerInfo`, while ``plant`` is the true one simulated (and
the passive reference). With ``model_plant=None`` the controller sees the true plant.

:func:`measure` computes the same metrics from Results already simulated (e.g. an
open-loop run with commands found by a manual search).

Metrics are computed over the last ``last_revolutions`` whole revolutions (default 10)
of channel ``channel`` of ``F_net`` (:mod:`acsr.metrics`); per-order values are flat keys
with an ``_h{k}`` suffix (``attenuation_db_h2``), so that every metric is a scalar (a
column of a table, a variable of a sweep). A metric whose signal the plant does not
record (``shaft_torque``, ``electrical_power``) is NaN.

This module sits above ``plants`` and ``controllers`` (it builds controllers by name,
:func:`make_controller`); the core modules (``acsr.loop``, ``acsr.metrics`` ...) never
import it.
"""

from __future__ import annotations

import functools
import inspect
import math
from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np

from acsr import metrics as M
from acsr.results import Result
from acsr.scenarios import Scenario

__all__ = ["CONTROLLERS", "METRICS", "ModelPlant", "StudyResult", "default_plant", "evaluate",
           "evaluate_many", "failed_metrics", "legacy_layout", "make_controller", "measure",
           "metric_names", "passive_references"]

#: Controller names :func:`make_controller` knows -> class in ``controllers`` (None:
#: passive, the scenario's offset torque only).
CONTROLLERS: dict[str, str | None] = {"passive": None, "fxlms": "FxLMS", "hhc": "HHC",
                                      "qp": "QPAllocator"}

#: Scalar metrics: name -> (unit, meaning). ``{k}`` keys exist for orders 1..n.
METRICS: dict[str, tuple[str, str]] = {
    "failed": ("-", "the run raised (SimulationError, a non-finite value or a solver "
                    "failure); every numeric metric is then NaN"),
    "error": ("-", "'Type: message' of the failure, '' when the run succeeded"),
    "failure_time_s": ("s", "simulation time of the failure (NaN: none, or not known)"),
    "fundamental_attenuation_db": ("dB", "F_net fundamental vs the passive EHA's, "
                                         "20 log10(passive / controlled)"),
    "attenuation_db_h{k}": ("dB", "F_net order k vs the passive EHA's"),
    "attenuation_vs_baseline_db_h{k}": ("dB", "F_net order k vs the eq 6.1 baseline strut "
                                              "for the same input (NaN: order not in the "
                                              "input)"),
    "harmonic_n_h{k}": ("N", "F_net amplitude of order k"),
    "fundamental_n": ("N", "F_net fundamental amplitude"),
    "rms_n": ("N", "F_net RMS, mean removed"),
    "rms_ratio_vs_baseline": ("-", "F_net RMS over the eq 6.1 baseline strut's (the "
                                   "plant's strut stiffness and damping; the rig: 14.6 "
                                   "kN/mm, 40 kN s/m), orders 1..n"),
    "rms_ratio_vs_passive": ("-", "F_net RMS over the passive EHA's"),
    "peak_torque_nm": ("N m", "peak |command| over the whole record"),
    "rms_torque_nm": ("N m", "RMS command including the mean (thermal load)"),
    "mean_torque_nm": ("N m", "mean command (actuator channel 0)"),
    "torque_nm_h{k}": ("N m", "command amplitude of order k"),
    "mean_electrical_power_w": ("W", "mean electrical power"),
    "torque_reversals": ("-", "pump-shaft torque sign changes (0.02 N m hysteresis)"),
    "torque_reversals_whole_record": ("-", "the same from t = 0"),
    "min_abs_shaft_torque_last_10_rev_nm": ("N m", "smallest |shaft torque| in the window"),
    "shaft_unloaded_fraction": ("-", "time share with |shaft torque| < 0.02 N m (in the "
                                     "gear-pump free play)"),
    "convergence_revolutions": ("rev", "first revolution after which the per-revolution "
                                       "fundamental stays within 1 dB of its final value "
                                       "(mean of the last 5); inf: never"),
    "convergence_revolutions_30db": ("rev", "first revolution after which the "
                                            "per-revolution fundamental stays >= 30 dB "
                                            "below the passive level; inf: never"),
    "fundamental_spread_last_10_rev_db": ("dB", "max / min per-revolution fundamental "
                                                "over the last 10 revolutions"),
    "fallback": ("-", "the controller's divergence watchdog fell back"),
    "fallback_reason": ("-", "the controller's reason for falling back ('' if none)"),
}

_SIMULATE_OPTIONS = ("sample_rate_hz", "harmonics", "torque_limit_nm", "rms_torque_limit_nm",
                     "record", "diagnostics_every", "block_stepping")


def metric_names(n_harmonics: int = 5) -> tuple[str, ...]:
    """The keys of :attr:`StudyResult.metrics` for orders 1..``n_harmonics``."""
    out: list[str] = []
    for key in METRICS:
        if "{k}" in key:
            out.extend(key.format(k=k) for k in range(1, n_harmonics + 1))
        else:
            out.append(key)
    return tuple(out)


def failed_metrics(error: BaseException | str, n_harmonics: int = 5,
                   time_s: float = math.nan) -> dict[str, Any]:
    """The metrics of a failed run: ``failed`` True, ``error``, every number NaN."""
    msg = error if isinstance(error, str) else f"{type(error).__name__}: {error}"
    out: dict[str, Any] = {k: math.nan for k in metric_names(n_harmonics)}
    out.update(failed=True, error=msg, failure_time_s=float(time_s), fallback=False,
               fallback_reason="")
    return out


@dataclass(frozen=True)
class StudyResult:
    """What :func:`evaluate` returns.

    Attributes
    ----------
    metrics : dict[str, Any]
        Scalar metrics, keys :func:`metric_names` (units in :data:`METRICS`).
    result : Result | None
        The closed-loop record (None when the run failed before returning one).
    passive : Result | None
        The passive reference on the same plant and scenario.
    fundamental_per_revolution : np.ndarray
        F_net fundamental of each whole revolution of ``result`` [N], shape (R,).
    controller : dict[str, Any]
        The controller's ``describe()`` (empty for passive).
    """

    metrics: dict[str, Any]
    result: Result | None = None
    passive: Result | None = None
    fundamental_per_revolution: np.ndarray = field(default_factory=lambda: np.zeros(0))
    controller: dict[str, Any] = field(default_factory=dict)

    @property
    def failed(self) -> bool:
        return bool(self.metrics["failed"])

    def per_order(self, name: str) -> np.ndarray:
        """The ``name_h1 .. name_hn`` metrics as an array, e.g. ``per_order("attenuation_db")``."""
        vals = []
        k = 1
        while f"{name}_h{k}" in self.metrics:
            vals.append(self.metrics[f"{name}_h{k}"])
            k += 1
        if not vals:
            raise KeyError(f"no per-order metric {name!r}_h1..; per-order names: "
                           f"{sorted({m.rsplit('_h', 1)[0] for m in METRICS if '{k}' in m})}")
        return np.asarray(vals, dtype=float)

    def to_dict(self) -> dict[str, Any]:
        """JSON-able: the metrics, ``fundamental_per_revolution_n`` and ``controller``."""
        from acsr._io import to_jsonable

        return to_jsonable({**self.metrics,
                            "fundamental_per_revolution_n": self.fundamental_per_revolution,
                            "controller": self.controller}, fallback=repr)


class ModelPlant:
    """The true ``plant`` as the loop sees it, publishing ``model_plant``'s controller data.

    Every attribute is the true plant's (it is what is simulated), except
    ``controller_info_data()``, which is the nominal model's: the secondary path, the
    shaft-torque model and the plant data the controller is designed on
    (:func:`acsr.loop.controller_info`). ``describe()`` names both.
    """

    def __init__(self, plant: Any, model_plant: Any) -> None:
        if not hasattr(model_plant, "controller_info_data"):
            raise ValueError(f"model_plant {type(model_plant).__name__} has no "
                             "controller_info_data(); see acsr.protocols.Plant")
        self._plant = plant
        self._model = model_plant

    def __getattr__(self, name: str) -> Any:
        return getattr(self._plant, name)

    def controller_info_data(self) -> dict[str, Any]:
        return dict(self._model.controller_info_data())

    def describe(self) -> dict[str, Any]:
        from acsr.loop import describe

        out = describe(self._plant)
        out["model_plant"] = describe(self._model)
        return out


def default_plant(frequency_hz: float = 20.0, params: Any = None) -> Any:
    """The studies' plant: :func:`plants.default_plant` (the proof-of-concept EHA,
    Table 5.2, publishing its linearised shaft-torque model for ``frequency_hz`` [Hz]), or
    the same built on ``params`` (an :class:`acsr.params.EHAParams` preset, e.g. from
    ``--params FILE.toml``). Cached per process (a plant keeps no state between runs)."""
    import plants

    if params is None:
        return plants.default_plant(frequency_hz)
    return _preset_plant(float(frequency_hz), params)


@functools.lru_cache(maxsize=8)
def _preset_plant(frequency_hz: float, params: Any) -> Any:
    from acsr.params import EHAParams
    from plants import ResonantEHA, ShaftModelPlant

    if not isinstance(params, EHAParams):
        raise ValueError(f"default_plant: params must be an EHAParams, got "
                         f"{type(params).__name__}")
    return ShaftModelPlant(ResonantEHA(params), frequency_hz=frequency_hz)


def passive_references(plants: list[Any], scenario: Scenario, sample_rate_hz: float = 2000.0,
                       record: Any = "all", backend: str = "auto",
                       scenarios: list[Scenario] | None = None) -> list[Result | None]:
    """The passive reference runs of many plants on one scenario, in one batch.

    ``plants.simulate_batch`` runs them together (the lane kernel for a batch that fills
    three quarters of a lane block: about three times the scalar kernel's speed per
    core, bit for bit the same; ``backend`` as there) and :func:`acsr.loop.passive_result`
    makes each the :class:`Result` :func:`acsr.loop.run_open_loop` would return, to be
    given to :func:`evaluate` as ``passive``. An entry is None where the batch does not
    apply (a scenario with faults or a gearbox force, a plant the batch does not take, a
    plant that diverges): :func:`evaluate` then runs that reference itself, as before.
    ``scenarios`` (one per plant): the scenario each Result is of, ``scenario`` but for
    its ``seed`` (which acts on the measurement noise only, not on the plant).
    """
    from acsr.loop import passive_result
    from plants import simulate_batch

    if not plants:
        return []
    if scenarios is None:
        scenarios = [scenario] * len(plants)
    if len(scenarios) != len(plants):
        raise ValueError(f"passive_references: {len(scenarios)} scenarios for "
                         f"{len(plants)} plants")
    ref = {**scenario.to_dict(), "seed": None}
    for i, sc in enumerate(scenarios):
        if {**sc.to_dict(), "seed": None} != ref:
            raise ValueError(f"passive_references: scenarios[{i}] differs from scenario in "
                             "more than its seed (one batch runs one drive)")
    if scenario.faults or scenario.force_amplitude_n > 0.0:
        return [None] * len(plants)
    try:
        states, outputs = simulate_batch(list(plants), scenario, sample_rate_hz,
                                         backend=backend)
    except (RuntimeError, ArithmeticError, ValueError, AttributeError, TypeError):
        return [None] * len(plants)
    return [passive_result(p, scenarios[i], outputs[i], states[i], sample_rate_hz, record)
            for i, p in enumerate(plants)]


def make_controller(name: str, **options: Any) -> Any:
    """A controller from :data:`CONTROLLERS` by name with constructor ``options``
    (``"passive"``: None, and it takes no options)."""
    if name not in CONTROLLERS:
        raise ValueError(f"controller = {name!r}; one of {sorted(CONTROLLERS)}")
    cls_name = CONTROLLERS[name]
    if cls_name is None:
        if options:
            raise ValueError(f"controller 'passive' takes no options, got {sorted(options)}")
        return None
    import controllers

    return getattr(controllers, cls_name)(**options)


def _optional(fn, *args, **kwargs) -> Any:
    """``fn(...)`` or NaN when the signal it reads is not recorded."""
    try:
        return fn(*args, **kwargs)
    except KeyError:
        return math.nan


def _db(value: float, reference: float) -> float:
    if not (value > 0 and reference > 0 and math.isfinite(value) and math.isfinite(reference)):
        return math.nan
    return M.attenuation_db(value, reference)


def measure(result: Result, passive: Result, scenario: Scenario, n_harmonics: int = 5,
            last_revolutions: float = 10, channel: int = 0,
            convergence_revolutions: float | None = None) -> dict[str, Any]:
    """The :data:`METRICS` of ``result`` against ``passive`` (both on ``scenario``).

    ``convergence_revolutions`` overrides the 1 dB settling measure (e.g. the plant time
    of a manual search's trials). The controller-side keys (``fallback``, ...) are left
    to :func:`evaluate`; here ``failed`` is False and ``error`` ''.
    """
    return _measure(result, passive, scenario, n_harmonics, last_revolutions, channel,
                    convergence_revolutions)[0]


def _measure(result: Result, passive: Result, scenario: Scenario, n_harmonics: int,
             last_revolutions: float, channel: int, convergence_revolutions: float | None
             ) -> tuple[dict[str, Any], np.ndarray]:
    """:func:`measure`, and the per-revolution fundamental of ``result`` it computed
    (:func:`acsr.metrics.fundamental_per_revolution`: the StudyResult keeps it)."""
    n = int(n_harmonics)
    shared = _shared_pass(result, passive, n, last_revolutions, channel)
    if shared is None:
        h = M.harmonic_amplitudes(result, "F_net", n, last_revolutions, channel)
        h0 = M.harmonic_amplitudes(passive, "F_net", n, last_revolutions, channel)
        tq = M.torque_harmonics(result, "command", n, last_revolutions)
        power = _optional(M.mean_electrical_power, result, last_revolutions=last_revolutions)
        # (computed once: the 1 dB and 30 dB settling measures and the StudyResult read it)
        f_rev = M.fundamental_per_revolution(result, "F_net", channel)
        f_rev_pas = M.fundamental_per_revolution(passive, "F_net", channel)
    else:
        h, h0, tq, power, f_rev, f_rev_pas = shared
    # the baseline strut of the result's plant (its published stiffness and damping,
    # recorded by simulate: acsr.metrics.plant_baseline), not the rig's
    strut = M.plant_baseline(result)
    base = M.baseline_strut_harmonics(scenario, n, **strut)
    phase = result["rotor_phase"]
    last = phase >= phase[-1] - last_revolutions * 2 * math.pi
    if convergence_revolutions is None:
        try:
            convergence_revolutions = M._settling(f_rev, 1.0, 5)  # convergence_revolutions
        except ValueError:
            convergence_revolutions = math.inf
    f_pas = float(np.mean(f_rev_pas[-10:]))
    below = 20 * np.log10(f_pas / np.maximum(f_rev, 1e-300)) >= 30.0
    bad = np.flatnonzero(~below)
    conv30 = 0.0 if bad.size == 0 else (math.inf if bad[-1] == f_rev.size - 1
                                        else float(bad[-1] + 1))
    spread = 20 * np.log10(np.max(f_rev[-10:]) / max(np.min(f_rev[-10:]), 1e-300))
    rms = M.rms(result, "F_net", last_revolutions, channel)
    out: dict[str, Any] = {"failed": False, "error": "", "failure_time_s": math.nan,
                           "fundamental_attenuation_db": M.attenuation_db(h[0], h0[0])}
    for k in range(1, n + 1):
        out[f"attenuation_db_h{k}"] = _db(h[k - 1], h0[k - 1])
    for k in range(1, n + 1):
        out[f"attenuation_vs_baseline_db_h{k}"] = _db(h[k - 1], base[k - 1])
    for k in range(1, n + 1):
        out[f"harmonic_n_h{k}"] = float(h[k - 1])
    out.update({
        "fundamental_n": float(h[0]),
        "rms_n": rms,
        "rms_ratio_vs_baseline": rms / M.baseline_strut_rms(scenario, n, **strut),
        "rms_ratio_vs_passive": rms / M.rms(passive, "F_net", last_revolutions, channel),
        "peak_torque_nm": M.torque_peak(result, "command"),
        "rms_torque_nm": M.torque_rms(result, "command", last_revolutions),
        "mean_torque_nm": float(np.mean(result["command"][last, 0]))
        if result["command"].ndim > 1 else float(np.mean(result["command"][last])),
    })
    for k in range(1, n + 1):
        out[f"torque_nm_h{k}"] = float(tq[k - 1])
    out["mean_electrical_power_w"] = power
    if "shaft_torque" in result:
        shaft = result.channel("shaft_torque")
        out.update({
            "torque_reversals": M.torque_reversals(shaft[last]),
            "torque_reversals_whole_record": M.torque_reversals(shaft),
            "min_abs_shaft_torque_last_10_rev_nm": float(np.min(np.abs(shaft[last]))),
            "shaft_unloaded_fraction": float(np.mean(np.abs(shaft[last]) < 0.02)),
        })
    else:
        out.update({k: math.nan for k in ("torque_reversals", "torque_reversals_whole_record",
                                          "min_abs_shaft_torque_last_10_rev_nm",
                                          "shaft_unloaded_fraction")})
    out.update({"convergence_revolutions": convergence_revolutions,
                "convergence_revolutions_30db": conv30,
                "fundamental_spread_last_10_rev_db": float(spread),
                "fallback": False, "fallback_reason": ""})
    return out, f_rev



def _shared_pass(result: Result, passive: Result, n: int, last_revolutions: float,
                 channel: int) -> tuple | None:
    """The Fourier sums of :func:`_measure` in two passes instead of six: the window
    harmonics of the result's F_net and command, the mean of its electrical power and the
    passive F_net's harmonics as columns of one :func:`acsr.results.harmonic_analysis`,
    and both F_net's per-revolution fundamentals as columns of one
    :func:`acsr.results.phase_fourier`. Each column's arithmetic is the one-signal call's
    (the sums run per column, element by element), so the numbers are the same bits as
    :func:`acsr.metrics.harmonic_amplitudes`, :func:`~acsr.metrics.torque_harmonics`,
    :func:`~acsr.metrics.mean_electrical_power` and
    :func:`~acsr.metrics.fundamental_per_revolution`. None (the caller makes those calls)
    unless both records have the same phase samples and the signals are plain arrays.

    Returns ``(h, h0, tq, power, f_rev, f_rev_passive)``.
    """
    from acsr.results import harmonic_analysis, phase_fourier

    try:
        phase = result.signals["rotor_phase"]
        if not np.array_equal(phase, passive.signals["rotor_phase"]):
            return None
        y = M._signal(result, "F_net", channel)
        y0 = M._signal(passive, "F_net", channel)
        cmd = result.signals["command"]
    except (KeyError, AttributeError, IndexError):
        return None
    cmd = cmd if cmd.ndim == 1 else cmd[:, 0]
    cols = [y, cmd, y0]
    pw = result.signals.get("electrical_power")
    if pw is None and "electrical_power" in result.diagnostics:  # (the long way)
        return None
    if pw is not None:
        if pw.ndim != 1:
            return None
        cols.append(pw)
    m = phase.shape[0]
    if any(c.ndim != 1 or c.shape[0] != m for c in cols):
        return None
    hs, means = harmonic_analysis(np.stack(cols, axis=1), phase, n, last_revolutions)
    amp = hs.amplitude  # (n, columns)
    power = float(means[3]) if pw is not None else math.nan
    n_rev = int(math.floor((phase[-1] - phase[0]) / (2.0 * math.pi) + 1e-9))
    if n_rev < 1:
        f_rev = f_rev0 = np.zeros(0)
    else:
        edges = phase[0] + 2.0 * math.pi * np.arange(n_rev + 1)
        edges[-1] = min(edges[-1], phase[-1])
        c, _ = phase_fourier(np.stack([y, y0], axis=1), phase, edges, 1)
        f = np.abs(c[:, 0, :])
        f_rev, f_rev0 = f[:, 0].copy(), f[:, 1].copy()
    return amp[:, 0].copy(), amp[:, 2].copy(), amp[:, 1].copy(), power, f_rev, f_rev0

def _failure(exc: BaseException) -> tuple[str, float]:
    return f"{type(exc).__name__}: {exc}", float(getattr(exc, "time", math.nan))


def evaluate(plant: Any, controller: Any, scenario: Scenario | None = None,
             model_plant: Any = None, *, passive: Result | None = None,
             n_harmonics: int = 5, last_revolutions: float = 10, channel: int = 0,
             catch: bool = True, **simulate_options: Any) -> StudyResult:
    """Run ``controller`` on ``plant`` through ``scenario`` and measure it.

    Parameters
    ----------
    plant : Plant
        The true plant, simulated (closed loop and passive reference).
    controller : Controller | str | None
        A controller object (reset by the run), a name of :data:`CONTROLLERS`, or None
        (passive: the result is the reference itself, ``convergence_revolutions`` 0).
    scenario : Scenario | None
        The test; default ``Scenario()``.
    model_plant : Plant | None
        The nominal plant the controller is designed on (its ``controller_info_data()``
        goes into the ControllerInfo); None = ``plant``.
    passive : Result | None
        A passive run of ``plant`` on ``scenario`` to reuse (same sample rate); default:
        run it here.
    n_harmonics : int
        Orders 1..n in the metrics [-].
    last_revolutions : float
        Analysis window [rev].
    channel : int
        F_net channel analysed (multi-strut plants) [-].
    catch : bool
        Record a failure of the closed loop (:class:`acsr.SimulationError`,
        ``ArithmeticError``, ``numpy.linalg.LinAlgError``) as ``failed`` metrics instead
        of raising. Bad arguments (``ValueError``) always raise.
    **simulate_options
        ``sample_rate_hz``, ``harmonics``, ``torque_limit_nm``, ``rms_torque_limit_nm``,
        ``record``, ``diagnostics_every``, ``block_stepping`` for :func:`acsr.simulate`.

    Returns
    -------
    StudyResult
    """
    prep = _prepare(plant, controller, scenario, model_plant, passive, n_harmonics,
                    last_revolutions, channel, catch, simulate_options)
    if isinstance(prep, StudyResult):
        return prep
    from acsr.loop import simulate

    try:
        res = simulate(prep.loop_plant, prep.controller, prep.scenario, **simulate_options)
    except prep.catchable as exc:
        return prep.finish(exc)
    return prep.finish(res)


class _Prepared:
    """A closed-loop run of :func:`evaluate` up to its simulation, and its reduction."""

    def __init__(self, loop_plant: Any, controller: Any, scenario: Scenario,
                 passive: Result, desc: dict[str, Any], n_harmonics: int,
                 last_revolutions: float, channel: int, catchable: tuple) -> None:
        self.loop_plant, self.controller, self.scenario = loop_plant, controller, scenario
        self.passive, self.desc, self.catchable = passive, desc, catchable
        self.n_harmonics, self.last_revolutions, self.channel = (n_harmonics,
                                                                 last_revolutions, channel)
        self.simulate_kw: dict[str, Any] = {}

    def finish(self, res: Any) -> "StudyResult":
        """The StudyResult of the simulation's outcome ``res`` (a Result or the caught
        exception)."""
        passive, desc, n_harmonics = self.passive, self.desc, self.n_harmonics
        if isinstance(res, BaseException):
            msg, t = _failure(res)
            return StudyResult(failed_metrics(msg, n_harmonics, t),
                               getattr(res, "result", None), passive, np.zeros(0), desc)
        if getattr(res, "failed", False) or res.metadata.get("failed", False):
            msg = str(res.metadata.get("error", "the run was marked failed"))
            t = float(res.metadata.get("error_time_s", res.metadata.get("failure_time_s",
                                                                        math.nan)))
            return StudyResult(failed_metrics(msg, n_harmonics, t), res, passive,
                               np.zeros(0), desc)
        metrics, f_rev = _measure(res, passive, self.scenario, n_harmonics,
                                  self.last_revolutions, self.channel, None)
        diag = self.controller.diagnostics()
        metrics["fallback"] = bool(diag.get("fallback", False))
        reason = getattr(self.controller, "fallback_reason", None)
        metrics["fallback_reason"] = "" if reason is None else str(reason)
        return StudyResult(metrics, res, passive, f_rev, desc)


def _prepare(plant: Any, controller: Any, scenario: Scenario | None, model_plant: Any,
             passive: Result | None, n_harmonics: int, last_revolutions: float,
             channel: int, catch: bool, simulate_options: dict[str, Any]
             ) -> "_Prepared | StudyResult":
    """:func:`evaluate` before its closed loop: the checks, the controller, the passive
    reference; a StudyResult already for a passive controller."""
    from acsr.loop import SimulationError, describe, run_open_loop

    unknown = sorted(set(simulate_options) - set(_SIMULATE_OPTIONS))
    if unknown:
        raise ValueError(f"evaluate: unknown option(s) {unknown}; simulate options are "
                         f"{list(_SIMULATE_OPTIONS)}")
    scenario = Scenario() if scenario is None else scenario
    if not isinstance(scenario, Scenario):
        raise ValueError(f"evaluate: scenario must be an acsr.Scenario, got "
                         f"{type(scenario).__name__}")
    if isinstance(controller, str):
        controller = make_controller(controller)
    if passive is None:
        open_kw = {k: simulate_options[k] for k in ("sample_rate_hz", "record")
                   if k in simulate_options}
        passive = run_open_loop(plant, scenario, **open_kw)
    if "F_net" in passive.signals:  # (the channel analysed must exist: before the closed loop)
        width = 1 if passive["F_net"].ndim == 1 else passive["F_net"].shape[1]
        if isinstance(channel, bool) or not isinstance(channel, (int, np.integer)) \
                or not 0 <= channel < width:
            raise ValueError(f"evaluate: channel = {channel!r}; F_net has {width} channel(s) "
                             f"(0..{width - 1})")
    desc = describe(controller) if controller is not None else {}
    if controller is None:
        metrics = measure(passive, passive, scenario, n_harmonics, last_revolutions, channel,
                          convergence_revolutions=0.0)
        return StudyResult(metrics, passive, passive, _per_rev(passive, channel), desc)
    loop_plant = plant if model_plant is None else ModelPlant(plant, model_plant)
    catchable = (SimulationError, ArithmeticError, np.linalg.LinAlgError) if catch else ()
    return _Prepared(loop_plant, controller, scenario, passive, desc, n_harmonics,
                     last_revolutions, channel, catchable)


#: evaluate's reduction options and their defaults (from its signature)
_REDUCTION_DEFAULTS = {k: inspect.signature(evaluate).parameters[k].default
                       for k in ("n_harmonics", "last_revolutions", "channel", "catch")}

#: fewest runs whose blocks :func:`evaluate_many` advances in one lane-kernel call (a lane
#: block is 16 plants wide; fewer run on each plant's own scalar kernel; assumed from the
#: lane kernel's 3.1x one-core gain at a full block, docs/performance.md)
LANE_MIN_RUNS = 6


def evaluate_many(runs: list[dict[str, Any]], lanes: bool = True
                  ) -> list["StudyResult | BaseException"]:
    """Many :func:`evaluate` calls, their closed loops advanced side by side.

    ``runs``: the keyword arguments of one :func:`evaluate` call each (``plant``,
    ``controller``, ``scenario``, ``model_plant``, ``passive``, ``n_harmonics``, ...,
    simulate options). Every run executes :func:`evaluate`'s code (same checks, passive
    reference, controller steps and metrics); only the plant blocks of the block-stepped
    closed loops (``acsr.simulate``, HHC / QP) of runs that share a drive, sample rate and
    block end are advanced together, at least :data:`LANE_MIN_RUNS` of them, in one
    lane-kernel call (:class:`plants.LaneBlocks`, one core), which gives each run's
    ``advance_many`` bits (the lane kernel equals the scalar one); likewise FxLMS's
    compiled closed loops, sample by sample, controller updates between the lanes'
    intervals (:class:`acsr._fxlms_batch.FxLMSLanes`). Runs of different
    drives (scenario but for its seed) or simulate options run one group after the other
    (a plant's ``reset`` sets the operating point of the shaft-torque model it
    publishes). ``lanes=False``: each block (and FxLMS loop) on its own plant (the results are the
    same).

    Returns per run its :class:`StudyResult`, or the exception :func:`evaluate` would
    have raised for it (bad arguments: ``ValueError``; any error with ``catch=False``).
    """
    from acsr.loop import simulate_many

    out: list[Any] = [None] * len(runs)
    preps: dict[int, _Prepared] = {}
    for i, kw in enumerate(runs):
        kw = dict(kw)
        try:
            plant = kw.pop("plant")
            controller = kw.pop("controller")
            opts = {k: kw.pop(k) for k in ("scenario", "model_plant", "passive")
                    if k in kw}
            red = {k: kw.pop(k) for k in ("n_harmonics", "last_revolutions", "channel",
                                          "catch") if k in kw}
            red = {**_REDUCTION_DEFAULTS, **red}
            prep = _prepare(plant, controller, opts.get("scenario"),
                            opts.get("model_plant"), opts.get("passive"),
                            red["n_harmonics"], red["last_revolutions"], red["channel"],
                            red["catch"], kw)
        except Exception as exc:  # noqa: BLE001 - what evaluate raises for this run
            out[i] = exc
            continue
        if isinstance(prep, StudyResult):
            out[i] = prep
        else:
            prep.simulate_kw = kw
            preps[i] = prep
    # one drive at a time: a plant's reset(scenario) sets the operating point of the
    # shaft-torque model it publishes, so runs sharing a plant object must not interleave
    # across scenarios (within one drive every reset sets the same point)
    waves: dict[str, list[int]] = {}
    for i, prep in preps.items():
        key = repr(({**prep.scenario.to_dict(), "seed": None},
                    sorted(prep.simulate_kw.items(), key=lambda kv: kv[0])))
        waves.setdefault(key, []).append(i)
    sims: dict[int, Any] = {}
    for idx in waves.values():
        sims.update(zip(idx, simulate_many(
            [{"plant": preps[i].loop_plant, "controller": preps[i].controller,
              "scenario": preps[i].scenario, **preps[i].simulate_kw} for i in idx],
            _LaneBatcher() if lanes else None)))
    for i, res in sims.items():
        prep = preps[i]
        if isinstance(res, BaseException) and not isinstance(res, prep.catchable):
            out[i] = res
            continue
        try:
            out[i] = prep.finish(res)
        except Exception as exc:  # noqa: BLE001 - as evaluate would raise it
            out[i] = exc
    return out


class _LaneBatcher:
    """``advance_blocks`` of :func:`acsr.loop.simulate_many` on :class:`plants.LaneBlocks`:
    requests grouped by drive (content of the run's time base and drive arrays), block end
    and lane compatibility; groups of fewer than :data:`LANE_MIN_RUNS` run on their own
    plants (``request.run()``)."""

    def __init__(self) -> None:
        self._drive: dict[int, tuple[Any, str]] = {}  # id(phase0) -> (phase0, drive key)
        self._lanes: dict[str, Any] = {}  # drive key -> LaneBlocks
        self._why: dict[tuple[str, tuple[int, ...]], str] = {}
        self._cbuf = np.empty(0)
        self.failure = ""  # why a lane call failed ('' if none did)
        self.fxlms: Any = None  # FxLMS's compiled-loop calls (acsr._fxlms_batch.FxLMSLanes)

    def _key(self, r: Any) -> str:
        hit = self._drive.get(id(r.phase0))
        if hit is not None and hit[0] is r.phase0:
            return hit[1]
        import hashlib

        h = hashlib.sha256(np.array([r.t0, r.dt, float(r.phase0.shape[0])]).tobytes())
        for a in (r.phase0, r.omega, r.orders, r.amplitudes, r.phases):
            h.update(np.ascontiguousarray(a, dtype=float).tobytes())
        key = h.hexdigest()
        self._drive[id(r.phase0)] = (r.phase0, key)
        return key

    def __call__(self, reqs: list[Any]) -> list[Any]:
        from acsr.loop import FusedRequest
        from plants import LaneBlocks

        replies: list[Any] = [None] * len(reqs)
        # FxLMS's compiled-loop calls: side by side on the lane kernel where they can be
        fx = [j for j, r in enumerate(reqs) if isinstance(r, FusedRequest)]
        if fx:
            if self.fxlms is None:
                from acsr._fxlms_batch import FxLMSLanes

                self.fxlms = FxLMSLanes()
            for j, rep in zip(fx, self.fxlms([reqs[j] for j in fx])):
                replies[j] = rep
        groups: dict[tuple[str, int], list[int]] = {}
        for j, r in enumerate(reqs):
            if not isinstance(r, FusedRequest):
                groups.setdefault((self._key(r), r.stop), []).append(j)
        for (key, stop), js in groups.items():
            if len(js) < LANE_MIN_RUNS or any(reqs[j].commands.ndim != 2
                                              or reqs[j].commands.shape[1] != 1
                                              for j in js):
                for j in js:
                    replies[j] = reqs[j].run()
                continue
            r0 = reqs[js[0]]
            lb = self._lanes.get(key)
            if lb is None:
                lb = self._lanes[key] = LaneBlocks(r0.t0, r0.dt, r0.phase0, r0.omega,
                                                   r0.orders, r0.amplitudes, r0.phases)
            plants = [reqs[j].plant for j in js]
            wkey = (key, tuple(id(p) for p in plants))
            if wkey not in self._why:
                self._why[wkey] = lb.why_not(plants)
            if self._why[wkey]:
                for j in js:
                    replies[j] = reqs[j].run()
                continue
            size = len(js) * stop
            if self._cbuf.size < size:
                self._cbuf = np.empty(max(size, 2 * self._cbuf.size))
            cmds = self._cbuf[:size].reshape(len(js), stop)  # C order, no allocation
            for row, j in enumerate(js):
                r = reqs[j]
                cmds[row, r.first:stop] = r.commands[:, 0]
            try:
                states, outputs, status = lb.advance(
                    plants, np.stack([reqs[j].state for j in js]),
                    np.array([reqs[j].first for j in js]), stop, cmds)
            except Exception as exc:  # noqa: BLE001 - the lane path is only a speed-up
                # (e.g. a lane-kernel build whose internals changed): each run advances
                # its own plant, the same results; the reason is kept for inspection
                self.failure = f"{type(exc).__name__}: {exc}"
                self._why[wkey] = self.failure
                for j in js:
                    replies[j] = reqs[j].run()
                continue
            for row, j in enumerate(js):
                if status[row, 0] == 0:
                    # (a copy: the next group's call reuses the outputs buffer)
                    replies[j] = (states[row], outputs[row, reqs[j].first:stop].copy())
        return replies


def _per_rev(result: Result, channel: int) -> np.ndarray:
    return M.fundamental_per_revolution(result, "F_net", channel)


def legacy_layout(metrics: Mapping[str, Any]) -> dict[str, Any]:
    """The nested layout of ``compare_controllers`` summaries from flat metrics:
    ``harmonic_attenuation_db`` {"2": ..}, ``harmonics_n`` and ``torque_per_harmonic_nm``
    lists (orders 1..n)."""
    n = sum(1 for k in metrics if k.startswith("harmonic_n_h"))
    return {"harmonic_attenuation_db": {str(k): metrics[f"attenuation_db_h{k}"]
                                        for k in range(2, n + 1)},
            "harmonics_n": [metrics[f"harmonic_n_h{k}"] for k in range(1, n + 1)],
            "torque_per_harmonic_nm": [metrics[f"torque_nm_h{k}"] for k in range(1, n + 1)]}
