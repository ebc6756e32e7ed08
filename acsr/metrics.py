"""Figures of merit of a :class:`~acsr.results.Result` (Chapter 6 quantities).

All functions analyse whole revolutions at the end of the record (``last_revolutions``)
unless they take an array.

fundamental, harmonic_amplitudes     per-harmonic amplitude of a signal [signal unit]
rms                                  RMS of the dynamic part (mean removed) [signal unit]
rms_equivalent_amplitude             sqrt(2) x RMS: equals the amplitude of a pure sinusoid
baseline_strut_harmonics, baseline_strut_rms
                                     the baseline strut of eq 6.1 for the same input [N]
attenuation_db                       20 log10(reference / value) [dB]
fundamental_vs_baseline_db, rms_ratio_vs_baseline
                                     a Result against eq 6.1 for its own scenario
torque_peak, torque_rms, torque_harmonics
                                     of the command (or any torque signal) [N m]
torque_reversals                     sign changes with a hysteresis band [-]
mean_electrical_power                [W]
fundamental_per_revolution, convergence_revolutions
                                     fundamental of each single revolution; first revolution
                                     after which it stays within 1 dB of its final value
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from acsr.params import check_value
from acsr.results import Result, harmonic_analysis
from acsr.scenarios import Scenario

__all__ = [
    "BASELINE_STRUT_DAMPING",
    "PROOF_OF_CONCEPT_STRUT_STIFFNESS",
    "fundamental",
    "harmonic_amplitudes",
    "rms",
    "plant_baseline",
    "scaled_baseline_damping",
    "rms_equivalent_amplitude",
    "baseline_strut_harmonics",
    "baseline_strut_rms",
    "attenuation_db",
    "fundamental_vs_baseline_db",
    "rms_ratio_vs_baseline",
    "torque_peak",
    "torque_rms",
    "torque_harmonics",
    "torque_reversals",
    "mean_electrical_power",
    "fundamental_per_revolution",
    "convergence_revolutions",
]

#: c_St of eq 6.1, "the damping taken as 40 kNs/m" (Section 6.1.1) [N s/m].
BASELINE_STRUT_DAMPING = 40e3
#: Strut (flex plate) stiffness of the proof-of-concept rig, Table 5.2 / 6.1 [N/m].
PROOF_OF_CONCEPT_STRUT_STIFFNESS = 14.6e6


def scaled_baseline_damping(strut_stiffness: float) -> float:
    """c_St of eq 6.1's baseline strut for a strut of stiffness ``strut_stiffness`` [N/m]
    [N s/m]: Section 6.1.1's 40 kN s/m at the rig's 14.6 kN/mm scaled with the stiffness
    (the same c / k: the same loss factor at a given frequency). The thesis gives c_St for
    the rig only; every plant of another size publishes this (``ResonantEHA``,
    ``LinearPlant``, ``TwoMassStrut``)."""
    k = check_value("strut_stiffness", strut_stiffness, "N/m")
    return BASELINE_STRUT_DAMPING * k / PROOF_OF_CONCEPT_STRUT_STIFFNESS


def _signal(result: Result, signal: str, channel: int) -> np.ndarray:
    y = result[signal]
    return y if y.ndim == 1 else y[:, channel]


def harmonic_amplitudes(result: Result, signal: str = "F_net", n: int = 5,
                        last_revolutions: float = 10, channel: int = 0) -> np.ndarray:
    """Amplitudes of orders 1..n of ``signal`` [signal unit], shape (n,)."""
    y = _signal(result, signal, channel)
    h, _ = harmonic_analysis(y, result._phase(), n, last_revolutions)
    return h.amplitude


def fundamental(result: Result, signal: str = "F_net", last_revolutions: float = 10,
                channel: int = 0) -> float:
    """Amplitude of the blade-passing fundamental of ``signal`` [signal unit]."""
    return float(harmonic_amplitudes(result, signal, 1, last_revolutions, channel)[0])


def rms(result: Result, signal: str = "F_net", last_revolutions: float = 10,
        channel: int = 0, remove_mean: bool = True) -> float:
    """RMS of ``signal`` over the last whole revolutions [signal unit].

    With ``remove_mean`` (default) the mean over the window is removed first: the static
    force of the offset torque is not vibration. The RMS is phase-weighted like the
    harmonic analysis, so it is exact over whole revolutions.
    """
    y = _signal(result, signal, channel)
    phase = result._phase()
    from acsr.results import _window

    i0 = _window(phase, last_revolutions)
    w = np.diff(phase)[i0 - 1:]
    w = w / w.sum()
    yw = y[i0:]
    mean = float(np.dot(w, yw)) if remove_mean else 0.0
    return float(math.sqrt(np.dot(w, (yw - mean) ** 2)))


def rms_equivalent_amplitude(result: Result, signal: str = "F_net",
                             last_revolutions: float = 10, channel: int = 0) -> float:
    """``sqrt(2) * rms``: the amplitude a pure sinusoid of the same RMS would have
    [signal unit]; comparable with :func:`fundamental` and with eq 6.1's amplitudes."""
    return math.sqrt(2.0) * rms(result, signal, last_revolutions, channel)


def baseline_strut_harmonics(scenario: Scenario, n: int = 5,
                             strut_stiffness: float = PROOF_OF_CONCEPT_STRUT_STIFFNESS,
                             strut_damping: float = BASELINE_STRUT_DAMPING,
                             speed_ratio: float = 1.0) -> np.ndarray:
    """Force amplitude of the baseline strut for the scenario's input, orders 1..n [N].

    eq 6.1: ``|F_h| = sqrt(k^2 + (c_St h w)^2) |X_h|`` for each input order h present in
    the scenario (0 for absent orders), at ``w = 2 pi frequency_hz * speed_ratio``.

    Parameters
    ----------
    scenario : Scenario
        Input displacement content.
    n : int
        Highest order [-].
    strut_stiffness : float
        k [N/m]; default the proof-of-concept 14.6 kN/mm.
    strut_damping : float
        c_St [N s/m]; default 40 kN s/m (Section 6.1.1).
    speed_ratio : float
        Rotor speed as a fraction of nominal [-].
    """
    k = check_value("strut_stiffness", strut_stiffness, "N/m")
    c = check_value("strut_damping", strut_damping, "N s/m", "nonnegative")
    w = 2.0 * math.pi * scenario.frequency_hz * check_value("speed_ratio", speed_ratio, "-")
    out = np.zeros(int(n))
    for order, amp in zip(scenario.orders, scenario.amplitudes):
        h = int(order)
        if h <= n:
            out[h - 1] = math.sqrt(k**2 + (c * h * w) ** 2) * amp  # eq 6.1
    return out


def baseline_strut_rms(scenario: Scenario, n: int = 5, **kwargs: Any) -> float:
    """RMS force of the baseline strut (eq 6.1) for the scenario's input [N]
    (``sqrt(sum F_h^2 / 2)``)."""
    f = baseline_strut_harmonics(scenario, n, **kwargs)
    return float(math.sqrt(np.sum(f**2) / 2.0))


def _scenario_of(result: Result) -> Scenario:
    try:
        return Scenario.from_dict(result.metadata["scenario"])
    except KeyError:
        raise ValueError("the Result has no scenario in its metadata (simulate() stores "
                         "one)") from None


def plant_baseline(result: Result, baseline: dict[str, Any] | None = None) -> dict[str, Any]:
    """The baseline strut of the result's plant: ``metadata["limits"]`` as
    :func:`acsr.simulate` records it from the plant (``baseline_stiffness_n_per_m``,
    ``baseline_damping_n_s_per_m``); explicit ``strut_stiffness`` / ``strut_damping``
    win; a result without them (older files, hand-made results) gets the Table 5.2 rig.
    Returns the keyword arguments of :func:`baseline_strut_harmonics` (``strut_stiffness``
    [N/m], ``strut_damping`` [N s/m]) that differ from its defaults."""
    lim = result.metadata.get("limits", {}) if isinstance(result.metadata, dict) else {}
    out = dict(baseline or {})
    if "baseline_stiffness_n_per_m" in lim:
        out.setdefault("strut_stiffness", lim["baseline_stiffness_n_per_m"])
    if "baseline_damping_n_s_per_m" in lim:
        out.setdefault("strut_damping", lim["baseline_damping_n_s_per_m"])
    return out


def fundamental_vs_baseline_db(result: Result, signal: str = "F_net",
                               last_revolutions: float = 10, **baseline: Any) -> float:
    """Attenuation of the fundamental of ``signal`` against the eq 6.1 baseline strut for
    the result's own scenario [dB] (positive = below the baseline). The strut is the
    result's plant's (see :func:`plant_baseline`); ``baseline`` overrides it
    (``strut_stiffness`` [N/m], ``strut_damping`` [N s/m])."""
    ref = baseline_strut_harmonics(_scenario_of(result), 1,
                                   **plant_baseline(result, baseline))[0]
    return attenuation_db(fundamental(result, signal, last_revolutions), ref)


def rms_ratio_vs_baseline(result: Result, signal: str = "F_net", last_revolutions: float = 10,
                          n: int = 5, **baseline: Any) -> float:
    """RMS of ``signal`` (mean removed) over the RMS of the eq 6.1 baseline strut for the
    result's own scenario, orders 1..n [-] (Section 6.3's "factor of four" is 0.25). The
    strut is the result's plant's (stiffness and damping its ``controller_info_data()``
    publishes, recorded by :func:`acsr.simulate`); ``baseline`` overrides it."""
    return rms(result, signal, last_revolutions) / baseline_strut_rms(
        _scenario_of(result), n, **plant_baseline(result, baseline))


def attenuation_db(value: float, reference: float) -> float:
    """Attenuation of ``value`` relative to ``reference`` [dB]: ``20 log10(ref / value)``
    (positive = reduced)."""
    value = check_value("value", value, "-", "positive")
    reference = check_value("reference", reference, "-", "positive")
    return 20.0 * math.log10(reference / value)


def torque_peak(result: Result, signal: str = "command", last_revolutions: float | None = None,
                channel: int = 0) -> float:
    """Peak |torque| [N m]; over the whole record unless ``last_revolutions`` is given."""
    y = _signal(result, signal, channel)
    if last_revolutions is not None:
        from acsr.results import _window

        y = y[_window(result._phase(), last_revolutions):]
    return float(np.max(np.abs(y)))


def torque_rms(result: Result, signal: str = "command", last_revolutions: float = 10,
               channel: int = 0) -> float:
    """RMS torque including the mean (the thermal load) [N m]."""
    return rms(result, signal, last_revolutions, channel, remove_mean=False)


def torque_harmonics(result: Result, signal: str = "command", n: int = 5,
                     last_revolutions: float = 10, channel: int = 0) -> np.ndarray:
    """Dynamic torque amplitude of orders 1..n [N m]."""
    return harmonic_amplitudes(result, signal, n, last_revolutions, channel)


def torque_reversals(y: np.ndarray, hysteresis: float = 0.02) -> int:
    """Number of sign changes of ``y`` ignoring excursions inside ``+/- hysteresis``.

    A reversal is counted when ``y`` goes from above ``+hysteresis`` to below
    ``-hysteresis`` or back (a Schmitt trigger); use it on the shaft torque to count the
    entries into the gear-pump free play.

    Parameters
    ----------
    y : np.ndarray
        Signal, shape (n,) [any unit].
    hysteresis : float
        Half-width of the dead band [unit of y].
    """
    y = np.asarray(y, dtype=float).reshape(-1)
    h = check_value("hysteresis", hysteresis, "-", "nonnegative")
    state = np.zeros(y.shape, dtype=np.int8)
    state[y > h] = 1
    state[y < -h] = -1
    s = state[state != 0]  # inside the band the previous state persists
    if s.size < 2:
        return 0
    return int(np.count_nonzero(s[1:] != s[:-1]))


def mean_electrical_power(result: Result, signal: str = "electrical_power",
                          last_revolutions: float = 10) -> float:
    """Mean electrical power over the last whole revolutions [W]."""
    return float(result.mean(signal, last_revolutions))


def fundamental_per_revolution(result: Result, signal: str = "F_net",
                               channel: int = 0) -> np.ndarray:
    """Fundamental amplitude of each complete single revolution [signal unit], shape (R,).

    Revolution r covers phases ``[2 pi r, 2 pi (r + 1))`` from the first recorded phase.
    """
    from acsr.results import phase_fourier

    y = _signal(result, signal, channel)
    phase = result._phase()
    n_rev = int(math.floor((phase[-1] - phase[0]) / (2.0 * math.pi) + 1e-9))
    if n_rev < 1:
        return np.zeros(0)
    edges = phase[0] + 2.0 * math.pi * np.arange(n_rev + 1)
    edges[-1] = min(edges[-1], phase[-1])
    c, _ = phase_fourier(y, phase, edges, 1)
    return np.abs(c[:, 0])


def convergence_revolutions(result: Result, signal: str = "F_net", tolerance_db: float = 1.0,
                            final_revolutions: int = 5, channel: int = 0) -> float:
    """Revolutions until the fundamental of ``signal`` stays within ``tolerance_db`` of its
    final value [revolutions].

    The final value is the mean of the per-revolution fundamental over the last
    ``final_revolutions``. Returns the number of the first revolution after which every
    later revolution is within the band (0 = converged from the start); ``inf`` if the
    record never settles (the last revolution is outside the band).
    """
    return _settling(fundamental_per_revolution(result, signal, channel), tolerance_db,
                     final_revolutions)


def _settling(f: np.ndarray, tolerance_db: float, final_revolutions: int) -> float:
    """:func:`convergence_revolutions` of the per-revolution fundamental ``f``."""
    if f.size < final_revolutions + 1:
        raise ValueError(f"record has {f.size} revolutions; need more than "
                         f"final_revolutions = {final_revolutions}")
    final = float(np.mean(f[-final_revolutions:]))
    tiny = max(final, 1e-300)
    db = 20.0 * np.log10(np.maximum(f, 1e-300) / tiny)
    outside = np.flatnonzero(np.abs(db) > tolerance_db)
    if outside.size == 0:
        return 0.0
    last = int(outside[-1])
    if last == f.size - 1:
        return math.inf
    return float(last + 1)
