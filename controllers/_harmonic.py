"""Private helpers shared by the harmonic controllers (FxLMS, HHC, QPAllocator).

Phasor convention used throughout ``controllers``: a real signal at order ``k`` of the
blade-passing phase ``phi`` is ``Re{c e^{i k phi}} = a cos(k phi) + b sin(k phi)`` with
the complex phasor ``c = a - i b``. A secondary path ``T`` maps the command phasor to the
sensor phasor in steady state: ``z_k = d_k + T_k u_k``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import njit

from acsr.memo import Memo, array_key
from acsr.params import check_bool, check_int, check_value
from acsr.protocols import ControllerInfo

__all__ = [
    "Supervisor",
    "PhaseClock",
    "DivergenceWatchdog",
    "synthesise",
    "project_to_limits",
    "check_measurement",
    "default_info",
]

TWO_PI = 2.0 * math.pi


def default_info() -> ControllerInfo:
    """A ControllerInfo for stand-alone use (2 kHz, orders 1..5, one channel)."""
    return ControllerInfo(sample_rate_hz=2000.0)


class PhaseClock:
    """Counts fundamental revolutions from the (wrapped or unwrapped) rotor phase.

    ``update(phase)`` returns True once per completed revolution of the blade-passing
    phase; ``revolutions`` is the accumulated count [rev] (float).
    """

    def __init__(self) -> None:
        self.reset()

    def reset(self) -> None:
        self._last: float | None = None
        self.revolutions = 0.0
        self.completed = 0

    def update(self, phase: float) -> bool:
        if self._last is None:
            self._last = phase
            return False
        d = (phase - self._last + math.pi) % TWO_PI - math.pi  # wrapped increment [rad]
        self._last = phase
        self.revolutions += d / TWO_PI
        n = int(math.floor(self.revolutions + 1e-12))
        if n > self.completed:
            self.completed = n
            return True
        return False


class DivergenceWatchdog:
    """Detects a growing residual over consecutive updates.

    ``observe(residual)`` takes one non-negative residual per update (e.g. the summed
    sensor variance over a revolution). ``reference(residual)`` records residuals of the
    passive start (before adaptation); the largest is the reference, so the plant's
    start-up transient does not count as divergence. The adaptation is declared
    divergent when it exceeds ``ratio`` times the reference (worse than passive) and has
    not decreased on ``patience`` consecutive updates, or has stayed above it for
    ``3 patience`` updates, or when it is not finite.

    Parameters
    ----------
    patience : int
        Consecutive growing updates required [-].
    ratio : float
        Residual relative to the reference residual that counts as divergence [-]
        (power ratio; 2.0 = +3 dB).
    """

    def __init__(self, patience: int = 4, ratio: float = 2.0) -> None:
        if int(patience) != patience or patience < 1:
            raise ValueError(f"DivergenceWatchdog.patience = {patience!r} [-]: integer >= 1")
        self.patience = int(patience)
        self.ratio = check_value("DivergenceWatchdog.ratio", ratio, "-")
        self.reset()

    def reset(self) -> None:
        self.reference: float | None = None
        self._last = math.inf
        self._growing = 0
        self._above = 0
        self.tripped = False
        self.reason = ""

    def reference_residual(self, residual: float) -> None:
        if math.isfinite(residual):
            self.reference = max(self.reference or 0.0, residual)

    def observe(self, residual: float, when: str = "") -> bool:
        if self.tripped:
            return True
        if not math.isfinite(residual):
            self.tripped, self.reason = True, f"non-finite residual {residual} at {when}"
            return True
        if self.reference is None:
            self.reference = max(residual, 1e-300)
        # a plateau counts as growth: block-rate controllers hold the residual for whole
        # blocks, and a saturated wrong command sits still above the passive level
        self._growing = self._growing + 1 if residual >= self._last else 0
        self._last = residual
        above = residual > self.ratio * self.reference
        self._above = self._above + 1 if above else 0
        if above and (self._growing >= self.patience or self._above >= 3 * self.patience):
            self.tripped = True
            self.reason = (f"residual {residual:.4g} above {self.ratio} x the passive "
                           f"reference {self.reference:.4g}, not decreasing on "
                           f"{self._growing} / above it on {self._above} consecutive "
                           f"updates, at {when}")
        return self.tripped


@njit(cache=True, error_model="numpy")
def _synthesise_into(out: np.ndarray, offset: np.ndarray, u: np.ndarray, phase: float,
                     orders: np.ndarray, limit: float) -> bool:
    """``out[a] = offset[a] + sum_k Re{u[k, a] e^{i k phase}}`` [N m]; returns whether
    every entry is within ``limit`` [N m] (False for NaN)."""
    na = out.shape[0]
    for a in range(na):
        out[a] = 0.0
    for k in range(orders.shape[0]):
        kp = orders[k] * phase
        c, s = math.cos(kp), math.sin(kp)
        for a in range(na):
            out[a] += u[k, a].real * c - u[k, a].imag * s
    ok = True
    for a in range(na):
        out[a] += offset[a]
        if not abs(out[a]) <= limit:
            ok = False
    return ok


def synthesise(offset: np.ndarray, u: np.ndarray, phase: float, orders: np.ndarray) -> np.ndarray:
    """Command ``offset + sum_k Re{u_k e^{i k phase}}`` per actuator [N m], shape (n_a,).

    Parameters
    ----------
    offset : np.ndarray
        Mean torque per actuator [N m], shape (n_a,).
    u : np.ndarray
        Complex torque phasors [N m], shape (m, n_a).
    phase : float
        Blade-passing phase [rad].
    orders : np.ndarray
        Harmonic orders, shape (m,).
    """
    u = np.asarray(u, dtype=complex)
    out = np.empty(u.shape[1])
    _synthesise_into(out, np.asarray(offset, dtype=float), u, float(phase),
                     np.asarray(orders, dtype=float), math.inf)
    return out


@njit(cache=True, error_model="numpy")
def _magnitudes(u: np.ndarray, a: int) -> tuple[float, float]:
    """``(sum_k |u_k|, sum_k |u_k|^2)`` of actuator ``a`` [N m, N^2 m^2]."""
    S = 0.0
    Q = 0.0
    for k in range(u.shape[0]):
        mk = abs(u[k, a])
        S += mk
        Q += mk * mk
    return S, Q


@njit(cache=True, error_model="numpy")
def _scale_actuator(u: np.ndarray, a: int, sc: float) -> bool:
    """``u[:, a] *= sc (1 - 1e-12)`` if ``sc < 1`` (strictly inside the limit after
    rounding); returns whether it scaled."""
    if not sc < 1.0:
        return False
    f = sc * (1.0 - 1e-12)
    for k in range(u.shape[0]):
        u[k, a] *= f
    return True


@njit(cache=True, error_model="numpy")
def _limits_exceeded(u: np.ndarray, offset: np.ndarray, peak: float, rms: float) -> bool:
    """True if an actuator's worst-case peak ``|offset| + sum_k |u_k|`` exceeds ``peak`` or
    its RMS ``sqrt(offset^2 + sum_k |u_k|^2 / 2)`` exceeds ``rms`` [N m] (False on NaN)."""
    for a in range(u.shape[1]):
        S, Q = _magnitudes(u, a)
        if abs(offset[a]) + S > peak or offset[a] ** 2 + 0.5 * Q > rms * rms:
            return True
    return False


@njit(cache=True, error_model="numpy")
def _project_inplace(offset: np.ndarray, u: np.ndarray, peak: float, rms: float) -> bool:
    """In-place core of :func:`project_to_limits`; returns whether a limit was active."""
    active = False
    for a in range(u.shape[1]):
        S, Q = _magnitudes(u, a)
        room_peak = max(peak - abs(offset[a]), 0.0)
        room_rms = math.sqrt(max(rms * rms - offset[a] ** 2, 0.0))
        s_peak = room_peak / S if S > room_peak else 1.0
        dyn_rms = math.sqrt(0.5 * Q)
        s_rms = room_rms / dyn_rms if dyn_rms > room_rms else 1.0
        if _scale_actuator(u, a, min(s_peak, s_rms)):
            active = True
    return active


@njit(cache=True, error_model="numpy")
def _scale_managed(u: np.ndarray, m0: float, mg: float, mean_limit: float, peak: float,
                   rms: float) -> bool:
    """In-place harmonic scaling of ``HarmonicControllerBase._limit_managed``; returns
    whether a limit was active."""
    active = False
    for a in range(u.shape[1]):
        S, Q = _magnitudes(u, a)
        if S == 0.0:
            continue
        # mean = max(m0, mg + s S): check both branches of the max
        s_peak = min(max(peak - m0, 0.0) / S, max(peak - mg, 0.0) / (2.0 * S))
        s_mean = max(mean_limit - mg, 0.0) / S
        s_rms0 = math.sqrt(max(rms * rms - m0 * m0, 0.0) / (0.5 * Q))
        qa = S * S + 0.5 * Q
        disc = (mg * S) ** 2 - qa * (mg * mg - rms * rms)
        s_rms1 = max((-mg * S + math.sqrt(max(disc, 0.0))) / qa, 0.0)
        if _scale_actuator(u, a, min(1.0, s_peak, s_mean, s_rms0, s_rms1)):
            active = True
    return active


@njit(cache=True, error_model="numpy")
def _managed_offset(offset: np.ndarray, u: np.ndarray, sign: float, m0: float, margin: float,
                    mean_limit: float) -> None:
    """In place: ``offset[a] = sign min(max(m0, margin + sum_k |u_k|), mean_limit)`` [N m]
    (NaN propagates, as ``np.maximum`` / ``np.minimum`` do)."""
    for a in range(u.shape[1]):
        S, _ = _magnitudes(u, a)
        need = margin + S
        if m0 > need:
            need = m0
        if need > mean_limit:
            need = mean_limit
        offset[a] = sign * need


@njit(cache=True, error_model="numpy")
def _shaft_need(u: np.ndarray, c: np.ndarray, P: np.ndarray, scale: float, margin: float,
                a: int) -> float:
    """``margin + sum_k |c_k + P_k s u_k|`` of actuator ``a`` [N m]: the mean torque that
    keeps the predicted pump-shaft torque ``tau_k = c_k + P_k u_k`` from reversing with
    the harmonics scaled by ``s``."""
    need = margin
    for k in range(u.shape[0]):
        need += abs(c[k, a] + P[k, a] * (scale * u[k, a]))
    return need


@njit(cache=True, error_model="numpy")
def _shaft_offset(offset: np.ndarray, u: np.ndarray, c: np.ndarray, P: np.ndarray,
                  sign: float, margin: float, mean_limit: float, clamp: bool, peak: float,
                  rms: float) -> None:
    """In place: ``offset[a] = sign min(margin + sum_k |c_k + P_k u_k|, mean_limit)``
    [N m] (the shaft-torque rule of ``HarmonicControllerBase._update_offset``); with
    ``clamp`` also at most the room the peak and RMS limits leave beside the harmonics
    (only bites when :func:`_scale_shaft` found no scale that loads the shaft)."""
    for a in range(u.shape[1]):
        need = _shaft_need(u, c, P, 1.0, margin, a)
        if need > mean_limit:
            need = mean_limit
        if clamp:  # the largest mean the peak and RMS limits leave beside the harmonics
            S, Q = _magnitudes(u, a)
            room = min(peak - S, math.sqrt(max(rms * rms - 0.5 * Q, 0.0)))
            if need > room:
                need = max(room, 0.0)
        offset[a] = sign * need


@njit(cache=True, error_model="numpy")
def _shaft_fits(u: np.ndarray, c: np.ndarray, P: np.ndarray, scale: float, margin: float,
                mean_limit: float, peak: float, rms: float, a: int, S: float,
                Q: float) -> bool:
    """Whether actuator ``a``'s harmonics scaled by ``s`` and the shaft-rule mean
    ``m(s) = margin + sum_k |c_k + s P_k u_k|`` fit the cavitation, worst-case peak and
    RMS limits: ``m <= mean_limit``, ``m + s S <= peak``, ``m^2 + s^2 Q / 2 <= rms^2``."""
    m = _shaft_need(u, c, P, scale, margin, a)
    return m <= mean_limit and m + scale * S <= peak and \
        m * m + scale * scale * 0.5 * Q <= rms * rms


@njit(cache=True, error_model="numpy")
def _scale_shaft(u: np.ndarray, c: np.ndarray, P: np.ndarray, margin: float,
                 mean_limit: float, peak: float, rms: float) -> int:
    """In place: the largest uniform scale ``s`` in [0, 1] of each actuator's harmonics
    with which the shaft-rule mean keeps the predicted shaft loaded within the limits
    (:func:`_shaft_fits`). ``m(s)`` is convex in ``s`` but not monotone (the command
    cancels part of the rotor's inertial torque, so smaller harmonics can need a larger
    mean), so the feasible ``s`` need not include 0: ``s`` is searched from 1 down on a
    1/32 grid, then refined by bisection (50 halvings) above the first feasible point.
    Returns 0 (fits unscaled), 1 (scaled) or -1 (no ``s`` fits: the shaft cannot be
    kept loaded within the limits; ``u`` unchanged)."""
    status = 0
    for a in range(u.shape[1]):
        S, Q = _magnitudes(u, a)
        if _shaft_fits(u, c, P, 1.0, margin, mean_limit, peak, rms, a, S, Q):
            continue
        lo = -1.0
        for j in range(1, 33):
            sj = 1.0 - j / 32.0
            if _shaft_fits(u, c, P, sj, margin, mean_limit, peak, rms, a, S, Q):
                lo = sj
                break
        if lo < 0.0:
            return -1
        hi = lo + 1.0 / 32.0
        for _ in range(50):
            sm = 0.5 * (lo + hi)
            if _shaft_fits(u, c, P, sm, margin, mean_limit, peak, rms, a, S, Q):
                lo = sm
            else:
                hi = sm
        if lo < 1.0:
            for k in range(u.shape[0]):
                u[k, a] *= lo
            status = 1
    return status


@njit(cache=True, error_model="numpy")
def _shaft_room(S: float, Q: float, scale: float, mean_limit: float, peak: float,
                rms: float) -> float:
    """Largest mean [N m] the limits leave beside harmonics ``(S, Q)`` scaled by ``s``."""
    room = min(mean_limit, peak - scale * S,
               math.sqrt(max(rms * rms - scale * scale * 0.5 * Q, 0.0)))
    return max(room, 0.0)


@njit(cache=True, error_model="numpy")
def _shaft_best_effort(offset: np.ndarray, u: np.ndarray, c: np.ndarray, P: np.ndarray,
                       sign: float, margin: float, m0: float, mean_limit: float,
                       peak: float, rms: float) -> bool:
    """In place, when no scale of the harmonics lets the shaft rule's mean fit the
    limits (:func:`_scale_shaft` returned -1): per actuator the scale ``s`` of the
    harmonics that leaves the predicted shaft least unloaded, i.e. minimises
    ``v(s) = margin + sum_k |c_k + s P_k u_k| - room(s)`` with ``room(s)`` the largest
    mean the cavitation, peak and RMS limits leave beside them, over the scales whose
    room is at least ``m0`` (the scenario's offset): ``0 <= s <= min(1, (peak - m0) /
    S, sqrt(2 (rms^2 - m0^2) / Q))``. There ``v`` is convex (a sum of norms minus a
    minimum of concave functions); ternary search, 60 steps, and the upper end where
    that is within 1e-9 N m of the minimum. The mean is ``room(s)``. Where not even
    ``m0`` fits beside no harmonics, the harmonics are removed and the mean is ``m0``
    (the projection onto the limits then applies). This is :class:`QPAllocator`'s exact
    penalty on its shaft constraint's slack restricted to a scale of the command.
    Returns whether the harmonics were scaled."""
    active = False
    m0 = min(m0, mean_limit)
    for a in range(u.shape[1]):
        S, Q = _magnitudes(u, a)
        top = 1.0
        if S > 0.0:
            top = min(top, (peak - m0) / S)
        if Q > 0.0:
            top = min(top, math.sqrt(max(2.0 * (rms * rms - m0 * m0), 0.0) / Q))
        top = max(top, 0.0)
        lo, hi = 0.0, top
        for _ in range(60):
            s1 = lo + (hi - lo) / 3.0
            s2 = hi - (hi - lo) / 3.0
            v1 = _shaft_need(u, c, P, s1, margin, a) - _shaft_room(S, Q, s1, mean_limit,
                                                                  peak, rms)
            v2 = _shaft_need(u, c, P, s2, margin, a) - _shaft_room(S, Q, s2, mean_limit,
                                                                  peak, rms)
            if v1 < v2:
                hi = s2
            else:
                lo = s1
        sc = 0.5 * (lo + hi)
        vt = _shaft_need(u, c, P, top, margin, a) - _shaft_room(S, Q, top, mean_limit,
                                                               peak, rms)
        vs = _shaft_need(u, c, P, sc, margin, a) - _shaft_room(S, Q, sc, mean_limit,
                                                              peak, rms)
        if vt <= vs + 1e-9:
            sc = top
        if _scale_actuator(u, a, sc):
            active = True
        S, Q = _magnitudes(u, a)
        # strictly inside after rounding, as _scale_actuator leaves the harmonics
        mean = _shaft_room(S, Q, 1.0, mean_limit, peak, rms) * (1.0 - 1e-12)
        if mean < m0:
            mean = m0
        offset[a] = sign * mean
    if _project_inplace(offset, u, peak, rms):
        active = True
    return active


def project_to_limits(offset: np.ndarray, u: np.ndarray, peak: float,
                      rms: float) -> tuple[np.ndarray, bool]:
    """Scale the harmonic phasors so that the worst-case peak and the RMS fit the limits.

    Worst-case peak per actuator: ``|offset| + sum_k |u_k| <= peak`` [N m]; RMS:
    ``sqrt(offset^2 + sum_k |u_k|^2 / 2) <= rms`` [N m]. The offset is kept, the dynamic
    part scaled down uniformly (this is the anti-windup: the adapted weights never ask for
    more than the actuator can give, so nothing accumulates behind a clip).

    Parameters
    ----------
    offset : np.ndarray
        Mean torque per actuator [N m], shape (n_a,).
    u : np.ndarray
        Complex torque phasors [N m], shape (m, n_a) (not modified).
    peak, rms : float
        Peak and RMS torque limits [N m].

    Returns
    -------
    u : np.ndarray
        Projected phasors [N m], shape (m, n_a).
    active : bool
        True if a limit was active (scaling applied).
    """
    u = np.array(u, dtype=complex, copy=True)
    active = _project_inplace(np.asarray(offset, dtype=float), u, float(peak), float(rms))
    return u, bool(active)


def check_measurement(measurement: Any, n_sensors: int, t: float, who: str) -> np.ndarray:
    """Measurement as a float array of shape (n_sensors,) (too few entries: ValueError).
    Non-finite values pass through: the controllers screen each sample and do not use
    a bad one (:meth:`HarmonicControllerBase.step`).

    A float64 array of exactly that shape is used as it is (no copy; the controllers
    read it within the sample and keep no reference to it)."""
    if type(measurement) is np.ndarray and measurement.dtype == np.float64 \
            and measurement.shape == (n_sensors,):
        y = measurement
    else:
        y = np.asarray(measurement, dtype=float).reshape(-1)
        if y.shape[0] < n_sensors:
            raise ValueError(f"{who}.step: measurement has {y.shape[0]} entries, "
                             f"expected n_sensors = {n_sensors}")
        y = y[:n_sensors]
    return y


def zoh_factor(frequency_hz: np.ndarray, sample_rate_hz: float) -> np.ndarray:
    """Frequency response of the zero-order hold plus the half-sample it adds [-]:
    ``e^{-i w Ts/2} sinc(w Ts/2)``, shape of ``frequency_hz``.

    The controller's command is held over each sample, so a continuous-time model of
    the plant (``force_per_torque()``) seen from the sampled controller is multiplied by
    this factor (measurement at the sample instant, command held after it).
    """
    f = np.asarray(frequency_hz, dtype=float)

    def factor() -> np.ndarray:
        x = np.pi * f / sample_rate_hz  # w Ts / 2
        return np.exp(-1j * x) * np.sinc(x / np.pi)

    # a loop asks for a few frequencies once per revolution
    return _ZOH_MEMO.get(array_key(f, float(sample_rate_hz)), factor)


_ZOH_MEMO = Memo(256)


def drive_sign(offset_nm: float) -> float:
    """Direction in which the pump shaft is kept loaded: the sign of the offset torque
    (the thesis's -1 N m: negative), +1 for a zero offset."""
    return -1.0 if offset_nm < 0 else 1.0


def cavitation_mean_torque_limit(plant_data: Any) -> float:
    """Largest |mean torque| [N m] the chambers allow before the low side reaches the
    vapour pressure, from ``plant_data``; ``inf`` when the plant does not publish it.

    A mean torque ``T0`` holds a mean pressure difference ``T0 / D`` across the pump
    (torque balance on the pump, eq 5.6 with steady shaft, D in m^3/rad); with both
    chambers precharged to ``p_s`` and equal volumes it raises one side and lowers the
    other by ``T0 / (2 D)``; the low side must stay above ``p_v`` (absolute):
    ``|T0| <= 2 D (p_s - p_v)``. Keys read: ``max_mean_torque_nm`` (used directly), or
    ``system_pressure`` [Pa], ``vapour_pressure`` [Pa] and ``pump_displacement``
    [m^3/rad].
    """
    if not plant_data:
        return math.inf
    if "max_mean_torque_nm" in plant_data:
        return float(plant_data["max_mean_torque_nm"])
    try:
        ps = float(plant_data["system_pressure"])
        pv = float(plant_data["vapour_pressure"])
        d = float(plant_data["pump_displacement"])
    except (KeyError, TypeError, ValueError):
        return math.inf
    lim = 2.0 * d * (ps - pv)
    return lim if lim > 0 else math.inf


_LEAST_UNLOADED = ("auto", "after_fallback", "always", "never")


class Supervisor:
    """Settings of the ride-through and re-engagement logic of the harmonic controllers.

    Bad samples (:meth:`HarmonicControllerBase.step`): a non-finite measurement; one
    whose distance from the last revolution's mean exceeds ``measurement_limit`` times
    the largest seen during the passive start (a spike or a wild sensor; a level that
    lasts ``accept_level_revolutions`` is accepted as real); a non-finite speed or one
    outside ``speed_range`` x nominal (a tachometer reading 0, or 10 x); a tachometer
    phase step of more than ``phase_jump_deg`` from the phase the speed predicts (a slip:
    absorbed by rotating the phasors). A bad sample is not used for estimation,
    adaptation or the residual; the command is held (bad measurement) or decays toward
    the offset with time constant ``decay_revolutions`` (bad speed or phase: the phase
    reference itself is in doubt).

    After a fallback (watchdog, non-finite command, solver failures) the controller
    commands the offset only; after ``recover_revolutions`` clean revolutions whose
    residual is within the watchdog ratio of the passive reference it re-identifies the
    secondary path (``n_a + 2`` probe states of ``probe_nm`` per harmonic, each held for
    ``settle_revolutions`` + ``measure_revolutions``, least squares for ``T_k`` and
    ``d_k`` from the per-revolution Fourier phasors: the sampled path, hold and delay
    included) and adapts again on it, at most ``max_reengagements`` times without the
    loop converging in between (or, ``method="online"``, adapts at once while it
    identifies the path).

    The last good states (``recheck``): whenever the engaged loop's residual is below
    ``converged_ratio`` times the passive start's, the controller keeps the path estimate
    it uses and its command phasors (one entry per distinct path, the ``max_candidates``
    most recent; within a path the entry follows the best recent revolution: a later one
    replaces it when its residual is within 3 dB of the entry's, aged by 5 % per
    revolution, so a slow drift is followed and a divergence, which grows faster, is not).
    After a fallback with such a state kept, the first re-engagement is a **re-check**: on
    the kept path, without identification, warm-started from the kept command. It holds
    when a revolution after the first (the switching transient) has a residual below
    ``trial_ratio`` times the watchdog's reference, and fails (a fallback) when none of
    ``trial_revolutions`` has; after ``max_trials`` failed re-checks in a row the next
    re-engagement re-identifies per ``method``. So a fault that ends -- a motor that
    works again, a sensor or actuator whose polarity is right again -- is found by the
    loop's own health once it has ended, not by the fault's kind (which a rig does not
    know), and a fault that lasts leads to a re-identified path. A probe measurement of
    the path around the offset-only point cannot serve as the check on the
    proof-of-concept EHA: at some harmonics it differs from the path at the controlled
    point by more than the gradient laws' 90 deg bound (the plant is not locally linear
    about the passive state), so the check is made at the operating point. With
    ``method="online"``, an identified estimate that matches a kept path (within
    ``match_phase_deg`` and a gain factor ``match_gain`` at every harmonic) once the loop
    has converged returns to that path, so the probe and its residual floor go away.
    A re-engagement counts against ``max_reengagements`` until the loop converges again.

    Parameters
    ----------
    reengage : bool
        Re-engage after a fallback (False: the fallback is final, as before).
    method : {"online", "probe"}
        How the path is re-identified: ``"online"`` switches the controller's
        :class:`SecondaryPath` to online identification (``online_method``, RLS by
        default) with the estimate in use as the prior and adapts at once, so the path
        is learnt at the operating point the control reaches (a nonlinear plant's
        response to a probe around the passive point can differ from it: on the
        proof-of-concept EHA at 25 Hz it does); ``"probe"`` measures it first from
        probe states around the offset-only point (below) and adapts on that.
    online_method : {"rls", "kalman"}
        Identification method of the online re-identification.
    online_probe_nm : float
        Probe of the online re-identification when the path has none [N m].
    online_forgetting : float
        RLS forgetting factor per update of the online re-identification [-] (0.9: a
        memory of about 10 revolutions, so a path changed by the fault is relearnt fast).
    reengage_gain_factor : float
        Each online re-engagement multiplies the adaptation gain (FxLMS step, HHC/QP
        relaxation) by this [-]: a slower adaptation leaves the identification time to
        correct the path before the error grows again (and widens the phase margin).
    recover_revolutions : int
        Clean revolutions required before re-identifying [rev].
    probe_nm : float
        Probe amplitude per harmonic [N m].
    settle_revolutions, measure_revolutions : int
        Per probe state: revolutions discarded while the plant settles, then averaged
        [rev].
    max_reengagements : int
        Re-engagements allowed without the loop converging in between [-].
    recheck : bool
        Keep the last good states and re-check them first after a fallback (above).
    converged_ratio : float
        Residual, as a fraction of the passive start's, below which the loop counts as
        converged and its state is kept [-] (power ratio; 0.1 = -10 dB).
    match_phase_deg, match_gain : float
        A measured path matches a kept one when at every harmonic the phase of
        ``sum T_meas conj(T_kept)`` is within ``match_phase_deg`` [deg] and the norm
        ratio within ``[1 / match_gain, match_gain]`` [-]. 45 deg is half the gradient
        laws' 90 deg bound, so a matched kept path is stable with margin where the
        measurement is right.
    max_candidates : int
        Distinct kept paths [-].
    trial_revolutions : int
        Revolutions a re-check is given to bring the residual below ``trial_ratio``
        times the reference [rev] (after the first, which holds the switching
        transient). 6: FxLMS at its default step removes about 1 - e^-1.5 of the error
        in 6 revolutions, so a re-check that straddles the end of a fault can still pass.
    trial_ratio : float
        Residual, as a fraction of the watchdog's reference, that a re-check must reach
        [-] (power ratio; 0.5 = -3 dB).
    max_trials : int
        Failed re-checks in a row before the path is re-identified [-].
    measurement_limit : float
        Plausible excursion as a multiple of the passive start's largest [-], or of the
        sensor's harmonic excursion at the controller's last update where that is larger
        (``sum_k |z_k|`` of the measured phasors: with several actuators the weighted
        optimum raises some sensors, e.g. an accelerometer near a node or a motor speed,
        far above their passive level).
    accept_level_revolutions : float
        Implausible-but-finite samples lasting this long are accepted as a new level [rev].
    speed_range : tuple[float, float]
        Plausible |speed| as fractions of nominal [-].
    phase_jump_deg : float
        Tachometer phase step that counts as a slip [deg].
    decay_revolutions : float
        Time constant of the command's decay during a bad speed/phase [rev].
    max_bad_fraction : float
        A revolution with more bad samples than this fraction is not used by the
        watchdog or the block update [-].
    least_unloaded : {"auto", "after_fallback", "always", "never"}
        The shaft rule of FxLMS / HHC (``offset="shaft"``) where no scale of the
        harmonics keeps the predicted pump shaft loaded within the limits: the command
        rule (``"never"``: mean ``margin + sum_k |u_k|``, harmonics scaled to fit) or the
        scale that leaves the shaft least unloaded, with the mean the room the limits
        leave beside it (:func:`_shaft_best_effort`, :class:`QPAllocator`'s penalty on
        its shaft constraint's slack restricted to a scale), from the start
        (``"always"``) or from the first re-engagement after a fallback
        (``"after_fallback"``). ``"auto"`` (default): the law's ``least_unloaded_auto``,
        ``"always"`` for FxLMS, ``"after_fallback"`` for HHC. Reason (proof-of-concept
        EHA at 25 Hz, issue 15; docs/performance.md, 2026-12-17 night): after a fallback
        the free-play shaft chatters and the command rule's mean takes the RMS room the
        harmonics need (the QP's converged command has sum_k |u_k| = 2.9 N m beside a
        1.7 N m mean; the command rule allows 1.7 N m of harmonics at 2.0 N m), so FxLMS
        and HHC stayed near 1 dB after re-engaging with a +36 deg path error; with the
        least-unloaded rule 43-47 dB. FxLMS from a fresh start with -36 deg alternates
        between the two branches every revolution under the command rule (17.9 dB) and
        converges with the least-unloaded one (52.6 dB); HHC from a fresh start
        converges to the plant's periodic state with the command rule (102 dB, exact
        path) and to a ~47 dB non-periodic one with the least-unloaded rule.
    """

    def __init__(self, reengage: bool = True, method: str = "online",
                 online_method: str = "rls", online_probe_nm: float = 0.01,
                 reengage_gain_factor: float = 0.5, online_forgetting: float = 0.9,
                 recover_revolutions: int = 3,
                 probe_nm: float = 0.2, settle_revolutions: int = 1,
                 measure_revolutions: int = 1, max_reengagements: int = 5,
                 measurement_limit: float = 4.0, accept_level_revolutions: float = 2.0,
                 speed_range: tuple[float, float] = (0.3, 3.0), phase_jump_deg: float = 20.0,
                 decay_revolutions: float = 1.0, max_bad_fraction: float = 0.2,
                 recheck: bool = True, converged_ratio: float = 0.1,
                 match_phase_deg: float = 45.0, match_gain: float = 2.0,
                 max_candidates: int = 3, trial_revolutions: int = 6,
                 trial_ratio: float = 0.5, max_trials: int = 3,
                 least_unloaded: str = "auto") -> None:
        self.reengage = check_bool("Supervisor.reengage", reengage)
        if not isinstance(method, str) or method not in ("online", "probe"):
            raise ValueError(f"Supervisor.method = {method!r} - 'online' or 'probe'")
        self.method = method
        if not isinstance(online_method, str) or online_method not in ("rls", "kalman"):
            raise ValueError(f"Supervisor.online_method = {online_method!r} - 'rls' or "
                             "'kalman'")
        self.online_method = online_method
        self.online_probe_nm = check_value("Supervisor.online_probe_nm", online_probe_nm,
                                           "N m")
        self.online_forgetting = check_value("Supervisor.online_forgetting",
                                             online_forgetting, "-", "unit_interval")
        self.reengage_gain_factor = check_value("Supervisor.reengage_gain_factor",
                                                reengage_gain_factor, "-", "unit_interval")
        self.recover_revolutions = check_int("Supervisor.recover_revolutions",
                                             recover_revolutions, "rev", 1)
        self.probe_nm = check_value("Supervisor.probe_nm", probe_nm, "N m")
        self.settle_revolutions = check_int("Supervisor.settle_revolutions",
                                            settle_revolutions, "rev", 0)
        self.measure_revolutions = check_int("Supervisor.measure_revolutions",
                                             measure_revolutions, "rev", 1)
        self.max_reengagements = check_int("Supervisor.max_reengagements", max_reengagements,
                                           "-", 0)
        self.measurement_limit = check_value("Supervisor.measurement_limit",
                                             measurement_limit, "-")
        if self.measurement_limit <= 1.0:
            raise ValueError(f"Supervisor.measurement_limit = {measurement_limit} [-] must be "
                             "> 1 (the passive start itself would be implausible)")
        self.accept_level_revolutions = check_value("Supervisor.accept_level_revolutions",
                                                    accept_level_revolutions, "rev")
        if isinstance(speed_range, (str, bytes)) or len(speed_range) != 2:
            raise ValueError(f"Supervisor.speed_range = {speed_range!r} [-]: (low, high)")
        lo = check_value("Supervisor.speed_range[0]", speed_range[0], "-")
        hi = check_value("Supervisor.speed_range[1]", speed_range[1], "-")
        if not lo < 1.0 < hi:
            raise ValueError(f"Supervisor.speed_range = {speed_range!r} [-] must bracket 1")
        self.speed_range = (lo, hi)
        self.phase_jump_deg = check_value("Supervisor.phase_jump_deg", phase_jump_deg, "deg")
        self.decay_revolutions = check_value("Supervisor.decay_revolutions",
                                             decay_revolutions, "rev")
        self.max_bad_fraction = check_value("Supervisor.max_bad_fraction", max_bad_fraction,
                                            "-", "unit_interval")
        self.recheck = check_bool("Supervisor.recheck", recheck)
        self.converged_ratio = check_value("Supervisor.converged_ratio", converged_ratio,
                                           "-", "unit_interval")
        self.match_phase_deg = check_value("Supervisor.match_phase_deg", match_phase_deg,
                                           "deg")
        if self.match_phase_deg >= 90.0:
            raise ValueError(f"Supervisor.match_phase_deg = {match_phase_deg} [deg] must be "
                             "< 90 (the gradient laws' stability bound)")
        self.match_gain = check_value("Supervisor.match_gain", match_gain, "-")
        if self.match_gain <= 1.0:
            raise ValueError(f"Supervisor.match_gain = {match_gain} [-] must be > 1")
        self.max_candidates = check_int("Supervisor.max_candidates", max_candidates, "-", 1)
        self.trial_revolutions = check_int("Supervisor.trial_revolutions", trial_revolutions,
                                           "rev", 1)
        self.trial_ratio = check_value("Supervisor.trial_ratio", trial_ratio, "-",
                                       "unit_interval")
        self.max_trials = check_int("Supervisor.max_trials", max_trials, "-", 0)
        if not isinstance(least_unloaded, str) or least_unloaded not in _LEAST_UNLOADED:
            raise ValueError(f"Supervisor.least_unloaded = {least_unloaded!r}: one of "
                             f"{_LEAST_UNLOADED}")
        self.least_unloaded = least_unloaded


class HarmonicControllerBase:
    """Shared machinery of FxLMS, HHC and QPAllocator (private).

    Owns the command ``offset + sum_k Re{u_k e^{i k phi}}`` (``self.u`` phasors (m, n_a)
    [N m]), the limits (worst-case peak and RMS projection = anti-windup, then a hard
    clip), the revolution clock, the per-revolution residual (variance of each sensor
    over the revolution) and the divergence watchdog with its offset-only fallback.
    Subclasses implement ``_adapt(t, phase, speed, y, x)`` (per sample) and
    ``_on_revolution(t, speed)``.

    What the limits bound: the peak ``|command| <= torque_limit_nm`` at every sample
    (the worst-case projection, then the clip in ``_command``); and the *phasor* RMS
    ``sqrt(offset^2 + sum_k |u_k|^2 / 2) <= rms_torque_limit_nm`` at every sample. The
    phasor RMS is the RMS of the commanded waveform over any whole number of revolutions
    in which the phasors stand still (HHC and the QP hold them between updates). FxLMS
    moves them at every sample, and a phasor that turns by ``nu`` cycles per revolution
    is a component at order ``k + nu``: over a window shorter than the beat period of two
    such components (``1 / |k + nu - j - nu'|`` revolutions) their cross term need not
    average out, so the sampled RMS of the waveform over that window can exceed the
    phasor RMS, and over longer windows the excess averages out (two different
    frequencies have a zero-mean product). The RMS limit is the motor's continuous
    (thermal) rating (:class:`acsr.ControllerInfo`), whose window is the winding's
    thermal time constant (seconds or more, assumed), far longer than those beats.
    """

    name = "harmonic"
    #: what ``Supervisor(least_unloaded="auto")`` means for this law
    least_unloaded_auto = "after_fallback"

    def __init__(self, secondary_path: Any = None, offset: str = "fixed",
                 offset_margin_nm: float = 0.3, start_revolutions: float = 2.0,
                 watchdog_patience: int = 4, watchdog_ratio: float = 2.0) -> None:
        from controllers.secondary_path import SecondaryPath

        if not isinstance(offset, str) or offset not in ("fixed", "managed", "shaft"):
            raise ValueError(f"{type(self).__name__}.offset = {offset!r}: 'fixed', 'managed' "
                             "or 'shaft'")
        self.offset_mode = offset
        self.offset_margin_nm = check_value(f"{type(self).__name__}.offset_margin_nm",
                                            offset_margin_nm, "N m", "nonnegative")
        self.start_revolutions = check_value(f"{type(self).__name__}.start_revolutions",
                                             start_revolutions, "rev", "nonnegative")
        if secondary_path is None:
            secondary_path = SecondaryPath()
        elif not isinstance(secondary_path, SecondaryPath):
            secondary_path = SecondaryPath(secondary_path)
        self.secondary_path = secondary_path
        who = type(self).__name__
        self.watchdog = DivergenceWatchdog(
            check_int(f"{who}.watchdog_patience", watchdog_patience, "-", 1),
            check_value(f"{who}.watchdog_ratio", watchdog_ratio, "-"))
        self.info: ControllerInfo | None = None
        self.supervisor = Supervisor()

    # -------------------------------------------------------------- contract
    def reset(self, info: ControllerInfo) -> None:
        """Bind to ``info`` (sample rate, harmonics, channels, limits, model)."""
        if not isinstance(info, ControllerInfo):
            raise ValueError(f"{type(self).__name__}.reset: info must be an acsr.ControllerInfo, "
                             f"got {type(info).__name__}")
        self.info = info
        self.gain_scale = 1.0  # adaptation gain factor (lowered by each re-engagement)
        self.orders = np.asarray(info.harmonics, dtype=float)
        m, na, ns = len(self.orders), info.n_actuators, info.n_sensors
        self.n_a, self.n_s = na, ns
        self.fs = info.sample_rate_hz
        self.u = np.zeros((m, na), complex)
        self.sign = drive_sign(info.offset_torque_nm)
        self.mean_limit = float(min(cavitation_mean_torque_limit(info.plant_data),
                                    info.torque_limit_nm))
        self.offset = np.full(na, info.offset_torque_nm, dtype=float)
        self._reset_shaft_rule()
        self.secondary_path.reset(info)
        self.watchdog.reset()
        self.clock = PhaseClock()
        self.fallback = False
        self.fallback_reason = ""
        self.limit_active = False
        self.clip_count = 0
        self._sum = np.zeros(ns)
        self._sum2 = np.zeros(ns)
        # per-sensor weights of the residual (the objective's, MIMO: sensors that only
        # enter constraints, e.g. strokes in metres beside accelerations, weigh 0)
        pw = (info.plant_data or {}).get("sensor_weights")
        self.residual_weights = (np.ones(ns) if pw is None or len(pw) != ns
                                 else np.asarray(pw, float))
        self._count = 0
        self.residual = 0.0  # 0 until the first whole revolution (see residual_history)
        self.last_mean: np.ndarray | None = None
        self.residual_history: list[float] = []
        self.t = 0.0
        self._update_offset()
        self._reset_algorithm()
        self._reset_supervision()

    def step(self, t: float, rotor_phase: float, rotor_speed: float,
             measurement: np.ndarray) -> np.ndarray:
        """One sample: measurement -> command [N m], shape (n_actuators,)."""
        if self.info is None:
            raise RuntimeError(f"{type(self).__name__}.step called before reset(info)")
        y = check_measurement(measurement, self.n_s, t, type(self).__name__)
        self.t = t
        good, rotor_speed = self._screen(t, rotor_phase, rotor_speed, y)
        if not good:
            return self._ride_through(t, rotor_phase)
        new_rev = self.clock.update(rotor_phase)
        if self._sup_state != "engaged":
            return self._supervise(t, rotor_phase, rotor_speed, y, new_rev)
        if self.n_s == 1:
            v = y[0]
            self._sum[0] += v
            self._sum2[0] += v * v
        else:
            self._sum += y
            self._sum2 += y * y
        self._count += 1
        self._observe(rotor_phase, y)
        if new_rev:
            self._revolution(t, rotor_speed, y)
        return self._finish_sample(t, rotor_phase, rotor_speed, y)

    def _revolution(self, t: float, rotor_speed: float, y: np.ndarray) -> None:
        """:meth:`step` at a sample that completes a revolution, engaged, after the
        estimator's step: the revolution's residual and mean, the watchdog, the
        supervisor's checks and the controller's once-per-revolution update."""
        n = max(self._count, 1)
        if self.n_s == 1:  # the same arithmetic on scalars (the same bits)
            m0 = float(self._sum[0]) / n
            v0 = float(self._sum2[0]) / n - m0 * m0
            # (as np.maximum(v, 0.0): NaN kept, -0.0 -> 0.0)
            self.residual = (v0 if v0 > 0.0 or v0 != v0 else 0.0) \
                * float(self.residual_weights[0])
        else:
            var = self._sum2 / n - (self._sum / n) ** 2
            self.residual = float(np.sum(np.maximum(var, 0.0) * self.residual_weights))
        self.last_mean = self._sum / n
        self.residual_history.append(self.residual)
        self._sum[:] = 0.0
        self._sum2[:] = 0.0
        self._count = 0
        rev_ok = self._rev_bad <= self.supervisor.max_bad_fraction * max(n, 1)
        self._rev_bad = 0
        if not self.fallback and rev_ok:
            if self.clock.revolutions < self.start_revolutions + 1.0 - 1e-9:
                self.watchdog.reference_residual(self.residual)
                self._start_reference = self.watchdog.reference
                self._note_reference(y)
            elif self.watchdog.observe(self.residual, f"t = {t:.4f} s"):
                self._enter_fallback(self.watchdog.reason)
            if not self.fallback:
                self._restore_gain()
                self._trial_revolution()
            if not self.fallback:
                self._recheck_online_path(rotor_speed)
                self._note_good_state(rotor_speed)
                self._update_shaft_prediction(rotor_speed)
                u_before, n_before = self.u.copy(), getattr(self, "n_updates", 0)
                self._on_revolution(t, rotor_speed)
                if self.n_a > 1 and getattr(self, "n_updates", 0) > n_before:
                    self._follow_reference(rotor_speed, u_before)

    def _finish_sample(self, t: float, rotor_phase: float, rotor_speed: float,
                       y: np.ndarray) -> np.ndarray:
        """:meth:`step`'s end for an engaged sample: the adaptation step (from
        ``start_revolutions`` on, not in the fallback), then the command [N m]."""
        if not self.fallback and self.clock.revolutions >= self.start_revolutions:
            self._adapt(t, rotor_phase, rotor_speed, y)
        return self._command(rotor_phase)

    # -------------------------------------------------------------- helpers
    def _enter_fallback(self, reason: str) -> None:
        self._trial = None
        self.fallback = True
        self.fallback_reason = f"divergence detected, offset-only fallback: {reason}"
        self.u[:] = 0.0
        self.offset[:] = self.info.offset_torque_nm
        self._shaft_c = self._shaft_P = None  # the command rule until a new prediction
        self._on_fallback()
        self._event("fallback", self.fallback_reason)
        self._sup_state = "fallback"
        self._healthy_revs = 0
        self._fallback_level = 0.0
        self._last_fallback_res = 0.0

    # -------------------------------------------------------------- supervision
    def _reset_supervision(self) -> None:
        sup = self.supervisor
        self._events: list[dict[str, Any]] = []
        self._sup_state = "engaged"
        self._healthy_revs = 0
        self.n_reengagements = 0
        self.bad_samples = 0
        self._bad_run = 0  # consecutive bad samples
        self._bad_kind = ""
        self._rev_bad = 0  # bad samples in the current revolution
        self._last_phase: float | None = None
        self._last_speed = 2.0 * math.pi * self.info.nominal_frequency_hz
        self._y_ref = np.full(self.n_s, math.inf)  # plausible |y - mean| per sensor
        self._y_ref_floor = self._y_ref.copy()  # its passive (or accepted) part
        self._pred_level = np.zeros(self.n_s)  # predicted sum_k |z_k| at the last update
        self._y_ref_seen = np.zeros(self.n_s)
        self._decay = math.exp(-1.0 / (sup.decay_revolutions * self.fs
                                       / self.info.nominal_frequency_hz))
        self._ident: dict[str, Any] | None = None
        self._start_reference: float | None = None
        self._candidates: list[dict[str, Any]] = []  # last good states, newest first
        self._attempts = 0  # re-engagements since the loop last converged
        self._path_epoch = 0  # incremented whenever the path estimate is replaced
        self._trial: dict[str, Any] | None = None  # re-check of a kept state under way
        self._failed_trials = 0  # consecutive failed re-checks
        # the shaft rule's branch where no scale loads the shaft (Supervisor.least_unloaded)
        self.least_unloaded_mode = (self.least_unloaded_auto if sup.least_unloaded == "auto"
                                    else sup.least_unloaded)
        self._least_unloaded = self.least_unloaded_mode == "always"

    # -------------------------------------------------------------- last good states
    def _control_phasors(self) -> np.ndarray:
        """The command phasors without an identification probe [N m], (m, n_a)."""
        return np.array(getattr(self, "u_ctrl", self.u), dtype=complex, copy=True)

    def _path_of(self, state: dict[str, Any], rotor_speed: float | None) -> np.ndarray:
        """``model_matrix`` of a kept path state (see :meth:`SecondaryPath.state`)."""
        sp = self.secondary_path
        now = sp.state()
        try:
            sp.restore(state)
            return self.model_matrix(rotor_speed)
        finally:
            sp.restore(now)

    def _compare_paths(self, T: np.ndarray, ref: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Per harmonic: phase of ``sum T conj(ref)`` [deg] and ``|T| / |ref|`` (Frobenius
        norms) [-] of two paths of shape (m, n_s, n_a)."""
        with np.errstate(all="ignore"):
            dphi = np.degrees(np.angle(np.sum(T * np.conj(ref), axis=(1, 2))))
            gain = np.linalg.norm(T, axis=(1, 2)) / np.linalg.norm(ref, axis=(1, 2))
        return dphi, gain

    def _matches(self, T: np.ndarray, ref: np.ndarray) -> bool:
        sup = self.supervisor
        dphi, gain = self._compare_paths(T, ref)
        return bool(np.all(np.abs(dphi) <= sup.match_phase_deg)
                    and np.all((gain >= 1.0 / sup.match_gain) & (gain <= sup.match_gain)))

    def _note_good_state(self, rotor_speed: float) -> None:
        """An engaged revolution: if the residual is below ``converged_ratio`` of the
        passive start's, keep (path, command) as a last good state. One entry per
        distinct path (the newest first); an entry is replaced by a later revolution of
        the same path whose residual is within 3 dB of the entry's, the entry's residual
        aged by 5 % per revolution (so the kept command follows a slow drift, but not a
        divergence, which grows faster)."""
        sup = self.supervisor
        for c in self._candidates:
            c["residual"] *= 1.05
        ref = self._start_reference
        if not sup.recheck or ref is None or not self.residual < sup.converged_ratio * ref:
            return
        self._attempts = 0
        c0 = self._candidates[0] if self._candidates else None
        if c0 is not None and c0["epoch"] == self._path_epoch \
                and self.residual > 2.0 * c0["residual"]:
            return  # the same path as the newest entry, and no better than it
        same = c0 is not None and c0["epoch"] == self._path_epoch
        # the same fixed path needs no new evaluation (it is only compared with others)
        T = c0["T"] if same and not self.secondary_path.online else \
            self.model_matrix(rotor_speed)
        new = {"path": self.secondary_path.state(), "T": T, "u": self._control_phasors(),
               "offset": self.offset.copy(), "residual": self.residual,
               "gain_scale": self.gain_scale, "t": self.t, "epoch": self._path_epoch}
        if same:
            self._candidates[0] = new
            return
        for i, c in enumerate(self._candidates):
            if self._matches(T, c["T"]):
                if self.residual <= 2.0 * c["residual"]:
                    self._candidates[i] = new
                if i:
                    self._candidates.insert(0, self._candidates.pop(i))
                return
        self._candidates.insert(0, new)
        del self._candidates[sup.max_candidates:]
        self._event("good_state_kept", f"residual {self.residual:.4g} below "
                    f"{sup.converged_ratio} x the passive start's; {len(self._candidates)} "
                    "path(s) kept")

    def events(self) -> list[dict[str, Any]]:
        """Fault detections, fallbacks, re-identifications and re-engagements since
        ``reset``, each ``{"t": s, "event": name, "detail": text}`` in time order."""
        return [dict(e) for e in self._events]

    def _event(self, name: str, detail: str = "", **extra: Any) -> None:
        self._events.append({"t": float(self.t), "event": name, "detail": detail, **extra})

    def _note_reference(self, y: np.ndarray) -> None:
        """End of a passive-start revolution: the plausible measurement excursion per
        sensor is ``measurement_limit`` times the largest seen so far."""
        self._y_ref = self.supervisor.measurement_limit * np.maximum(self._y_ref_seen, 1e-300)
        self._y_ref_floor = self._y_ref.copy()

    def _follow_reference(self, rotor_speed: float, u_before: np.ndarray) -> None:
        """At an update: the plausible excursion per sensor until the next update is
        the larger of the passive (or accepted) reference and ``measurement_limit``
        times the sensor's harmonic excursion ``sum_k |z_k|``: measured at this update,
        predicted for the new command (``z + T (u - u_before)``, the controller's own
        model) and predicted at the previous update (the measured phasors lag the
        command by the estimator's settling), whichever is largest. A sensor the
        controller lowers keeps the passive reference, so a glitch is judged as before."""
        z = getattr(self, "z", None)
        if not isinstance(z, np.ndarray) or z.shape != (len(self.orders), self.n_s):
            return
        exc = np.abs(z).sum(axis=0)
        pred = exc
        if u_before.shape == self.u.shape:
            T = self.model_matrix(rotor_speed)
            if T.shape == (len(self.orders), self.n_s, self.n_a):
                pred = np.abs(z + np.einsum("ksa,ka->ks", T, self.u - u_before)).sum(axis=0)
        if not (np.isfinite(exc).all() and np.isfinite(pred).all()):
            return
        level = np.maximum(np.maximum(exc, pred), self._pred_level)
        self._pred_level = pred
        self._y_ref = np.maximum(self._y_ref_floor,
                                 self.supervisor.measurement_limit * level)

    def _screen(self, t: float, phase: float, speed: float, y: np.ndarray
                ) -> tuple[bool, float]:
        """Is this sample usable? Non-finite or implausible measurement, non-finite or
        implausible speed (outside ``speed_range`` of nominal, e.g. 0), or a tachometer
        phase jump are bad; returns ``(good, speed to use)``."""
        sup = self.supervisor
        w_nom = 2.0 * math.pi * self.info.nominal_frequency_hz
        kind = ""
        w = abs(speed) if math.isfinite(speed) else math.nan
        if not (sup.speed_range[0] * w_nom <= w <= sup.speed_range[1] * w_nom):
            kind = "speed"
        elif not math.isfinite(phase):
            kind = "phase"
        if not kind:
            last = self._last_phase
            self._last_phase = phase
            if last is not None:
                expect = last + self._last_speed / self.fs
                jump = (phase - expect + math.pi) % TWO_PI - math.pi
                if abs(jump) > math.radians(sup.phase_jump_deg):
                    self._absorb_phase_jump(jump)
            self._last_speed = w
        one = y.shape[0] == 1  # one sensor: the same tests on scalars (the same bits)
        ok_y = math.isfinite(float(y[0]) if one else float(y.sum()))
        if ok_y and self.last_mean is not None and kind == "":
            if one:
                d0 = abs(float(y[0]) - float(self.last_mean[0]))
                dev = None
            else:
                dev = np.abs(y - self.last_mean)
            if self.clock.revolutions < self.start_revolutions + 1.0 - 1e-9:
                if dev is not None:
                    np.maximum(self._y_ref_seen, dev, out=self._y_ref_seen)
                elif d0 > self._y_ref_seen[0] or d0 != d0:  # np.maximum's (NaN kept)
                    self._y_ref_seen[0] = d0
            elif (d0 > self._y_ref[0]) if dev is None else np.any(dev > self._y_ref):
                if dev is None:
                    dev = np.abs(y - self.last_mean)
                ok_y = False
                if self._bad_kind == "implausible measurement" and \
                        self._bad_run > sup.accept_level_revolutions * self.fs * TWO_PI / w:
                    # a lasting new level, not a glitch: accept it
                    self._y_ref = sup.measurement_limit * dev
                    self._y_ref_floor = np.maximum(self._y_ref_floor, self._y_ref)
                    self._event("measurement_level_accepted",
                                f"|y - mean| = {dev.tolist()} for "
                                f"{sup.accept_level_revolutions} revolutions")
                    ok_y = True
                else:
                    kind = kind or "implausible measurement"
        if not ok_y and not kind:
            kind = "non-finite measurement"
        if not kind:
            if self._bad_run:
                self._event("bad_samples_end", f"{self._bad_run} {self._bad_kind} sample(s)",
                            samples=self._bad_run)
                self._bad_run = 0
                self._bad_kind = ""
            return True, w
        if self._bad_run == 0 or kind != self._bad_kind:
            self._event("bad_samples_start", kind)
        self._bad_run += 1
        self._bad_kind = kind
        self.bad_samples += 1
        self._rev_bad += 1
        return False, self._last_speed

    def _absorb_phase_jump(self, jump: float) -> None:
        """A tachometer phase step that the rotor cannot make (more than
        ``phase_jump_deg`` away from the phase the last speed predicts): rotate the held
        phasors into the new phase frame so the physical command is unchanged
        (``u_k <- u_k e^{-i k jump}``) and restart the harmonic estimator."""
        rot = np.exp(-1j * self.orders * jump)[:, None]
        self.u *= rot
        for name in ("u_ctrl",):
            arr = getattr(self, name, None)
            if isinstance(arr, np.ndarray) and arr.shape == self.u.shape:
                arr *= rot
        est = getattr(self, "estimator", None)
        if est is not None and hasattr(est, "reset"):
            est.reset(self.info)
        self._event("tach_phase_jump", f"{math.degrees(jump):.1f} deg; phasors rotated",
                    jump_deg=math.degrees(jump))

    def _ride_through(self, t: float, phase: float) -> np.ndarray:
        """A bad sample: nothing is learnt from it. With a bad speed/phase the harmonic
        command decays toward the offset (time constant ``decay_revolutions``); with a bad
        measurement it is held."""
        if self._bad_kind in ("speed", "phase"):
            self.u *= self._decay
            if hasattr(self, "u_ctrl") and isinstance(self.u_ctrl, np.ndarray):
                self.u_ctrl *= self._decay
            self._last_phase = None  # no jump test on the first good sample after it
            if not math.isfinite(phase):
                phase = 0.0
        elif self.clock.update(phase):  # keep counting revolutions; drop the partial one
            self._sum[:] = 0.0
            self._sum2[:] = 0.0
            self._count = 0
            self._rev_bad = 0
        if self._ident is not None:
            self._ident = None
            self._sup_state = "fallback"
            self._healthy_revs = 0
            self.u[:] = 0.0
            self._event("reidentification_aborted", "bad samples")
        return self._command(phase)

    def _supervise(self, t: float, phase: float, speed: float, y: np.ndarray,
                   new_rev: bool) -> np.ndarray:
        """Fallback and re-engagement (:class:`Supervisor`): offset-only command until
        ``recover_revolutions`` healthy revolutions, then a re-check of the last good
        state (when one is kept), else a re-identification of the secondary path (probe
        states, or online) and adaptation again on it."""
        sup = self.supervisor
        if self.n_s == 1:
            self._sum[0] += y[0]
            self._sum2[0] += y[0] * y[0]
        else:
            self._sum += y
            self._sum2 += y * y
        self._count += 1
        if self._ident is not None:
            self._ident_accumulate(phase, y)
        if new_rev:
            n = max(self._count, 1)
            var = self._sum2 / n - (self._sum / n) ** 2
            self.residual = float(np.sum(np.maximum(var, 0.0)))
            self.last_mean = self._sum / n
            self.residual_history.append(self.residual)
            self._sum[:] = 0.0
            self._sum2[:] = 0.0
            self._count = 0
            clean = self._rev_bad == 0
            self._rev_bad = 0
            if self._ident is not None:
                self._ident_revolution(t, speed)
            elif self._sup_state == "fallback":
                # healthy: clean and not worse than the passive reference, or steady at
                # the offset-only level (a nonlinear plant may settle in another state
                # after a fault: the proof-of-concept EHA does after a dead motor)
                ref = max(self.watchdog.reference or math.inf, self._last_fallback_res)
                healthy = clean and self.residual <= self.watchdog.ratio * ref
                self._last_fallback_res = self.residual if math.isfinite(self.residual) \
                    else 0.0
                self._healthy_revs = self._healthy_revs + 1 if healthy else 0
                self._fallback_level = (max(self._fallback_level, self.residual)
                                        if healthy and self._healthy_revs > 1 else 0.0)
                if (sup.reengage and self._healthy_revs >= sup.recover_revolutions):
                    if self._attempts >= sup.max_reengagements:
                        self._sup_state = "abandoned"
                        self._event("reengagement_abandoned",
                                    f"{self._attempts} re-engagements without converging")
                    elif sup.recheck and self._candidates and \
                            self._failed_trials < sup.max_trials:
                        self._trial_begin(t, self._candidates[0])
                    elif sup.method == "probe":
                        self._ident_begin(t)
                    else:
                        self._online_begin(t, speed)
        return self._command(phase)

    def _trial_begin(self, t: float, cand: dict[str, Any]) -> None:
        """Re-check a kept good state: re-engage on its path (no identification),
        warm-started from its command; :meth:`_trial_revolution` judges it."""
        self.secondary_path.restore(cand["path"])
        self.gain_scale = cand["gain_scale"]
        self._reengage(t, f"on the path kept at t = {cand['t']:.3f} s, warm-started from "
                          "its command (re-check)")
        self._set_command(cand["u"], cand["offset"])
        self._trial = {"revs": 0, "t": cand["t"]}

    def _trial_revolution(self) -> None:
        """One engaged revolution of a re-check: passed once a revolution after the
        first (the switching transient) has a residual below ``trial_ratio`` times the
        watchdog's reference; failed (fallback) if none of ``trial_revolutions`` has."""
        tr = self._trial
        if tr is None:
            return
        sup = self.supervisor
        tr["revs"] += 1
        ref = self.watchdog.reference or math.inf
        if tr["revs"] >= 2 and self.residual < sup.trial_ratio * ref:
            self._trial = None
            self._failed_trials = 0
            self._event("secondary_path_rechecked", f"the path kept at t = {tr['t']:.3f} s "
                        f"holds: residual {self.residual:.4g} below {sup.trial_ratio} x the "
                        f"reference {ref:.4g} after {tr['revs']} revolutions")
        elif tr["revs"] >= 1 + sup.trial_revolutions:
            self._failed_trials += 1
            self._enter_fallback(f"re-check of the path kept at t = {tr['t']:.3f} s failed: "
                                 f"residual {self.residual:.4g} not below {sup.trial_ratio} "
                                 f"x the reference {ref:.4g} within {sup.trial_revolutions} "
                                 "revolutions")

    def _online_begin(self, t: float, speed: float) -> None:
        """Re-engage with online identification (closed loop, at the operating point the
        control reaches) from the estimate in use as the prior."""
        sp = self.secondary_path
        prior = self.model_matrix(speed)
        sp.begin_online_identification(prior, self.info, self.supervisor.online_method)
        sp.forgetting = min(sp.forgetting, self.supervisor.online_forgetting)
        if sp.probe_nm == 0.0:
            sp.probe_nm = self.supervisor.online_probe_nm
        self.gain_scale *= self.supervisor.reengage_gain_factor
        self._event("reidentification_start", f"online ({sp.identify}, probe {sp.probe_nm} "
                    f"N m) from the estimate in use; adaptation gain x{self.gain_scale:.3g}")
        self._reengage(t)

    def _set_command(self, u: np.ndarray, offset: np.ndarray) -> None:
        """Command phasors and mean from a kept state, within the limits."""
        self.u[:] = u
        if hasattr(self, "u_ctrl"):
            self.u_ctrl = self.u.copy()
        self.offset[:] = offset
        self._enforce_limits()
        if hasattr(self, "u_ctrl"):
            self.u_ctrl = self.u.copy()

    def _recheck_online_path(self, rotor_speed: float) -> None:
        """Engaged with online identification and converged: if the identified path
        matches a kept one, return to that one (its estimate, without the probe and its
        residual floor), keeping the command; the fault that changed the path has ended."""
        sp = self.secondary_path
        if not (sp.online and self._candidates and self.supervisor.recheck):
            return
        ref = self._start_reference
        if ref is None or not self.residual < self.supervisor.converged_ratio * ref:
            return
        T = self.model_matrix(rotor_speed)
        for c in self._candidates:
            if c["path"]["online"]:
                continue
            Tc = self._path_of(c["path"], rotor_speed)
            if self._matches(T, Tc):
                dphi, gain = self._compare_paths(T, Tc)
                u, off = self._control_phasors(), self.offset.copy()
                sp.restore(c["path"])
                self._path_epoch += 1
                self._reset_algorithm()
                self._set_command(u, off)
                self._event("secondary_path_rechecked", "online estimate matches the path "
                            f"kept at t = {c['t']:.3f} s; back on it: " + ", ".join(
                                f"h{int(h)}: {p:+.0f} deg x{g:.2f}"
                                for h, p, g in zip(self.orders, dphi, gain)),
                            phase_change_deg=[float(v) for v in dphi],
                            gain_change=[float(v) for v in gain])
                return

    # identification by probe states: z_k = d_k + T_k u_k, least squares over revolutions
    def _ident_begin(self, t: float) -> None:
        sup = self.supervisor
        rng = np.random.default_rng([0 if self.info.seed is None else self.info.seed,
                                     self.n_reengagements + 1])
        m, na = len(self.orders), self.n_a
        states = [np.zeros((m, na), complex)]
        for _ in range(na + 1):
            ph = rng.uniform(0.0, TWO_PI, (m, na))
            p, _ = project_to_limits(self.offset, sup.probe_nm * np.exp(1j * ph),
                                     self.info.torque_limit_nm, self.info.rms_torque_limit_nm)
            states.append(p)
        self._ident = {"states": states, "j": 0, "rev": 0, "U": [], "Z": [],
                       "acc": np.zeros((m, self.n_s), complex), "n": 0}
        self._sup_state = "identifying"
        self.u[:] = states[0]
        self._event("reidentification_start", f"{len(states)} probe states of "
                    f"{sup.probe_nm} N m per harmonic")

    def _ident_accumulate(self, phase: float, y: np.ndarray) -> None:
        idn = self._ident
        idn["acc"] += np.exp(-1j * self.orders * phase)[:, None] * y[None, :]
        idn["n"] += 1

    def _ident_revolution(self, t: float, speed: float) -> None:
        sup = self.supervisor
        idn = self._ident
        if idn["rev"] >= sup.settle_revolutions and idn["n"] > 0:
            idn["U"].append(idn["states"][idn["j"]].copy())
            idn["Z"].append(2.0 * idn["acc"] / idn["n"])  # c = (2/N) sum y e^{-ik phi}
        idn["acc"][:] = 0.0
        idn["n"] = 0
        idn["rev"] += 1
        if idn["rev"] < sup.settle_revolutions + sup.measure_revolutions:
            return
        idn["j"] += 1
        idn["rev"] = 0
        if idn["j"] < len(idn["states"]):
            self.u[:] = idn["states"][idn["j"]]
            return
        U, Z = np.asarray(idn["U"]), np.asarray(idn["Z"])  # (r, m, na), (r, m, ns)
        m, na, ns = len(self.orders), self.n_a, self.n_s
        T = np.empty((m, ns, na), complex)
        for k in range(m):
            A = np.concatenate([U[:, k, :], np.ones((U.shape[0], 1))], axis=1)
            theta, *_ = np.linalg.lstsq(A, Z[:, k, :], rcond=None)  # (na + 1, ns)
            T[k] = theta[:na].T
        old = self.model_matrix(speed)
        self._ident = None
        self.u[:] = 0.0
        if not np.all(np.isfinite(T)) or np.any(np.abs(T).max(axis=(1, 2)) == 0):
            self._sup_state = "fallback"
            self._healthy_revs = 0
            self._event("reidentification_failed", "non-finite or zero gain")
            return
        dphi, gain = self._compare_paths(T, old)
        self.secondary_path.install_measured(T)
        self._event("secondary_path_reidentified",
                    "estimate moved by " + ", ".join(
                        f"h{int(h)}: {p:+.0f} deg x{g:.2f}"
                        for h, p, g in zip(self.orders, dphi, gain)),
                    phase_change_deg=[float(v) for v in dphi],
                    gain_change=[float(v) for v in gain])
        self._reengage(t)

    def _restore_gain(self) -> None:
        """After a re-engagement the adaptation gain was lowered; once a revolution's
        residual is back below half the watchdog's reference (the adaptation is working
        on the re-identified path) it doubles back, revolution by revolution, to 1."""
        if self.gain_scale < 1.0 and self.watchdog.reference is not None and \
                self.residual < 0.5 * self.watchdog.reference:
            self.gain_scale = min(1.0, 2.0 * self.gain_scale)
            if self.gain_scale == 1.0:
                self._event("adaptation_gain_restored", "residual below half the reference")
            if hasattr(self, "_set_path") and getattr(self, "path_ready", False):
                self._set_path(None)  # FxLMS: the step is normalised there

    def _reengage(self, t: float, how: str = "on the re-identified path") -> None:
        # the watchdog's reference: the offset-only level now (a nonlinear plant may not
        # return to the passive state of the start after a divergence), at least the start's
        ref = max(self.watchdog.reference or 0.0, getattr(self, "_fallback_level", 0.0)) \
            or None
        self.u[:] = 0.0
        self.offset[:] = self.info.offset_torque_nm
        self._shaft_c = self._shaft_P = None  # the command rule until a new prediction
        self._update_offset()
        self._reset_algorithm()
        self.watchdog.reset()
        self.watchdog.reference = ref
        self.fallback = False
        self.fallback_reason = ""
        self._sup_state = "engaged"
        if self.least_unloaded_mode == "after_fallback":
            self._least_unloaded = True
        self.n_reengagements += 1
        self._attempts += 1
        self._path_epoch += 1
        self._event("re_engaged", f"adaptation resumed {how} "
                    f"(re-engagement {self.n_reengagements})")

    def _reset_estimator(self) -> None:
        """``self.estimator`` bound to ``info`` (a default one-revolution
        :class:`KalmanHarmonicEstimator` unless one for these harmonics was given)."""
        from controllers.kalman import KalmanHarmonicEstimator

        if self.estimator is None or self.estimator.harmonics != tuple(self.info.harmonics):
            self.estimator = KalmanHarmonicEstimator(self.info.harmonics)
        self.estimator.reset(self.info)

    def _on_fallback(self) -> None:  # pragma: no cover - hook
        pass

    def _reset_algorithm(self) -> None:  # pragma: no cover - hook
        pass

    def _observe(self, phase: float, y: np.ndarray) -> None:  # pragma: no cover - hook
        pass

    def _on_revolution(self, t: float, rotor_speed: float) -> None:  # pragma: no cover
        pass

    def _adapt(self, t: float, phase: float, speed: float,
               y: np.ndarray) -> None:  # pragma: no cover - hook
        pass

    # -------------------------------------------------------------- offset rules
    def _reset_shaft_rule(self) -> None:
        """The shaft-torque offset rule's model (``offset="shaft"``): the plant's
        ``plant_data["shaft_torque_model"]`` (``f [Hz] -> (A, B)``, ``tau_k = A_k z_k +
        B_k T_k``, one actuator); None (the command rule) otherwise."""
        self._shaft_c = self._shaft_P = None
        self._shaft_memo = Memo(64)  # the model's (A, B zoh) per frequency array
        self._shaft_ok = False  # the last limit check found a loading mean within limits
        fn = (self.info.plant_data or {}).get("shaft_torque_model")
        self._shaft_fn = fn if (self.offset_mode == "shaft" and callable(fn)
                                and self.n_a == 1) else None
        self.offset_rule = "shaft" if self._shaft_fn is not None else (
            "command" if self.offset_mode in ("managed", "shaft") else "fixed")

    def _shaft_sensor_phasors(self) -> np.ndarray | None:  # pragma: no cover - hook
        """Harmonic phasors of sensor 0 (the force the shaft model takes), (m,) complex,
        or None when the controller has no harmonic estimate."""
        return None

    def _update_shaft_prediction(self, rotor_speed: float) -> None:
        """Once per revolution (adapting, from ``start_revolutions`` on): the affine
        pump-shaft torque prediction ``tau_k(u) = c_k + P_k u_k`` of the shaft rule.

        As :class:`QPAllocator` predicts it (eq 5.5-5.6: ``tau = T + I theta''``, the
        plant's linearisation for the scenario): with ``z_k`` the estimated sensor
        phasor at the present command ``u0``, a command ``u`` moves it by
        ``T_hat_k (u - u0)`` (the secondary-path estimate, ZOH included), so
        ``tau_k = A_k (z_k + T_hat_k (u_k - u0_k)) + B_k zoh_k u_k``: ``P_k = A_k T_hat_k
        + B_k zoh_k`` and ``c_k = A_k z_k - A_k T_hat_k u0_k``. An estimate that is not
        finite leaves the previous prediction (or the command rule) in place."""
        if self._shaft_fn is None or self.clock.revolutions < self.start_revolutions:
            return
        z = self._shaft_sensor_phasors()
        if z is None:
            return
        w = abs(rotor_speed) if rotor_speed else 2 * math.pi * self.info.nominal_frequency_hz
        f = self.orders * w / (2 * math.pi)
        # the model is a function of frequency alone: its evaluations are kept per
        # frequency (a run at constant speed sees a few values, the measured rate's
        # roundings) instead of re-evaluated every revolution
        fn = self._shaft_fn
        fs = self.fs

        def model() -> tuple[np.ndarray, np.ndarray]:
            # (A, B zoh_k) (the product as the prediction formed it), or the model's
            # (A, B) when they are not per-harmonic vectors
            A, B = fn(f)
            A = np.asarray(A, complex).reshape(-1)
            B = np.asarray(B, complex).reshape(-1)
            if A.shape != (len(f),) or B.shape != (len(f),):
                return A, B
            return A, B * zoh_factor(f, fs)

        A, Bz = self._shaft_memo.get(array_key(f, fs), model)
        if A.shape != (len(f),) or Bz.shape != (len(f),):
            self._shaft_fn = None  # a MIMO model: the command rule (see _reset_shaft_rule)
            self.offset_rule = "command"
            return
        T = np.asarray(self.model_matrix(rotor_speed), complex)[:, 0, 0]
        u0 = self.u[:, 0]
        P = A * T + Bz
        c = A * np.asarray(z, complex).reshape(-1) - A * T * u0
        if not (np.isfinite(P).all() and np.isfinite(c).all()):
            return
        self._shaft_c = np.ascontiguousarray(c.reshape(-1, 1))
        self._shaft_P = np.ascontiguousarray(P.reshape(-1, 1))

    def predicted_shaft_torque_phasors(self) -> np.ndarray | None:
        """Pump-shaft torque harmonics the shaft rule predicts at the present command
        [N m], (m, n_a) complex; None while the command rule is in use."""
        if self._shaft_c is None:
            return None
        return self._shaft_c + self._shaft_P * self.u

    def _update_offset(self) -> None:
        """Mean torque (``offset``), the reason being the gear pump's free play (thesis
        ch. 5): the pump shaft must stay loaded, i.e. the shaft torque must not reverse.

        - ``"shaft"`` with a shaft prediction (:meth:`_update_shaft_prediction`): the
          smallest mean that keeps the predicted pump-shaft torque from reversing,
          ``|mean| = margin + sum_k |c_k + P_k u_k|`` (the constraint
          :class:`QPAllocator` imposes), bounded by the cavitation limit and by the room
          the peak and RMS limits leave. The rotor's inertial torque takes part of the
          command at high frequency, so this mean can be well below the command rule's.
        - ``"managed"`` (and ``"shaft"`` before the first prediction, after a fallback or
          without a shaft model): the scenario's offset, raised to just enough mean
          torque to keep the command from reversing (``|mean| = max(|offset|, margin +
          sum_k |u_k|)``), bounded by the cavitation limit. The command rule knows
          nothing of the inertial torque, so it never goes below the scenario's offset
          (which carries the passive motion).
        - ``"fixed"``: the scenario's offset."""
        if self._shaft_c is not None and self._shaft_ok:
            info = self.info
            _shaft_offset(self.offset, self.u, self._shaft_c, self._shaft_P, self.sign,
                          self.offset_margin_nm, self.mean_limit, True,
                          info.torque_limit_nm, info.rms_torque_limit_nm)
        elif self.offset_mode in ("managed", "shaft"):
            _managed_offset(self.offset, self.u, self.sign, abs(self.info.offset_torque_nm),
                            self.offset_margin_nm, self.mean_limit)

    def _limit_shaft(self) -> None:
        """Shaft rule: the largest uniform scale of each actuator's harmonics with which
        the shaft-rule mean keeps the predicted shaft loaded within the limits
        (:func:`_scale_shaft`), then that mean. Where no scale does (the passive
        inertial torque alone needs more mean than the limits allow, e.g. at the start
        at 25 Hz), the command rule applies to this sample (mean ``margin + sum_k
        |u_k|``, the harmonics scaled to fit), or, per :attr:`Supervisor.least_unloaded`
        (by default FxLMS from the start, HHC once the supervisor has re-engaged after a
        fallback), the scale that leaves the shaft least unloaded with the mean the room
        beside it (:func:`_shaft_best_effort`)."""
        info = self.info
        status = _scale_shaft(self.u, self._shaft_c, self._shaft_P, self.offset_margin_nm,
                              self.mean_limit, info.torque_limit_nm,
                              info.rms_torque_limit_nm)
        self._shaft_ok = status >= 0
        if self._shaft_ok:
            self._update_offset()
            self.limit_active = status == 1
            return
        if self._least_unloaded:
            self.limit_active = _shaft_best_effort(
                self.offset, self.u, self._shaft_c, self._shaft_P, self.sign,
                self.offset_margin_nm, abs(info.offset_torque_nm), self.mean_limit,
                info.torque_limit_nm, info.rms_torque_limit_nm)
            return
        self._update_offset()  # the command rule (``_shaft_ok`` False)
        if _limits_exceeded(self.u, self.offset, info.torque_limit_nm,
                            info.rms_torque_limit_nm):
            self._limit_managed()
        else:
            self.limit_active = False

    def _enforce_limits(self) -> None:
        """Per-sample limit check after an adaptation step: managed offset, then the
        projection (``_limit``) only when the worst-case peak or the RMS is exceeded."""
        info = self.info
        if self._shaft_c is not None:
            self._limit_shaft()
            return
        self._update_offset()
        if _limits_exceeded(self.u, self.offset, info.torque_limit_nm,
                            info.rms_torque_limit_nm):
            self._limit()
        else:
            self.limit_active = False

    def _limit(self) -> None:
        info = self.info
        if self._shaft_c is not None:
            self._limit_shaft()
            return
        if self.offset_mode in ("managed", "shaft"):
            self._limit_managed()
            return
        self._update_offset()
        active = _project_inplace(self.offset, self.u, info.torque_limit_nm,
                                  info.rms_torque_limit_nm)
        if active:
            self._update_offset()
        self.limit_active = bool(active)

    def _limit_managed(self) -> None:
        """Largest uniform scale ``s`` of the harmonics such that, with the managed mean
        ``margin + s S`` (``S = sum |u_k|``), the peak ``margin + 2 s S`` and the RMS
        ``sqrt((margin + s S)^2 + s^2 Q / 2)`` (``Q = sum |u_k|^2``) fit the limits."""
        info = self.info
        active = _scale_managed(self.u, abs(info.offset_torque_nm),
                                min(self.offset_margin_nm, self.mean_limit), self.mean_limit,
                                info.torque_limit_nm, info.rms_torque_limit_nm)
        self._update_offset()
        self.limit_active = bool(active)

    def _command(self, phase: float) -> np.ndarray:
        cmd = np.empty(self.n_a)
        lim = self.info.torque_limit_nm
        if not _synthesise_into(cmd, self.offset, self.u, phase, self.orders, lim):
            self.clip_count += 1  # beyond the limit, or NaN
            if not np.all(np.isfinite(cmd)):
                self._enter_fallback(f"non-finite command at t = {self.t:.4f} s")
                _synthesise_into(cmd, self.offset, self.u, phase, self.orders, lim)
            cmd = np.clip(cmd, -lim, lim)
        return cmd

    def model_matrix(self, rotor_speed: float | None) -> np.ndarray:
        """Secondary-path estimate seen by the sampled controller (ZOH included for a
        model or array source), sensor units per N m, shape (m, n_s, n_a)."""
        sp = self.secondary_path
        if sp.identify is not None or sp.measured:
            return sp.matrix(rotor_speed)
        f = (abs(rotor_speed) / (2 * math.pi) if (rotor_speed and sp.track_speed)
             else self.info.nominal_frequency_hz)
        model = sp.__dict__.get("_model")
        if model is not None and sp.__dict__.get("_theta") is None:
            # a model of frequency alone (see SecondaryPath): the product is kept per
            # (model, frequencies, deliberate error, layout), asked for a few times per
            # revolution at the same measured rate; a copy of the same bits
            key = (model, sp._frequency(rotor_speed), f, self.fs, sp.gain_factor,
                   sp.phase_offset_deg, sp.harmonics, sp.n_sensors, sp.n_actuators,
                   self.orders.tobytes())
            try:
                hash(key)
            except TypeError:  # a model that cannot be a key: evaluated each time
                return self._model_matrix(rotor_speed, f)
            memo = self.__dict__.get("_model_memo")
            if memo is None:
                memo = self._model_memo = Memo(64)
            return memo.get(key, lambda: self._model_matrix(rotor_speed, f))
        return self._model_matrix(rotor_speed, f)

    def _model_matrix(self, rotor_speed: float | None, f: float) -> np.ndarray:
        """:meth:`model_matrix` of a model or array source, the ZOH at ``f`` [Hz]."""
        T = self.secondary_path.matrix(rotor_speed)
        return T * zoh_factor(self.orders * f, self.fs)[:, None, None]

    def _base_diagnostics(self) -> dict[str, Any]:
        """Scalar diagnostics (the loop records scalars): per harmonic ``k`` and actuator
        ``a`` the command amplitude ``u_abs_nm_h{k}_a{a}`` [N m] and phase
        ``u_phase_deg_h{k}_a{a}`` [deg]; ``offset_nm_a{a}`` [N m]; the last revolution's
        residual (summed sensor variance, sensor units^2); revolutions; fallback flags."""
        out: dict[str, Any] = {}
        for j, k in enumerate(self.orders.astype(int)):
            for a in range(self.n_a):
                out[f"u_abs_nm_h{k}_a{a}"] = float(abs(self.u[j, a]))
                out[f"u_phase_deg_h{k}_a{a}"] = float(np.degrees(np.angle(self.u[j, a])))
        for a in range(self.n_a):
            out[f"offset_nm_a{a}"] = float(self.offset[a])
        out.update({
            "residual": self.residual,
            "revolutions": self.clock.revolutions,
            "fallback": self.fallback,
            "engaged": self._sup_state == "engaged",
            "reidentifying": self._sup_state == "identifying",
            "n_reengagements": self.n_reengagements,
            "bad_samples": self.bad_samples,
            "n_events": len(self._events),
            "limit_active": self.limit_active,
            "clip_count": self.clip_count,
        })
        return out


def simulate_quasi_static(controller: Any, T: np.ndarray, d: np.ndarray, *,
                          revolutions: float = 40.0, sample_rate_hz: float = 2000.0,
                          frequency_hz: float = 20.0, noise: float = 0.0, mean: float = 0.0,
                          info: ControllerInfo | None = None, seed: int = 0,
                          model: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """Run a harmonic controller on the quasi-static harmonic plant (tests, theory).

    The plant is ``z_k = d_k + T_k u_k`` per harmonic, sampled in time:
    ``y(t) = mean + sum_k Re{(d_k + T_k u_k) e^{i k phi}} + noise`` where ``u_k`` are the
    command phasors the controller held over the previous sample (``controller.u``,
    which every controller in this package exposes). No dynamics: it isolates the
    adaptation law from the plant's transient.

    Parameters
    ----------
    controller : FxLMS, HHC or QPAllocator
        Reset here with ``info`` (default: one channel, orders from ``T``'s length,
        ``secondary_path`` = ``model`` or the exact ``T``).
    T : np.ndarray
        True path, shape (m, n_s, n_a) (or (m,)), sensor units per N m.
    d : np.ndarray
        Disturbance phasors, shape (m, n_s) (or (m,)), sensor units.
    revolutions : float
        Duration [rev].
    sample_rate_hz, frequency_hz : float
        Sample rate [Hz] and blade-passing frequency [Hz].
    noise : float
        Measurement noise standard deviation, sensor units.
    mean : float
        Constant sensor mean, sensor units.
    info : ControllerInfo or None
        Overrides the default info.
    seed : int
        Noise seed.
    model : np.ndarray or None
        The controller's secondary-path model (default: the exact ``T``).

    Returns
    -------
    dict
        ``time`` [s], ``measurement`` (n, n_s), ``command`` (n, n_a) [N m],
        ``residual`` (per-revolution summed harmonic power |z|^2, sensor units^2) and
        ``z`` (per-revolution phasors, (n_rev, m, n_s)).
    """
    T = np.asarray(T, complex)
    if T.ndim == 1:
        T = T[:, None, None]
    d = np.asarray(d, complex)
    if d.ndim == 1:
        d = d[:, None]
    m, ns, na = T.shape
    if info is None:
        path = T if model is None else np.asarray(model, complex).reshape(T.shape)
        info = ControllerInfo(sample_rate_hz=sample_rate_hz, harmonics=tuple(range(1, m + 1)),
                              n_actuators=na, n_sensors=ns, nominal_frequency_hz=frequency_hz,
                              secondary_path=lambda f, _p=path: _p * np.ones((len(f), 1, 1)),
                              seed=seed)
    controller.reset(info)
    orders = np.asarray(info.harmonics, float)
    # the command is held over each sample: the sampled path includes the hold, which
    # the controllers' model_matrix adds to a continuous-time model as well
    T = T * zoh_factor(orders * frequency_hz, sample_rate_hz)[:, None, None]
    n = int(round(revolutions * sample_rate_hz / frequency_hz))
    w = 2 * math.pi * frequency_hz
    dt = 1.0 / sample_rate_hz
    rng = np.random.default_rng(seed)
    y_hist = np.empty((n, ns))
    c_hist = np.empty((n, na))
    res, zs = [], []
    u = np.zeros((m, na), complex)
    per_rev = int(round(sample_rate_hz / frequency_hz))
    for i in range(n):
        t = i * dt
        phi = w * t
        z = d + np.einsum("ksa,ka->ks", T, u)
        y = mean + (z * np.exp(1j * orders * phi)[:, None]).real.sum(axis=0)
        if noise:
            y = y + rng.normal(0.0, noise, ns)
        y_hist[i] = y
        c_hist[i] = controller.step(t, phi % TWO_PI, w, y)
        u = np.array(controller.u, copy=True)
        if i % per_rev == 0:
            res.append(float(np.sum(np.abs(z) ** 2)))
            zs.append(z)
    return {"time": np.arange(n) * dt, "measurement": y_hist, "command": c_hist,
            "residual": np.asarray(res), "z": np.asarray(zs)}
