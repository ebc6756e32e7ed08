"""Secondary path: complex command-to-sensor gain per harmonic (the T-matrix)."""

from __future__ import annotations

import copy
import math
from typing import Any, Callable

import numpy as np

from acsr.memo import Memo
from acsr.params import check_bool, check_value
from acsr.protocols import ControllerInfo


class _GeneratorState:
    """A random generator's stream position, kept by :meth:`SecondaryPath.state` (its bit
    generator's class and state: reading it costs microseconds, building a generator
    tens of them) and made a generator again by :meth:`SecondaryPath.restore`."""

    __slots__ = ("kind", "state")

    def __init__(self, g: np.random.Generator) -> None:
        self.kind = type(g.bit_generator)
        self.state = g.bit_generator.state

    def generator(self) -> np.random.Generator:
        bg = self.kind(0)
        bg.state = self.state
        return np.random.Generator(bg)


def _kept(v: Any) -> Any:
    """What :meth:`SecondaryPath.state` keeps of an attribute: a copy of an array, the
    stream position of a generator of a known bit generator, anything else as it is."""
    if isinstance(v, np.ndarray):
        return v.copy()
    if isinstance(v, np.random.Generator):
        if type(v.bit_generator) in (np.random.PCG64, np.random.PCG64DXSM,
                                     np.random.Philox, np.random.SFC64, np.random.MT19937):
            return _GeneratorState(v)
        return copy.deepcopy(v)
    return v


#: exact types :func:`_kept` returns as they are (neither arrays nor generators)
_AS_IS = frozenset({float, int, bool, str, tuple, type(None)})


def _restored(v: Any) -> Any:
    """An attribute of a kept state as :meth:`SecondaryPath.restore` installs it (an
    independent copy: the same kept state can be restored again)."""
    if isinstance(v, np.ndarray):
        return v.copy()
    if isinstance(v, _GeneratorState):
        return v.generator()
    if isinstance(v, np.random.Generator):
        return copy.deepcopy(v)
    return v

__all__ = ["SecondaryPath"]

_METHODS = (None, "rls", "kalman")


class SecondaryPath:
    """Per-harmonic complex gain ``T_k`` (n_sensors x n_actuators), sensor units per N m.

    In steady state the sensor phasor at order ``k`` is ``z_k = d_k + T_k u_k`` (phasor
    convention of :mod:`controllers`: signal ``Re{c e^{i k phi}}``). Three sources:

    * a **model**: a callable ``freq_hz (m,) -> (m, n_s, n_a)`` complex, e.g.
      ``ControllerInfo.secondary_path`` (the plant's ``SingleDOF.force_per_torque()``),
      evaluated at ``k f`` for the current blade-passing frequency ``f``
      (``track_speed=True``) or at the nominal frequency (``track_speed=False``);
    * a user **array** of shape (m, n_s, n_a) (or (m,) for one channel);
    * **identified** online (``identify="rls"`` or ``"kalman"``): recursive estimation of
      ``[T_k, d_k]`` from block-rate pairs (command phasor, measured phasor) with the
      regressor ``[u_k; 1]``; the hosting controller adds a random probe of
      ``probe_nm`` [N m] per harmonic so that ``T`` and ``d`` separate. The model or
      array, when given, is the prior. The probe stays on, so it sets a floor on the
      residual (``sum_k |T_k probe|^2``; on the proof-of-concept plant at 20 Hz the
      default 0.01 N m is about -25 dB of the passive force): its size trades
      identification speed against that floor.

    ``gain_factor`` and ``phase_offset_deg`` deliberately corrupt the estimate returned by
    :meth:`matrix` (``T_hat = gain_factor e^{i phase} T``), for robustness studies.

    Parameters
    ----------
    source : callable, array or None
        Model callable or fixed array; None takes ``info.secondary_path`` at reset.
    identify : {None, "rls", "kalman"}
        Online identification method.
    probe_nm : float
        Probe amplitude per harmonic for identification [N m].
    forgetting : float
        RLS forgetting factor per update [-], in (0, 1].
    process_noise : float
        Kalman random-walk variance of ``T`` per update relative to ``|T|^2`` [-].
    disturbance_noise : float
        Kalman random-walk variance of the disturbance ``d`` per update relative to
        ``max_s |d_hat_s|^2 + 1`` (the largest sensor's estimate, plus the unit
        measurement variance) [-]. Under closed-loop adaptation the weights move with the
        disturbance, so a ``d`` that may wander quickly absorbs part of the response to
        them and biases ``T`` (the 2nd order most, on the tests' quasi-static plant;
        figures in docs/performance.md). Default 1e-6: 0.1 % of ``|d|`` per update, a
        slowly varying disturbance. The benefit of a non-zero value for a wandering
        disturbance is argued, not shown (the rotor_speed experiment identifies with RLS).
    track_speed : bool
        Re-evaluate a model at the current rotor speed (else: at the nominal speed).
    gain_factor : float
        Multiplicative gain error applied to the estimate [-].
    phase_offset_deg : float
        Phase error added to the estimate [deg].
    """

    def __init__(self, source: Callable[[np.ndarray], np.ndarray] | np.ndarray | None = None,
                 *, identify: str | None = None, probe_nm: float = 0.01,
                 forgetting: float = 0.97, process_noise: float = 1e-3,
                 disturbance_noise: float = 1e-6,
                 track_speed: bool = True, gain_factor: float = 1.0,
                 phase_offset_deg: float = 0.0) -> None:
        if not (identify is None or isinstance(identify, str)) or identify not in _METHODS:
            raise ValueError(f"SecondaryPath.identify = {identify!r}: one of {_METHODS}")
        self.probe_nm = check_value("SecondaryPath.probe_nm", probe_nm, "N m", "nonnegative")
        self.forgetting = check_value("SecondaryPath.forgetting", forgetting, "-")
        if self.forgetting > 1.0:
            raise ValueError(f"SecondaryPath.forgetting = {forgetting} [-] must be <= 1")
        self.process_noise = check_value("SecondaryPath.process_noise", process_noise, "-",
                                         "nonnegative")
        self.disturbance_noise = check_value("SecondaryPath.disturbance_noise",
                                             disturbance_noise, "-", "nonnegative")
        self.gain_factor = check_value("SecondaryPath.gain_factor", gain_factor, "-")
        self.phase_offset_deg = check_value("SecondaryPath.phase_offset_deg", phase_offset_deg,
                                            "deg", "finite")
        self.identify = identify
        self.track_speed = check_bool("SecondaryPath.track_speed", track_speed)
        self._source = source
        if source is not None and not callable(source):
            arr = np.asarray(source, dtype=complex)
            if arr.ndim == 1:
                arr = arr[:, None, None]
            if arr.ndim != 3 or not np.all(np.isfinite(arr)):
                raise ValueError("SecondaryPath.source array must be finite, shape (m, n_s, n_a) "
                                 f"(sensor units per N m), got shape {np.shape(source)}")
            self._source = arr
        self.harmonics: tuple[int, ...] = ()
        self.nominal_frequency_hz = math.nan
        self._theta: np.ndarray | None = None
        self.measured = False  # True once install_measured() replaced the estimate
        self.online = False  # True once begin_online_identification() switched it on

    # ------------------------------------------------------------------ set-up
    def reset(self, info: ControllerInfo) -> None:
        """Bind to the harmonics, channel counts and nominal frequency of ``info`` (a
        path installed by :meth:`install_measured` in the previous run is dropped: every
        run starts from the configured source)."""
        if self.measured or self.online:
            (self._source, self.identify, self.gain_factor,
             self.phase_offset_deg, self.forgetting) = self._configured
            self.measured = self.online = False
        self._bind(info)

    def _bind(self, info: ControllerInfo) -> None:
        self.harmonics = tuple(int(k) for k in info.harmonics)
        self.orders = np.asarray(self.harmonics, dtype=float)
        self.n_sensors, self.n_actuators = info.n_sensors, info.n_actuators
        self.nominal_frequency_hz = float(info.nominal_frequency_hz)
        src = self._source if self._source is not None else info.secondary_path
        self._model = src if callable(src) else None
        self._array = None if callable(src) or src is None else np.asarray(src, dtype=complex)
        m = len(self.harmonics)
        if self._array is not None and self._array.shape != (m, self.n_sensors, self.n_actuators):
            raise ValueError(f"SecondaryPath array has shape {self._array.shape}, expected "
                             f"(m, n_s, n_a) = {(m, self.n_sensors, self.n_actuators)}")
        if src is None and self.identify is None:
            raise ValueError("SecondaryPath: no model (ControllerInfo.secondary_path is None), "
                             "no array and identify=None; give one")
        self.has_prior = src is not None
        self._rng = np.random.default_rng(info.seed)
        self.n_observations = 0
        if self.identify is not None:
            na = self.n_actuators
            prior = (self._nominal(self._frequency(None)) if self.has_prior
                     else np.zeros((m, self.n_sensors, na), complex))
            # theta[k, s] = [T_k[s, :], d_k[s]]  (regressor [u_k; 1])
            self._theta = np.concatenate([prior, np.zeros((m, self.n_sensors, 1), complex)], 2)
            scale_t = np.maximum(np.abs(prior).max(axis=(1, 2)), 1.0) if self.has_prior \
                else np.full(m, 1e4)
            self._t_scale = scale_t
            self._P = np.zeros((m, na + 1, na + 1), complex)
            for k in range(m):
                d = np.full(na + 1, 1e8)  # sensor units^2: the disturbance is unknown
                d[:na] = (scale_t[k] * (0.3 if self.has_prior else 10.0)) ** 2
                self._P[k] = np.diag(d)
            self._z_var = 1.0

    def _frequency(self, rotor_speed: float | None) -> float:
        """Blade-passing frequency [Hz] for ``rotor_speed`` [rad/s]; a missing, zero or
        non-finite speed (a tachometer fault) gives the nominal frequency, never 0 Hz."""
        if rotor_speed is None or not self.track_speed or not math.isfinite(rotor_speed) \
                or rotor_speed == 0.0:
            return self.nominal_frequency_hz
        return abs(rotor_speed) / (2.0 * math.pi)

    def begin_online_identification(self, prior: np.ndarray, info: ControllerInfo,
                                    method: str = "rls") -> None:
        """Switch to online identification (``method``) from ``prior``, the sampled-data
        estimate in use (shape (m, n_s, n_a), hold included), e.g. after a divergence
        that may have come from a wrong path. The deliberate ``gain_factor`` /
        ``phase_offset_deg`` error is part of ``prior`` and not applied again; the
        identification (probe ``probe_nm``) then corrects it. :meth:`reset` restores the
        configured source for the next run."""
        if method not in ("rls", "kalman"):
            raise ValueError(f"SecondaryPath.begin_online_identification: method = "
                             f"{method!r} - 'rls' or 'kalman'")
        prior = np.asarray(prior, dtype=complex)
        if not np.all(np.isfinite(prior)):
            raise ValueError("SecondaryPath.begin_online_identification: non-finite prior")
        if not (self.measured or self.online):
            self._configured = (self._source, self.identify, self.gain_factor,
                                self.phase_offset_deg, self.forgetting)
        self._source = prior.copy()
        self.identify = method
        self.gain_factor = 1.0
        self.phase_offset_deg = 0.0
        self.measured = False
        self.online = True
        self._bind(info)

    def use_model(self, model: Any) -> bool:
        """Evaluate ``model`` (a callable ``freq_hz (m,) -> (m, n_s, n_a)``, as a model
        source) instead of the configured model for the rest of this run (the plant
        changed in a known way, e.g. a lost actuator's strut runs free); the next
        :meth:`reset` returns to the configured source. Only a path evaluated from a
        model (no identification, not measured) takes it: returns whether it did."""
        if not callable(model) or self._model is None or self.identify is not None \
                or self.measured:
            return False
        self._model = model
        return True

    def install_measured(self, T: np.ndarray) -> None:
        """Replace the estimate by a measured sampled-data path ``T`` (shape (m, n_s, n_a),
        sensor units per N m, hold and delay included, e.g. from the controllers'
        re-identification after a fallback). From then on :meth:`matrix` returns it as
        it is: no model re-evaluation, no online identification, and no deliberate
        ``gain_factor`` / ``phase_offset_deg`` error (that corrupts a model, not a
        measurement)."""
        T = np.asarray(T, dtype=complex)
        if not (self.measured or self.online):  # what reset() restores for the next run
            self._configured = (self._source, self.identify, self.gain_factor,
                                self.phase_offset_deg, self.forgetting)
        m = len(self.harmonics)
        if T.shape != (m, self.n_sensors, self.n_actuators) or not np.all(np.isfinite(T)):
            raise ValueError(f"SecondaryPath.install_measured: T must be finite, shape "
                             f"{(m, self.n_sensors, self.n_actuators)}, got {T.shape}")
        self._array = T.copy()
        self._model = None
        self._source = self._array
        self._theta = None
        self.identify = None
        self.has_prior = True
        self.gain_factor = 1.0
        self.phase_offset_deg = 0.0
        self.measured = True
        self.online = False

    def state(self) -> dict[str, Any]:
        """A copy of the estimate's whole state (source, identification state and its
        covariance, flags), for :meth:`restore`: the controllers keep the path a
        converged loop used, to re-check it after a fault. Arrays are copied, the probe's
        random generator kept as its stream position (a generator again at
        :meth:`restore`); a model callable is shared (it is not modified)."""
        # (the plain attributes, most of them, taken as they are without a call: the
        # controllers keep a state per revolution once converged)
        return {k: v if type(v) in _AS_IS else _kept(v) for k, v in self.__dict__.items()}

    def restore(self, state: dict[str, Any]) -> None:
        """Return to a :meth:`state` taken in this run (the same harmonics and channels)."""
        if tuple(state.get("harmonics", ())) != tuple(self.harmonics):
            raise ValueError("SecondaryPath.restore: the state is for harmonics "
                             f"{state.get('harmonics')}, this path has {self.harmonics}")
        self.__dict__.update({k: _restored(v) for k, v in state.items()})

    def _nominal(self, f: float) -> np.ndarray:
        if self._model is not None:
            # the model is a function of frequency alone (a plant's linearised path): its
            # evaluations are kept per frequency (a run at constant speed sees a few
            # values, the measured rate's roundings) instead of re-evaluated per update
            memo = self.__dict__.get("_memo")
            if memo is None or memo[0] is not self._model:
                memo = self._memo = (self._model, Memo(64))
            return memo[1].get(f, lambda: self._evaluate_model(f))
        return self._array.copy()

    def _evaluate_model(self, f: float) -> np.ndarray:
        T = np.asarray(self._model(self.orders * f), dtype=complex)
        T = T.reshape(len(self.orders), self.n_sensors, self.n_actuators)
        if not np.all(np.isfinite(T)):
            raise ValueError(f"SecondaryPath: model returned non-finite gains at {f} Hz")
        return T

    # ------------------------------------------------------------------ use
    @property
    def has_model(self) -> bool:
        """True when the path is a callable model of frequency (re-evaluated as the rotor
        speed changes), False for a fixed array or a purely identified path."""
        return getattr(self, "_model", None) is not None

    @property
    def ready(self) -> bool:
        """True when an estimate exists (prior, or enough identification updates)."""
        return self.has_prior or self.n_observations >= self.n_actuators + 3

    def true_matrix(self, rotor_speed: float | None = None) -> np.ndarray:
        """Model/identified gains without the deliberate error, shape (m, n_s, n_a)."""
        if self._theta is not None:
            return self._theta[:, :, :-1].copy()
        return self._nominal(self._frequency(rotor_speed))

    def matrix(self, rotor_speed: float | None = None) -> np.ndarray:
        """Estimate ``T_hat`` at the blade-passing rate ``rotor_speed`` [rad/s]
        (None: nominal), sensor units per N m, shape (m, n_s, n_a)."""
        rot = self.gain_factor * np.exp(1j * math.radians(self.phase_offset_deg))
        return rot * self.true_matrix(rotor_speed)

    def disturbance(self) -> np.ndarray | None:
        """Identified disturbance phasors ``d_k``, sensor units, shape (m, n_s) (None if
        not identifying)."""
        return None if self._theta is None else self._theta[:, :, -1].copy()

    def probe(self) -> np.ndarray:
        """Random probe phasors of magnitude ``probe_nm`` [N m], shape (m, n_a)."""
        m = len(self.harmonics)
        ph = self._rng.uniform(0.0, 2.0 * math.pi, size=(m, self.n_actuators))
        return self.probe_nm * np.exp(1j * ph) if self.identify else np.zeros((m, self.n_actuators),
                                                                              complex)

    def observe(self, u: np.ndarray, z: np.ndarray) -> None:
        """One identification update from the command phasors ``u`` [N m] (m, n_a) that
        were held while the sensor phasors ``z`` (sensor units, (m, n_s)) were measured."""
        if self._theta is None:
            return
        u = np.asarray(u, complex).reshape(len(self.harmonics), self.n_actuators)
        z = np.asarray(z, complex).reshape(len(self.harmonics), self.n_sensors)
        for k in range(len(self.harmonics)):
            phi = np.concatenate([u[k], [1.0]])
            P = self._P[k]
            Pphi = P @ phi
            if self.identify == "rls":
                denom = self.forgetting + np.real(np.conj(phi) @ Pphi)
            else:
                denom = self._z_var + np.real(np.conj(phi) @ Pphi)
            gain = Pphi / denom  # Haykin complex RLS with w = conj(theta)
            for s in range(self.n_sensors):
                e = z[k, s] - self._theta[k, s] @ phi
                self._theta[k, s] += np.conj(gain) * e
            P = P - np.outer(gain, np.conj(phi) @ P)
            if self.identify == "rls":
                P = P / self.forgetting
            else:
                q = self.process_noise * self._t_scale[k] ** 2
                qd = self.disturbance_noise * (
                    np.max(np.abs(self._theta[k, :, -1])) ** 2 + self._z_var)
                P = P + np.diag(np.r_[np.full(self.n_actuators, q), qd])
            self._P[k] = 0.5 * (P + P.conj().T)
        self.n_observations += 1

    def phase_error_deg(self, true: Callable[[np.ndarray], np.ndarray] | np.ndarray,
                        rotor_speed: float | None = None) -> np.ndarray:
        """Phase of ``T_hat / T_true`` [deg], shape (m, n_s, n_a).

        Parameters
        ----------
        true : callable or array
            The true path (model callable of frequency [Hz], or array (m, n_s, n_a)).
        rotor_speed : float or None
            Blade-passing rate [rad/s] at which to compare (None: nominal).
        """
        f = abs(rotor_speed) / (2 * math.pi) if rotor_speed is not None else \
            self.nominal_frequency_hz
        T = np.asarray(true(self.orders * f) if callable(true) else true, dtype=complex)
        T = T.reshape(len(self.orders), self.n_sensors, self.n_actuators)
        return np.degrees(np.angle(self.matrix(rotor_speed) / T))

    def diagnostics(self) -> dict[str, Any]:
        """Estimate magnitudes/phases, source, identification count."""
        T = self.matrix(None) if self._theta is None and self._model is None else None
        out: dict[str, Any] = {
            "source": "identified" if self.identify else ("model" if self._model else "array"),
            "n_observations": self.n_observations,
        }
        if T is not None:
            out["T_abs"] = np.abs(T)
        if self._theta is not None:
            out["T_abs"] = np.abs(self._theta[:, :, :-1])
            out["T_phase_deg"] = np.degrees(np.angle(self._theta[:, :, :-1]))
        return out
