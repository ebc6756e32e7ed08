"""Studies that settle the thesis's open questions by simulation, and the default plant.

Each returns its answer from a run (nothing here is a frozen result); the choices they
settle are stated, without figures, where the preset is defined
(:meth:`acsr.params.EHAParams.table_5_2`), and the experiments record the figures in
their summaries (docs/thesis_deviations.md).

passive_fundamental            passive F_net fundamental phasor and RMS at one frequency
piston_leakage_study           Table 4.2's 1e-13 vs Table 5.2's 1.0e-11 piston leakage
free_play_study                eq 5.5's theta_Fp vs Figure 5.15's 40 deg gross rotation
shaft_torque_model             linearised pump-shaft torque model ``tau = A z + B T``
identify_shaft_torque_model    the same identified from two open-loop runs
ShaftModelPlant                a plant publishing one of those two models to controllers
default_plant                  the proof-of-concept plant the controller experiments use
"""

from __future__ import annotations

import functools
import math
from dataclasses import replace
from typing import Any, Callable

import numpy as np

from acsr.params import EHAParams, check_value
from acsr.scenarios import Scenario
from plants import _eha_kernel as K
from plants._eha_layout import OUTPUT_NAMES
from plants.eha import ResonantEHA

__all__ = [
    "passive_fundamental",
    "piston_leakage_study",
    "free_play_study",
    "shaft_torque_model",
    "identify_shaft_torque_model",
    "ShaftModelPlant",
    "default_plant",
]


def passive_fundamental(plant: ResonantEHA, frequency_hz: float, amplitude_m: float = 0.18e-3,
                        offset_torque_nm: float = -1.0, duration_s: float = 1.5,
                        revolutions: int = 10, samples_per_cycle: int = 100
                        ) -> tuple[complex, float]:
    """Passive run at one frequency: fundamental phasor and AC RMS of F_net.

    A pure sinusoid ``x = amplitude_m sin(w t)`` with the constant torque
    ``offset_torque_nm``, integrated with ``advance_many`` at ``samples_per_cycle``
    output samples per cycle; the last ``revolutions`` whole cycles are analysed.

    Parameters
    ----------
    plant : ResonantEHA
        The plant.
    frequency_hz : float
        Input frequency [Hz].
    amplitude_m : float
        Displacement amplitude [m].
    offset_torque_nm : float
        Constant torque command [N m].
    duration_s : float
        Simulated time [s] (at least ``revolutions`` cycles).
    revolutions : int
        Whole cycles analysed at the end [-].
    samples_per_cycle : int
        Output samples per cycle [-].

    Returns
    -------
    (phasor, rms) : tuple
        Complex fundamental amplitude of F_net (sine convention, ``|phasor|`` [N]) and
        the RMS of F_net about its mean over the window [N].
    """
    f = check_value("frequency_hz", frequency_hz, "Hz")
    amp = check_value("amplitude_m", amplitude_m, "m", "nonnegative")
    dur = check_value("duration_s", duration_s, "s")
    n_cyc = int(round(dur * f))
    if n_cyc < revolutions:
        raise ValueError(f"duration_s = {dur} s holds {n_cyc} cycles < revolutions = {revolutions}")
    m = int(samples_per_cycle)
    dt = 1.0 / (f * m)
    n = n_cyc * m
    om = 2.0 * math.pi * f
    t = np.arange(n) * dt
    y = plant.equilibrium(offset_torque_nm, 0.0, amp * om)
    y[K.S_XD] = amp * om
    _, out = plant.advance_many(y, 0.0, dt, np.full(n, float(offset_torque_nm)), om * t,
                                np.full(n, om), np.array([1.0]), np.array([amp]),
                                np.array([0.0]))
    w = out[-revolutions * m:, 0]
    te = t[-revolutions * m:] + dt
    z = 2.0 / w.size * np.sum(w * np.exp(-1j * om * te))
    return complex(1j * z), float(np.std(w))


def _parabolic_minimum(freqs: np.ndarray, values: np.ndarray) -> float:
    i = int(np.argmin(values))
    if 0 < i < len(freqs) - 1:
        f0, f1, f2 = freqs[i - 1:i + 2]
        v0, v1, v2 = values[i - 1:i + 2]
        den = (f0 - f1) * (f0 - f2) * (f1 - f2)
        a = (f2 * (v1 - v0) + f1 * (v0 - v2) + f0 * (v2 - v1)) / den
        b = (f2 * f2 * (v0 - v1) + f1 * f1 * (v2 - v0) + f0 * f0 * (v1 - v2)) / den
        if a > 0:
            return float(-b / (2 * a))
    return float(freqs[i])


def piston_leakage_study(frequencies_hz: np.ndarray | None = None,
                         values: tuple[float, float] = (1.0e-13, 1.0e-11),
                         params: EHAParams | None = None, duration_s: float = 1.5,
                         lossless: bool = True) -> dict[str, Any]:
    """Settle Table 4.2's piston leakage (1e-13) against Table 5.2's (1.0e-11) by simulation.

    Runs the passive proof-of-concept plant (0.18 mm, -1 N m) over ``frequencies_hz``
    for each leakage value and locates the minimum of the F_net fundamental per metre
    (parabolic interpolation on the grid). The thesis measured the minimum at 20 Hz
    (Section 6.1.1, 6.1.3). The value chosen is the one whose interior minimum lies
    nearest 20 Hz (a value without an interior minimum -- no absorber -- is never chosen);
    the first of ``values`` wins a tie or when neither has a minimum.

    Parameters
    ----------
    frequencies_hz : np.ndarray | None
        Grid [Hz]; default 10-30 Hz in 1 Hz steps.
    values : tuple of float
        The two candidate piston leakage coefficients [m^3/(s Pa)], Table 4.2's first.
    params : EHAParams | None
        Base parameters (default Table 5.2).
    duration_s : float
        Simulated time per point [s].
    lossless : bool
        Also locate the minimum of the same plant with free play, Coulomb friction and
        leakage off (key ``minimum_hz_lossless``; the linear SingleDOF's eq 4.13 limit).

    Returns
    -------
    dict
        ``chosen_m3_per_s_pa``, ``rejected_m3_per_s_pa``, ``minimum_hz_chosen``,
        ``minimum_hz_rejected`` (None: no interior minimum), ``minimum_hz_lossless``
        (None unless ``lossless``), ``thesis_minimum_hz``, ``frequencies_hz``,
        ``fundamental_n_per_m_chosen``, ``fundamental_n_per_m_rejected``, ``reason``.
    """
    freqs = np.arange(10.0, 30.5, 1.0) if frequencies_hz is None else \
        np.asarray(frequencies_hz, dtype=float)
    base = EHAParams.table_5_2() if params is None else params
    thesis_hz = 20.0

    def sweep(plant: ResonantEHA) -> tuple[np.ndarray, float | None]:
        mags = np.array([abs(passive_fundamental(plant, f, duration_s=duration_s)[0]) / 0.18e-3
                         for f in freqs])
        i = int(np.argmin(mags))
        interior = 0 < i < len(freqs) - 1
        return mags, (_parabolic_minimum(freqs, mags) if interior else None)

    runs = []
    for kl in values:
        pr = replace(base, cylinder=replace(base.cylinder, piston_leakage=float(kl)))
        runs.append((float(kl), *sweep(ResonantEHA(pr))))
    miss = [abs(m - thesis_hz) if m is not None else math.inf for _, _, m in runs]
    order = (0, 1) if miss[0] <= miss[1] else (1, 0)
    result: dict[str, Any] = {"frequencies_hz": freqs.tolist(), "thesis_minimum_hz": thesis_hz}
    for label, k in zip(("chosen", "rejected"), order):
        kl, mags, f_min = runs[k]
        result[f"{label}_m3_per_s_pa"] = kl
        result[f"fundamental_n_per_m_{label}"] = mags.tolist()
        result[f"minimum_hz_{label}"] = f_min
    result["minimum_hz_lossless"] = None
    if lossless:
        ideal = ResonantEHA(base, free_play=False, coulomb_friction=False, leakage=False)
        result["minimum_hz_lossless"] = sweep(ideal)[1]
    chosen, rejected = result["minimum_hz_chosen"], result["minimum_hz_rejected"]
    result["reason"] = (
        f"with {result['chosen_m3_per_s_pa']:.1e} m^3/(s Pa) the passive fundamental has its "
        + (f"minimum at {chosen:.2f} Hz" if chosen is not None else "no interior minimum")
        + f" (thesis: {thesis_hz:g} Hz); with {result['rejected_m3_per_s_pa']:.1e} "
        + ("it has no interior minimum in the band (the piston leakage short-circuits the "
           "chambers, the absorber disappears)" if rejected is None
           else f"the minimum is at {rejected:.2f} Hz")
        + ("" if result["minimum_hz_lossless"] is None else
           f"; without free play, friction and leakage the minimum is at "
           f"{result['minimum_hz_lossless']:.2f} Hz"))
    return result


def free_play_study(half_widths_deg: tuple[float, ...] = (20.0, 40.0),
                    torque_nm: float = 1.0, blocked_volume: float = 1e-6,
                    params: EHAParams | None = None) -> dict[str, Any]:
    """Simulate the blocked-port torque-reversal test of Figure 5.15.

    The piston is held (no drive), each line is reduced to ``blocked_volume`` (ports
    blocked at the pump) and the torque steps from ``+torque_nm`` to ``-torque_nm``.
    The gross rotation at the reversal is the jump between straight-line fits of the
    rotor angle (leakage drift) before and after it, at the reversal instant.

    Parameters
    ----------
    half_widths_deg : tuple of float
        theta_Fp values of eq 5.5 to try [deg].
    torque_nm : float
        Square-wave amplitude [N m] (Figure 5.15: 0.25-1.5 N m).
    blocked_volume : float
        Fluid volume on each side with the ports blocked [m^3].
    params : EHAParams | None
        Base parameters (default Table 5.2).

    Returns
    -------
    dict
        ``gross_rotation_deg`` per half-width, ``thesis_gross_rotation_deg`` (40),
        ``chosen_half_width_deg`` (the one closest to 40 deg), ``reason``.
    """
    base = EHAParams.table_5_2() if params is None else params
    rot: dict[str, float] = {}
    fs = 10000.0
    dt = 1.0 / fs
    n1 = int(0.3 * fs)
    for hw in half_widths_deg:
        pr = replace(base, pump=replace(base.pump, free_play_angle=math.radians(hw)),
                     hydraulics=replace(base.hydraulics, chamber_volume=blocked_volume))
        plant = ResonantEHA(pr)
        y = plant.equilibrium(torque_nm)
        cmds = np.r_[np.full(n1, torque_nm), np.full(n1, -torque_nm)]
        zeros = np.zeros(2 * n1)
        _, out = plant.advance_many(y, 0.0, dt, cmds, zeros, zeros, np.array([1.0]),
                                    np.array([0.0]), np.array([0.0]))
        th = out[:, OUTPUT_NAMES.index("theta_m")]
        t = (np.arange(2 * n1) + 1) * dt
        tr = n1 * dt
        pre = slice(n1 // 3, n1)
        post = slice(n1 + n1 // 2, 2 * n1)
        a1 = np.polyfit(t[pre], th[pre], 1)
        a2 = np.polyfit(t[post], th[post], 1)
        rot[f"{hw:g}"] = float(abs(np.degrees(np.polyval(a2, tr) - np.polyval(a1, tr))))
    best = min(rot, key=lambda k: abs(rot[k] - 40.0))
    return {
        "half_widths_deg": [float(h) for h in half_widths_deg],
        "gross_rotation_deg": rot,
        "thesis_gross_rotation_deg": 40.0,
        "chosen_half_width_deg": float(best),
        "reason": (f"blocked-port reversal of +-{torque_nm} N m: gross rotation "
                   + ", ".join(f"{v:.1f} deg for theta_Fp = {k} deg" for k, v in rot.items())
                   + "; Figure 5.15 shows 40 deg, so Table 5.2's 40 deg is the total dead "
                   f"band and theta_Fp = {best} deg"),
    }


def shaft_torque_model(plant: Any, offset_torque_nm: float = -1.0,
                       amplitude_m: float | None = None, frequency_hz: float | None = None
                       ) -> Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]:
    """``f [Hz] -> (A, B)`` with pump-shaft torque phasor ``tau = A z + B T`` (``z`` the
    F_net phasor [N], ``T`` the torque phasor [N m]) from the plant's linearisation; with
    ``amplitude_m`` [m] and ``frequency_hz`` [Hz] the Coulomb frictions are linearised by
    their describing functions for that gearbox motion
    (:meth:`plants.ResonantEHA.shaft_torque_model_for`)."""
    return plant.shaft_torque_model_for(offset_torque_nm, amplitude_m, frequency_hz)


def _phasors(res: Any, signal: str, n: int = 5) -> np.ndarray:
    """Phasors ``c_k`` (signal ``Re{c_k e^{i k phi}}``, the controllers' convention) of
    orders 1..n over the last 5 revolutions."""
    return np.asarray(res.harmonics(signal, n, last_revolutions=5).cosine_phasor).ravel()


def identify_shaft_torque_model(plant: Any, frequency_hz: float = 20.0, mean_nm: float = -2.0,
                                probe_nm: float = 0.3, seed: int = 0, n: int = 5
                                ) -> Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]:
    """``(A, B)`` of ``tau = A z + B T`` identified from two open-loop runs of the plant
    (what a rig with a shaft-torque transducer would do once): the disturbance alone and
    the disturbance plus a probe of ``probe_nm`` [N m] at each order (seeded random
    phases), both about a mean torque ``mean_nm`` [N m] that keeps the shaft loaded;
    ``A = tau_a / z_a``, ``B = (tau_b - A z_b) / T_b`` per order. The callable returns
    the values of orders 1..m for any frequency vector of length m (identified at
    ``frequency_hz``; used as is when the rotor speed changes).

    Why not the linearisation (:func:`shaft_torque_model`): linearised at rest, the piston
    seal's Coulomb friction (eq 4.28) acts as its zero-velocity slope, a huge viscous
    damper, so the linear passive force F/X and the predicted shaft torque miss the
    simulated ones by integer factors; with the frictions by their describing functions
    (``amplitude_m``, ``frequency_hz`` of :func:`shaft_torque_model`) they agree
    (``experiments.compare_controllers`` summary ``shaft_model_check``).
    """
    from acsr.loop import run_open_loop

    rng = np.random.default_rng(seed)
    p = probe_nm * np.exp(1j * rng.uniform(0.0, 2 * math.pi, n))
    orders = np.arange(1, n + 1)
    out = []
    for probe in (np.zeros(n), p):
        sc = Scenario(frequency_hz=frequency_hz, duration_s=1.0, offset_torque_nm=mean_nm,
                      seed=seed)
        k = sc.n_samples(2000.0)
        t = np.arange(k) / 2000.0
        phi = sc.phase(t)
        mid = 0.5 * (phi + sc.phase(t + 1 / 2000.0))  # mid-sample phase of the held value
        cmd = mean_nm + (probe[:, None] * np.exp(1j * orders[:, None] * mid[None, :])
                         ).real.sum(axis=0)
        res = run_open_loop(plant, sc, cmd)
        out.append((_phasors(res, "F_net", n), _phasors(res, "shaft_torque", n),
                    _phasors(res, "command", n)))
    (za, ta, _), (zb, tb, Tb) = out
    A = ta / za
    B = (tb - A * zb) / Tb

    def model(frequency_hz: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        m = len(np.atleast_1d(frequency_hz))
        return A[:m].copy(), B[:m].copy()

    model.identified = {"A": A, "B": B, "frequency_hz": frequency_hz, "mean_nm": mean_nm,
                        "probe_nm": probe_nm}
    return model


class ShaftModelPlant:
    """A plant whose ``controller_info_data`` also publishes ``shaft_torque_model``
    (everything else is the wrapped plant's): ``"identified"`` by
    :func:`identify_shaft_torque_model` at ``frequency_hz`` or ``"linearised"``
    (:func:`shaft_torque_model`)."""

    def __init__(self, plant: Any, offset_torque_nm: float = -1.0, kind: str = "linearised",
                 frequency_hz: float = 20.0) -> None:
        self._plant = plant
        self.kind = kind
        if kind == "identified":
            self._shaft = identify_shaft_torque_model(plant, frequency_hz)
        elif kind == "linearised":
            # describing-function friction for the thesis's 0.18 mm input at frequency_hz
            self._shaft = shaft_torque_model(plant, offset_torque_nm,
                                             amplitude_m=Scenario().amplitude_m,
                                             frequency_hz=frequency_hz)
        else:
            raise ValueError(f"ShaftModelPlant.kind = {kind!r}: 'identified' or 'linearised'")

    @property
    def wrapped(self) -> Any:
        """The wrapped plant."""
        return self._plant

    def shaft_torque_model(self, frequency_hz: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(A, B)`` of the published model ``tau = A z + B T`` at ``frequency_hz`` [Hz]
        (the ``kind`` chosen at construction)."""
        return self._shaft(frequency_hz)

    def __getattr__(self, name: str) -> Any:
        return getattr(self._plant, name)

    def controller_info_data(self) -> dict[str, Any]:
        data = dict(self._plant.controller_info_data())
        data["shaft_torque_model"] = self._shaft
        return data

    def describe(self) -> dict[str, Any]:
        return {"name": type(self._plant).__name__, "shaft_torque_model": self.kind}


@functools.lru_cache(maxsize=8)
def default_plant(frequency_hz: float = 20.0, kind: str = "linearised",
                  params: EHAParams | None = None) -> ShaftModelPlant:
    """The proof-of-concept ResonantEHA (Table 5.2; ``params``: another device, e.g. an
    experiment's ``--params``) publishing a shaft-torque model, linearised (default) or
    identified at ``frequency_hz`` [Hz]; cached per process (the plant keeps no state
    between runs: ``simulate`` resets it).

    Why linearised: it takes the Coulomb frictions by their describing functions for the
    thesis's 0.18 mm at ``frequency_hz`` and so predicts the simulated shaft fundamental
    closely, where the linearisation at rest (friction slopes as dampers) misses it by
    about half; the identified model depends strongly on the operating point where the
    shaft unloads during the identification runs, and made the QPAllocator's shaft
    constraint infeasible at 25 Hz (``experiments.compare_controllers`` summary
    ``shaft_model_check``; docs/thesis_deviations.md)."""
    eha = ResonantEHA.proof_of_concept() if params is None else ResonantEHA(params)
    return ShaftModelPlant(eha, kind=kind, frequency_hz=frequency_hz)
