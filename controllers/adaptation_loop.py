"""The harmonic controllers' adaptation loops as python-control systems.

Per harmonic ``k`` the HHC and FxLMS adaptations are linear loops around the sampled
secondary path: in steady state the sensor phasor is ``z = d + T u`` (quasi-static plant,
the phasor convention of :mod:`controllers`), the controller reads ``z`` through its
:class:`~controllers.KalmanHarmonicEstimator` and moves the command phasor ``u``. Broken at
the command, each loop is a discrete-time transfer function with real coefficients times
the complex mismatch ``c = G_k T_k`` (the controller's normalised model gain ``G_k``
against the true sampled path ``T_k``; ``c = 1`` with an exact model, ``c = g e^{iD}``
for a gain ratio ``g`` and phase error ``D``). A real-coefficient loop's Nyquist curve
is symmetric about the real axis, so its classical phase margin is the largest phase error
``|D|`` the loop tolerates (a rotation of the baseband loop) and its gain margin the largest
gain ratio.

HHC (:class:`~controllers.HHC`, update ``u_{n+1} = u_n - a G z_n`` every ``N_u``
revolutions, ``z_n`` the estimator's phasor averaged over the revolution before the update),
sampled at the update rate ``dt = N_u / f`` [s]::

    L(z) = a c H(z) / (z - 1),   H(z) = 1 - r (z - 1) / (z - gamma)

``H`` is the estimator's lag: of a step of the true phasor at an update, the fraction
``r`` is still missing from the revolution average read at the next update, and the rest
decays by ``gamma`` per update. With an ideal estimator (``r = 0``) the closed-loop pole is
``1 - a c`` and the loop tolerates ``|D| < arccos(a / 2)`` (HHC's docstring).

FxLMS (:class:`~controllers.FxLMS`, ``error="kalman"``: per sample ``u_i = l u_{i-1} -
(mu / 2) T_hat^H z_hat_i``, ``l = 1 - nu / N`` the leakage, ``mu = 2 alpha / (N lambda)``),
has two models. The *averaged* loop takes the estimate as following the true phasor as
``z_hat_i = beta z_hat_{i-1} + (1 - beta) (d + T u_{i-1})``, sampled at the controller
rate ``dt = 1 / fs``::

    L(z) = (alpha c / N) (1 - beta) z / ((z - beta) (z - l))

It is the classical averaged analysis of the filtered-reference LMS (Elliott, *Signal
Processing for Active Control*, Academic Press 2001, ch. 3, the filtered-reference LMS
algorithm: the controller is assumed to change slowly compared with the secondary path's
response, so that the filtered reference and the error can be averaged), and it holds only
for small steps: its closed loop sampled per revolution agrees with the lifted loop below to
0.1 % at ``alpha = 0.05``, 0.2 % at 0.1 and 3 % at the default 0.25 /rev (single-DOF plant,
16 Hz; tested), but from ``alpha ~ 0.25`` its poles are a complex pair of the fixed modulus
``sqrt(l beta)`` and it stays stable up to ``alpha ~ 4 N^2`` (5e4 /rev at N = 100), while
the simulation diverges near 1.4 /rev. ``open_loop``, its margins and ``loop_system`` are
this averaged loop. The *lifted* loop (:class:`_FxLMSLifted`) holds for any step: the
per-sample loop itself (real sample, the estimator's own phase-periodic Kalman gain, the
weight update every sample, and the plant's sampled dynamics when the plant publishes
them, :func:`sampled_plant`) over one revolution, an exact linear map of the state (the
monodromy of the periodic loop). Its spectral radius is
``convergence_factor_per_revolution`` and ``closed_loop``; the step at which it reaches
1 is ``step_size_limit_per_rev`` (per harmonic) and :func:`fxlms_step_size_limit`
(all orders adapting together, the controller's bound). What bounds the step is the
plant's transient after each per-sample weight change (with the quasi-static path the
single-DOF plant's bound at 20 Hz would be about 5 /rev, with its dynamics 1.5 /rev for
order 2, 1.3 for all orders together; the simulation diverges between 1.25 and 1.5).
The thesis leaves the adaptive controller to future work (ch. 6, after Fig. 6.15); the
path is eq 4.11's torque term.

``r``, ``gamma`` and ``beta`` are not assumed: :func:`estimator_lag` measures them by running
the controller's own estimator (the same filter, gains and revolution averaging) on a unit
phasor step after its covariance has settled (10 revolutions). What the loops leave out:
the plant's own transient after a command change (quasi-static ``T``), the torque limits
and the managed offset (both inactive in small-signal operation), and the cross-harmonic
ripple of the estimate (zero on average over a revolution).
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = [
    "AdaptationLoop",
    "EstimatorLag",
    "bind",
    "estimator_lag",
    "fxlms_loop",
    "fxlms_step_size_limit",
    "hhc_loop",
]


@dataclass(frozen=True)
class EstimatorLag:
    """Response of a harmonic estimator to a unit step of the true phasor.

    Attributes
    ----------
    revolution_average : np.ndarray
        Fraction of the step still missing from the estimate averaged over revolution
        ``j = 1, 2, ...`` after the step [-], complex, shape (n_rev,).
    per_revolution : complex
        Decay of the missing fraction per revolution, ``E_{j+1} / E_j`` late in the
        response [-].
    per_sample : float
        ``beta``: the equivalent first-order pole per sample [-] (real part of
        ``per_revolution ** (1 / N)``).
    samples_per_revolution : float
        ``N`` [-].
    """

    revolution_average: np.ndarray
    per_revolution: complex
    per_sample: float
    samples_per_revolution: float


@dataclass(frozen=True)
class AdaptationLoop:
    """One harmonic's adaptation loop.

    Attributes
    ----------
    open_loop : control.TransferFunction
        ``|c| L0(z)``, the real-coefficient loop broken at the command in python-control's
        negative-feedback convention (closed loop ``ct.feedback(L, 1)``: HHC's
        ``closed_loop`` poles at ``c = |c|``; FxLMS's averaged loop), discrete with ``dt``
        [s]: ``ct.stability_margins``, ``ct.nyquist_plot`` (encirclements of -1; the
        integrator's ``z = 1`` of a loop without leakage is an open-loop pole on the unit
        circle, indented) and ``ct.bode_plot`` apply to it. An integrator's pole is
        exactly at 1 (:func:`_exact_roots_poly`), so python-control finds no phase
        crossover at ``w = 0``. The mismatch's phase is not in it (see module
        docstring); compare ``phase_error_deg`` with its phase margin.
    closed_loop : control.StateSpace
        HHC: the closed loop with the complex mismatch, in real form (each complex state
        as a (real, imaginary) pair), sampled per ``closed_loop_dt`` [s]; its poles come
        in the pairs ``p, conj(p)`` of the complex loop. Input: disturbance phasor
        (Re, Im); output: the error phasor the controller reads (Re, Im). FxLMS: the
        lifted loop per revolution (:class:`_FxLMSLifted`: states plant, estimator,
        weight), input the disturbance phasor (Re, Im), output the estimator's phasor.
    harmonic : int
        Order ``k`` [-].
    frequency_hz : float
        Blade-passing frequency of the analysis [Hz].
    mismatch : complex
        ``c = G_k T_k`` [-].
    phase_error_deg : float
        ``angle(c)`` [deg]: the phase of the true path relative to the model.
    gain_ratio : float
        ``|c|`` [-].
    convergence_factor_per_revolution : float
        Spectral radius of the closed loop per revolution [-]; < 1 converges. FxLMS: of
        the lifted loop, without the plant's own modes the loop does not move (its
        integrators and its lightly damped modes away from the harmonics, e.g. the EHA's
        1.3 kHz hydraulic mode at 0.97 per revolution: the plant's transient, not the
        error's convergence; :meth:`_FxLMSLifted.eigenvalues`).
    phase_margin_deg : float
        Phase margin of ``open_loop`` [deg].
    gain_margin : float
        Gain margin of ``open_loop`` [-] (inf if none), the Nyquist point ``w dt = pi``
        included: these loops have their phase crossover there, which
        ``ct.stability_margins`` (python-control 0.10: ``0 <= w dt < pi``) leaves out
        and reports as inf. For FxLMS it is the averaged loop's, valid for small steps
        only: ``step_size_limit_per_rev`` is the bound on the plant.
    phase_error_margin_deg : float
        ``phase_margin_deg - |phase_error_deg|`` [deg]: the further phase error the loop
        tolerates (> 0: stable).
    step_size_limit_per_rev : float
        FxLMS: the smallest step ``alpha`` [1/rev] at which the lifted loop diverges
        (:class:`_FxLMSLifted`; inf if none up to 1e4 times the step); the bound that
        holds on the plant, where ``gain_margin`` (the averaged loop's) does not. HHC: nan.
    plant_dynamics : bool
        FxLMS: whether the lifted loop has the plant's sampled dynamics
        (:func:`sampled_plant`) or the quasi-static path. HHC: False (quasi-static).
    """

    open_loop: Any
    closed_loop: Any
    closed_loop_dt: float
    harmonic: int
    frequency_hz: float
    mismatch: complex
    phase_error_deg: float
    gain_ratio: float
    convergence_factor_per_revolution: float
    phase_margin_deg: float
    gain_margin: float
    phase_error_margin_deg: float
    step_size_limit_per_rev: float = math.nan
    plant_dynamics: bool = False

    @property
    def revolutions_to_30db(self) -> float:
        """Revolutions for the error to fall by 30 dB at the convergence factor [rev]."""
        rho = self.convergence_factor_per_revolution
        return math.inf if rho >= 1.0 else 30.0 / (-20.0 * math.log10(rho))


def bind(controller: Any, plant: Any = None, frequency_hz: float | None = None,
         sample_rate_hz: float = 2000.0, harmonics: tuple[int, ...] = (1, 2, 3, 4, 5)) -> Any:
    """A copy of ``controller`` reset for ``plant`` at ``frequency_hz`` (the info
    :func:`acsr.simulate` would give it); the controller itself is left untouched.

    Without ``plant`` the controller must have been reset already (its own info is used,
    at ``frequency_hz`` if given).
    """
    from acsr.loop import controller_info
    from acsr.scenarios import Scenario

    ctl = copy.deepcopy(controller)
    if plant is None:
        if getattr(ctl, "info", None) is None:
            raise ValueError(f"{type(controller).__name__}: give plant= (or reset the "
                             "controller first)")
        if frequency_hz is not None:
            from dataclasses import replace

            ctl.reset(replace(ctl.info, nominal_frequency_hz=float(frequency_hz)))
        return ctl
    f = 20.0 if frequency_hz is None else float(frequency_hz)
    info = controller_info(plant, Scenario(frequency_hz=f), sample_rate_hz, harmonics)
    ctl.reset(info)
    return ctl


def _true_path(ctl: Any, true_plant: Any) -> np.ndarray:
    """The true sampled path (ZOH included) at the controller's nominal frequency."""
    from controllers._harmonic import zoh_factor

    f = ctl.info.nominal_frequency_hz
    if true_plant is None:
        T = ctl.secondary_path.true_matrix(None)
        if ctl.secondary_path.identify is not None:
            raise ValueError("adaptation loop: an identified path has no truth; give true_plant=")
    else:
        data = true_plant.controller_info_data()
        T = np.asarray(data["secondary_path"](ctl.orders * f), complex).reshape(
            len(ctl.orders), ctl.n_s, ctl.n_a)
        return T * zoh_factor(ctl.orders * f, ctl.fs)[:, None, None]
    return T * zoh_factor(ctl.orders * f, ctl.fs)[:, None, None]


def _index(ctl: Any, harmonic: int) -> int:
    orders = [int(k) for k in ctl.orders]
    if harmonic not in orders:
        raise ValueError(f"harmonic = {harmonic!r}: not among the controller's orders {orders}")
    return orders.index(harmonic)


def estimator_lag(estimator: Any, info: Any, harmonic: int, revolutions: int = 6
                  ) -> EstimatorLag:
    """Measure a :class:`~controllers.KalmanHarmonicEstimator`'s phasor step response.

    A copy of ``estimator`` is reset with ``info``, run on a zero signal for 10 revolutions
    (its covariance, independent of the data, settles), then on ``Re{e^{i k phi}}`` (unit
    phasor at order ``harmonic``) for ``revolutions`` revolutions; the estimate's missing
    fraction ``1 - z_hat_k`` is averaged over each revolution, as HHC does.

    Parameters
    ----------
    estimator : KalmanHarmonicEstimator
    info : ControllerInfo
    harmonic : int
        Order ``k`` [-].
    revolutions : int
        Revolutions recorded after the step [rev].
    """
    est = copy.deepcopy(estimator)
    est.reset(info)
    n = info.sample_rate_hz / info.nominal_frequency_hz  # samples per revolution [-]
    j = list(est.harmonics).index(harmonic)
    dphi = 2 * math.pi / n
    y = np.zeros(est.n_channels)
    i0 = math.ceil(10 * n)  # the first sample of the step (revolutions counted from it)
    for i in range(i0):
        est.step(y, (i * dphi) % (2 * math.pi))
    missing = np.empty(revolutions, complex)
    phi0 = i0 * dphi
    i = i0
    for r in range(revolutions):
        acc, count = 0j, 0
        while (i * dphi - phi0) < 2 * math.pi * (r + 1) - 1e-9:
            phi = i * dphi
            y[:] = math.cos(harmonic * (phi - phi0))  # unit phasor relative to the step
            est.step(y, (phi - phi0) % (2 * math.pi))
            acc += 1.0 - est.phasors()[j, 0]
            count += 1
            i += 1
        missing[r] = acc / count
    per_rev = complex(missing[-1] / missing[-2])
    beta = float((per_rev ** (1.0 / n)).real)
    return EstimatorLag(missing, per_rev, beta, n)


def _exact_roots_poly(roots: list[float]) -> np.ndarray:
    """``prod (z - p)`` over the real ``roots``; with a root at exactly 1 the constant
    term is set so that the polynomial is exactly 0 at ``z = 1`` in Horner's evaluation
    (python-control's): an integrator's loop then has ``L(1) = inf``, not a huge finite
    value of either sign, which ``ct.stability_margins`` would report as a phase crossover
    at ``w = 0`` (gain margin ~1e-15)."""
    den = np.poly(np.asarray(roots, float))
    if 1.0 in roots:
        den[-1] = -np.polyval(den[:-1], 1.0)
    return den


def _real_form(a: np.ndarray) -> np.ndarray:
    """Complex matrix -> real matrix acting on stacked (Re, Im)."""
    a = np.atleast_2d(np.asarray(a, complex))
    return np.block([[a.real, -a.imag], [a.imag, a.real]])


def _margins(num: np.ndarray, den: np.ndarray, dt: float) -> tuple[float, float]:
    """Gain margin [-] and phase margin [deg] of the discrete loop ``num / den`` (in
    ``z``, sample time ``dt`` [s]), from its frequency
    response on (0, pi / dt] (the Nyquist frequency included). ``ct.stability_margins``
    gives the same phase margin, but its polynomial method reports the integrator's
    ``w = 0`` as a phase crossover when the integrator's pole is not exactly at 1 (gain
    margin ~1e-15) and both its methods leave out a crossover at exactly the Nyquist
    frequency, where these loops have theirs."""
    z = np.exp(1j * np.pi * np.geomspace(1e-6, 1.0, 20001))
    L = np.polyval(num, z) / np.polyval(den, z)
    mag = np.abs(L)
    phase = np.unwrap(np.angle(L))
    pm = math.inf
    cross = np.nonzero((mag[:-1] >= 1.0) & (mag[1:] < 1.0))[0]
    if cross.size:
        i = cross[0]
        t = (mag[i] - 1.0) / (mag[i] - mag[i + 1])
        pm = math.degrees(math.pi + phase[i] + t * (phase[i + 1] - phase[i]))
    gm = math.inf
    # phase crossings of -180 deg (mod 360), and the Nyquist point when real and negative
    ph = (phase + math.pi) / (2 * math.pi)
    k = np.floor(ph)
    idx = np.nonzero(k[1:] != k[:-1])[0]
    gains = [mag[i] for i in idx]
    if abs(L[-1].imag) <= 1e-9 * mag[-1] and L[-1].real < 0:
        gains.append(mag[-1])
    if gains:
        gm = 1.0 / max(gains)
    return float(gm), float(pm)


def _structural_minimal(A: np.ndarray, B: np.ndarray, C: np.ndarray
                        ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(A, B, C)`` without the states the input never reaches (no input and no other
    state in their row: the gearbox motion x, x_dot under the torque alone) or that
    neither the output nor another state reads (the rotor angles, whose integrators
    would read as marginal modes of the loop), removed until none is left. Exact: the
    input-output map is unchanged (no slycot needed, as ``ct.minreal`` would)."""
    keep = list(range(A.shape[0]))
    while True:
        drop = None
        for j in keep:
            others = [i for i in keep if i != j]
            if (not np.any(A[j, others]) and not np.any(B[j])) or \
                    (not np.any(A[others, j]) and not np.any(C[:, j])):
                drop = j
                break
        if drop is None:
            return A[np.ix_(keep, keep)], B[keep], C[:, keep]
        keep.remove(drop)


def sampled_plant(plant: Any, sample_rate_hz: float) -> Any:
    """The plant's secondary path sampled with the zero-order hold, ``(A, B, C, D)`` of
    ``x_{i+1} = A x_i + B T_i``, ``F_i = C x_i + D T_{i-1}`` at ``1 / sample_rate_hz``
    [s], when ``plant`` has one sensor and publishes a linear model of it: a
    :class:`plants.LinearPlant` its ``model.force_per_torque()`` (eq 4.11's torque
    term), a :class:`plants.ResonantEHA` the linearisation about ``T = -1 N m`` its
    ``secondary_path`` evaluates (``linearise(-1.0)``, input ``T``: the model the
    controllers' T-matrix comes from; :func:`_structural_minimal`). Else None: the
    lifted loop then takes the path as quasi-static, ``T_k`` per harmonic."""
    import control as ct

    if len(getattr(plant, "sensor_names", ())) != 1:
        return None
    fpt = getattr(getattr(plant, "model", None), "force_per_torque", None)
    if fpt is not None:
        sysc = ct.tf2ss(fpt())
    elif callable(getattr(plant, "linearise", None)) and hasattr(plant, "secondary_path"):
        lin = plant.__dict__.get("_secondary_cache") or plant.linearise(-1.0)
        A, B = np.asarray(lin.A), np.asarray(lin.B)
        C, D = np.asarray(lin.C), np.asarray(lin.D)
        sysc = ct.ss(*_structural_minimal(A, B[:, 1:2], C[0:1, :]), D[0:1, 1:2])
    else:
        return None
    sysd = ct.sample_system(sysc, 1.0 / sample_rate_hz, method="zoh")
    return tuple(np.asarray(m, float) for m in (sysd.A, sysd.B, sysd.C, sysd.D))


class _FxLMSLifted:
    """FxLMS's (``error="kalman"``) adaptation over one revolution, sample by sample, as
    a linear map of the state ``s = [plant state, estimator state, (Re W_k, Im W_k) for k
    in ks]`` (the per-revolution monodromy of the periodic per-sample loop). ``ks``:
    indices of the orders whose weights adapt (one: the per-harmonic loop of
    :func:`fxlms_loop`; all: the coupled loop of :func:`fxlms_step_size_limit`); ``T``:
    the true sampled path per order (m,), used without a sampled plant.

    Per sample ``i`` at phase ``phi_i = 2 pi i / N`` (``N`` whole samples a revolution):
    the command held over the last sample, ``T_{i-1} = Re{W_k e^{i k phi_{i-1}}}``, drives
    the ZOH-sampled plant (:func:`sampled_plant`; without one, the quasi-static
    ``F_i = Re{T_k W_k e^{i k phi_i}}``), the estimator takes the real sample with its
    own settled, phase-periodic Kalman gain ``K_i`` (``x_i = x_{i-1} + K_i (F_i - h_i^T
    x_{i-1})``: random walk, ``F = I``), then ``W_k <- l W_k - (mu_k / 2) T_hat_k^H z_k``
    (:func:`controllers.fxlms._kalman_gradient_step`). Nothing is averaged: the real
    (not complex) measurement, the estimator's ripple at ``2 k phi`` and the plant's
    transient after each per-sample change of the weight are all in the map, which is
    what bounds the step on the plant (single-DOF plant at 20 Hz: all orders together
    diverge from ``alpha = 1.26`` /rev, the simulation between 1.25, where the
    fundamental stalls, and 1.5, where it grows; the averaged loop would allow 5e4).
    Left out: the weights of the orders not in ``ks`` (held at zero), the torque limits
    and the offset rule (inactive in small-signal operation) and the rotor-speed tracking
    (constant speed).

    Input of :meth:`system`: the disturbance phasor ``d`` (Re, Im) at order ``ks[0]`` in
    the sensor, constant over the revolution; output: the estimator's phasor of that
    order (Re, Im) at the revolution's end.
    """

    def __init__(self, ctl: Any, ks: list[int], T: np.ndarray, plant_d: Any) -> None:
        est = copy.deepcopy(ctl.estimator)
        est.reset(ctl.info)
        n = round(ctl.samples_per_rev)
        dphi = 2 * math.pi / n
        nx, i0 = est.n_per_channel, est.first_harmonic_index
        orders = np.asarray(ctl.orders, float)
        m = len(ks)
        for i in range(10 * n):  # the covariance (independent of the data) settles
            est.step(np.zeros(1), (i * dphi) % (2 * math.pi))
        P = np.array(est.kf.P, float)
        q, r = est._q, est._r
        npl = 0 if plant_d is None else plant_d[0].shape[0]
        # the plant's own modes per revolution: those the loop leaves where they are
        # are the plant's transient (its integrators -- the rotor angles and the
        # common-mode pressure of a linearised EHA -- and lightly damped modes away from
        # the harmonics), not the convergence of the error (radius() leaves them out)
        self.plant_modes = np.zeros(0) if plant_d is None else \
            np.linalg.eigvals(plant_d[0]).astype(complex) ** n
        ns = npl + nx + 2 * m
        iu = npl + nx  # Re W, Im W of weight j at iu + 2 j, iu + 2 j + 1
        self.n, self.ns, self.npl, self.nx = n, ns, npl, nx
        self.A: list[np.ndarray] = []  # plant + estimator step (weights held)
        self.b: list[np.ndarray] = []  # disturbance (Re d, Im d) -> state, per sample
        for i in range(n):
            ph = i * dphi
            h = est.row(ph)
            Pm = P + q * np.eye(nx)
            K = Pm @ h / float(h @ Pm @ h + r)
            P = Pm - np.outer(K, h @ Pm)
            A = np.eye(ns)
            cy = np.zeros(ns)  # sensor sample as a row on the previous state
            if plant_d is None:
                for j, k in enumerate(ks):
                    e = complex(T[k]) * np.exp(1j * orders[k] * ph)
                    cy[iu + 2 * j], cy[iu + 2 * j + 1] = e.real, -e.imag
            else:
                Ad, Bd, Cd, Dd = plant_d
                cc = np.zeros(ns)
                for j, k in enumerate(ks):
                    e = np.exp(1j * orders[k] * (ph - dphi))  # the command held since i - 1
                    cc[iu + 2 * j], cc[iu + 2 * j + 1] = e.real, -e.imag
                A[:npl, :] = np.outer(Bd[:, 0], cc)
                A[:npl, :npl] += Ad
                cy = Cd[0] @ A[:npl, :] + Dd[0, 0] * cc
            hf = np.zeros(ns)
            hf[npl:iu] = h
            A[npl:iu, :] += np.outer(K, cy - hf)
            self.A.append(A)
            bd = np.zeros((ns, 2))
            c, s = math.cos(orders[ks[0]] * ph), math.sin(orders[ks[0]] * ph)
            bd[npl:iu, 0] = K * c  # Re{d e^{i k phi}} = Re d cos - Im d sin
            bd[npl:iu, 1] = -K * s
            self.b.append(bd)
        # weight update W <- l W + g (x_a - i x_b), g = -(mu / 2) T_hat^H
        self.G = np.zeros((ns, ns))
        self.L = np.eye(ns)
        for j, k in enumerate(ks):
            g = -ctl.mu[k] / 2.0 * complex(ctl._TH[k][0, 0])
            ia, w = npl + i0 + 2 * k, iu + 2 * j
            self.G[w, ia], self.G[w, ia + 1] = g.real, g.imag
            self.G[w + 1, ia], self.G[w + 1, ia + 1] = g.imag, -g.real
            self.L[w, w] = self.L[w + 1, w + 1] = ctl._leak
        ia = npl + i0 + 2 * ks[0]
        self.C = np.zeros((2, ns))
        self.C[0, ia], self.C[1, ia + 1] = 1.0, -1.0  # z = x_a - i x_b

    def system(self, scale: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
        """Monodromy ``Phi`` (ns, ns) and disturbance input ``B`` (ns, 2) of one
        revolution with the step scaled by ``scale`` [-]."""
        U = self.L + scale * self.G
        Phi = np.eye(self.ns)
        B = np.zeros((self.ns, 2))
        for A, bd in zip(self.A, self.b):
            Phi = U @ (A @ Phi)
            B = U @ (A @ B + bd)
        return Phi, B

    def eigenvalues(self, scale: float = 1.0) -> np.ndarray:
        """The monodromy's eigenvalues per revolution [-] without the plant modes the
        loop does not move: for each of the plant's own modes per revolution ``mu``, the
        nearest eigenvalue if it lies within 1e-3 of ``mu`` inside the unit circle, or
        within 1e-7 of an integrator's ``mu = 1``. A mode the loop drives to or beyond
        the unit circle is always kept."""
        ev = np.linalg.eigvals(self.system(scale)[0])
        keep = np.ones(ev.shape, bool)
        for mu in self.plant_modes:
            d = np.where(keep, np.abs(ev - mu), np.inf)
            j = int(np.argmin(d))
            if (abs(mu - 1.0) < 1e-9 and d[j] < 1e-7) or (d[j] < 1e-3 and abs(ev[j]) < 1.0):
                keep[j] = False
        return ev[keep]

    def radius(self, scale: float = 1.0) -> float:
        """Spectral radius of the monodromy per revolution [-] (< 1: converges), the
        plant modes the loop does not move left out (:meth:`eigenvalues`)."""
        return float(np.abs(self.eigenvalues(scale)).max())

    def stable_scale_limit(self) -> float:
        """Step scale [-] at which the loop diverges (``radius`` reaches 1): a geometric
        scan (ratio 1.25) from 1 up to the first unstable scale, or down to the first
        stable one (0 if none down to 1e-4), refined by bisection to 1e-3 relative; inf
        if it converges up to 1e4."""
        if self.radius(1.0) < 1.0:
            lo, hi = 1.0, 1.25
            while self.radius(hi) < 1.0:
                lo, hi = hi, hi * 1.25
                if hi > 1e4:
                    return math.inf
        else:
            lo, hi = 0.8, 1.0
            while self.radius(lo) >= 1.0:
                lo, hi = lo / 1.25, lo
                if lo < 1e-4:
                    return 0.0
        while hi - lo > 1e-3 * hi:
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if self.radius(mid) < 1.0 else (lo, mid)
        return hi


def _single_channel(ctl: Any) -> None:
    if ctl.n_a != 1 or ctl.n_s != 1:
        raise ValueError(f"{type(ctl).__name__}: the adaptation loop is implemented for one "
                         f"actuator and one sensor, got {ctl.n_a} x {ctl.n_s}")


def hhc_loop(hhc: Any, harmonic: int = 1, plant: Any = None, frequency_hz: float | None = None,
             true_plant: Any = None, sample_rate_hz: float = 2000.0) -> AdaptationLoop:
    """HHC's loop at ``harmonic`` (module docstring), on ``plant``'s model at
    ``frequency_hz`` [Hz]; the truth is ``true_plant``'s path (default: the model's, so
    that only the SecondaryPath's deliberate ``gain_factor`` / ``phase_offset_deg`` err)."""
    import control as ct

    ctl = bind(hhc, plant, frequency_hz, sample_rate_hz)
    _single_channel(ctl)
    k = _index(ctl, harmonic)
    T = _true_path(ctl, true_plant)[k]
    G = ctl._gain(ctl.model_matrix(None)[k])
    c = complex((G @ T)[0, 0])
    lag = estimator_lag(ctl.estimator, ctl.info, harmonic,
                        revolutions=max(4, ctl.update_revolutions + 2))
    nu = ctl.update_revolutions
    r = complex(lag.revolution_average[nu - 1])
    gamma = complex(lag.per_revolution) ** nu
    a = ctl.relaxation
    f = ctl.info.nominal_frequency_hz
    dt = nu / f
    # L = a |c| (1 - r (z - 1) / (z - gamma)) / (z - 1) with the real parts of r, gamma
    # in both the open and the closed loop, so that feedback(L, 1) has the closed loop's
    # poles at c = |c|; their imaginary parts are the estimator's cross-harmonic ripple
    # (at 20 Hz, 2000 Hz, 2 revolutions an update: Im r / Re r = 0.07, Im gamma / Re gamma
    # = 0.006; they move the convergence factor by 1 %)
    rr, gg = r.real, gamma.real
    num = a * abs(c) * np.array([1.0 - rr, -(gg - rr)])
    den = _exact_roots_poly([1.0, gg])
    open_loop = ct.tf(num, den, dt)
    # closed loop (complex): states u_n and the lag state w_n = sum_i gamma^i du_{n-i};
    # z_read = d + T (u_n - r w_n); u+ = u - a G z_read; w+ = gamma w + (u+ - u)
    #   du = -a (G d + c (u - r w))
    A = np.array([[1 - a * c, a * c * rr], [-a * c, gg + a * c * rr]], complex)
    B = np.array([[-a], [-a]], complex)  # input: G d, the disturbance seen through G
    C = np.array([[c, -c * rr]], complex)  # output: G z_read, the error the update uses
    D = np.array([[1.0]], complex)
    closed = ct.ss(_real_form(A), _real_form(B), _real_form(C), _real_form(D), dt)
    rho_update = float(np.abs(np.linalg.eigvals(A)).max())
    gm, pm = _margins(num, den, dt)
    pe = math.degrees(np.angle(c))
    return AdaptationLoop(open_loop, closed, dt, harmonic, f, c, pe, abs(c),
                          rho_update ** (1.0 / nu), pm, gm, pm - abs(pe))


def fxlms_loop(fxlms: Any, harmonic: int = 1, plant: Any = None,
               frequency_hz: float | None = None, true_plant: Any = None,
               sample_rate_hz: float = 2000.0) -> AdaptationLoop:
    """FxLMS's (``error="kalman"``) loop at ``harmonic`` (module docstring), as
    :func:`hhc_loop`: ``open_loop`` and the margins are the averaged loop's (small steps),
    ``convergence_factor_per_revolution``, ``closed_loop`` and ``step_size_limit_per_rev``
    the lifted loop's (any step; with the plant's sampled dynamics when ``true_plant``,
    else ``plant``, publishes them: :func:`sampled_plant`)."""
    import control as ct

    ctl = bind(fxlms, plant, frequency_hz, sample_rate_hz)
    _single_channel(ctl)
    if ctl.error != "kalman":
        raise ValueError("FxLMS.loop_system: implemented for error='kalman' (the default)")
    if ctl.secondary_path.identify is not None:
        raise ValueError("FxLMS.loop_system: implemented for a model or array path")
    k = _index(ctl, harmonic)
    T = _true_path(ctl, true_plant)[k]
    n = ctl.samples_per_rev
    # (mu / 2) T_hat^H T = alpha c / N with c = T_hat^H T / lambda_max(T_hat^H T_hat)
    c = complex((ctl._TH[k] @ T)[0, 0]) * ctl.mu[k] / 2.0 * n / ctl.step_size
    lag = estimator_lag(ctl.estimator, ctl.info, harmonic)
    beta = lag.per_sample
    leak = ctl._leak
    g = ctl.step_size * abs(c) / n
    dt = 1.0 / ctl.fs
    # the averaged loop (small steps): L = g (1 - beta) z / ((z - beta) (z - l))
    num = g * (1.0 - beta) * np.array([1.0, 0.0])
    den = _exact_roots_poly([beta, leak])
    open_loop = ct.tf(num, den, dt)
    # the lifted loop (any step): the per-revolution monodromy of the per-sample loop
    source = true_plant if true_plant is not None else plant
    lifted = _FxLMSLifted(ctl, [k], _true_path(ctl, true_plant)[:, 0, 0],
                          sampled_plant(source, ctl.fs))
    Phi, Bsum = lifted.system()
    n_int = lifted.n
    closed = ct.ss(Phi, Bsum, lifted.C, np.zeros((2, 2)), n_int * dt)
    rho_rev = lifted.radius()
    step_limit = ctl.step_size * lifted.stable_scale_limit()
    gm, pm = _margins(num, den, dt)
    pe = math.degrees(np.angle(c))
    return AdaptationLoop(open_loop, closed, n_int * dt, harmonic, ctl.info.nominal_frequency_hz,
                          c, pe, abs(c), rho_rev, pm, gm, pm - abs(pe), step_limit,
                          lifted.npl > 0)


def fxlms_step_size_limit(fxlms: Any, plant: Any = None, frequency_hz: float | None = None,
                          true_plant: Any = None, sample_rate_hz: float = 2000.0) -> float:
    """The smallest FxLMS step ``alpha`` [1/rev] at which the lifted loop with the weights
    of all the controller's orders adapting together diverges (:class:`_FxLMSLifted`;
    inf if none up to 1e4 times ``fxlms.step_size``): the controller's step bound on
    ``plant`` at ``frequency_hz`` [Hz]. The per-harmonic loops'
    ``step_size_limit_per_rev`` ignore the orders' coupling through the estimator, which
    lowers the bound (single-DOF plant at 20 Hz: 1.52 /rev for order 2 alone, 1.3 all
    together). Arguments as :func:`fxlms_loop`."""
    from controllers.fxlms import FxLMS

    if not isinstance(fxlms, FxLMS):
        raise ValueError(f"fxlms_step_size_limit: fxlms = {type(fxlms).__name__}, expected "
                         "an FxLMS")
    ctl = bind(fxlms, plant, frequency_hz, sample_rate_hz)
    _single_channel(ctl)
    if ctl.error != "kalman" or ctl.secondary_path.identify is not None:
        raise ValueError("fxlms_step_size_limit: implemented for error='kalman' and a model "
                         "or array path")
    source = true_plant if true_plant is not None else plant
    lifted = _FxLMSLifted(ctl, list(range(len(ctl.orders))), _true_path(ctl, true_plant)[:, 0, 0],
                          sampled_plant(source, ctl.fs))
    return ctl.step_size * lifted.stable_scale_limit()
