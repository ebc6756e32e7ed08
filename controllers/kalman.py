"""Kalman estimate of the mean and the harmonic cosine/sine coefficients of a signal."""

from __future__ import annotations

import math
from typing import Any, Sequence

import numpy as np
from filterpy.kalman import KalmanFilter
from numba import njit

from acsr.params import check_value
from acsr.protocols import ControllerInfo

__all__ = ["KalmanHarmonicEstimator"]


@njit(cache=True, error_model="numpy")
def fill_row(row: np.ndarray, orders: np.ndarray, phase: float, i0: int) -> None:
    """Measurement row in place: ``row[i0 + 2 j] = cos(k_j phase)``, ``row[i0 + 2 j + 1] =
    sin(k_j phase)`` [-] (``row[0] = 1`` is left as set when ``i0 = 1``)."""
    for j in range(orders.shape[0]):
        kp = orders[j] * phase
        row[i0 + 2 * j] = math.cos(kp)
        row[i0 + 2 * j + 1] = math.sin(kp)


@njit(cache=True, error_model="numpy")
def _predict(x: np.ndarray, P: np.ndarray, x_prior: np.ndarray, q: float) -> None:
    """Random-walk time update in place; ``x_prior`` receives the predicted state."""
    for i in range(x.shape[0]):
        P[i, i] += q                            # P- = F P F' + Q with F = I
        x_prior[i] = x[i]                       # x- = F x


@njit(cache=True, error_model="numpy")
def _update(x: np.ndarray, P: np.ndarray, row: np.ndarray, ph: np.ndarray, y: np.ndarray,
            phase: float, orders: np.ndarray, i0: int, r: float, symmetrise: bool) -> None:
    """Scalar-per-channel measurement update in place on ``x`` and ``P``.

    Channel ``c`` owns the diagonal block ``c n : (c + 1) n`` of ``P`` (the others stay
    zero); ``row`` receives ``h(phase)``, ``ph`` is work space of length ``n``.
    """
    n = row.shape[0]
    fill_row(row, orders, phase, i0)
    for c in range(x.shape[0] // n):
        o = c * n
        hph = 0.0
        hx = 0.0
        for i in range(n):
            acc = 0.0
            for j in range(n):
                acc += P[o + i, o + j] * row[j]
            ph[i] = acc                         # P- H'
            hph += row[i] * acc
            hx += row[i] * x[o + i]
        S = hph + r                             # S = H P- H' + R
        e = y[c] - hx                           # y - H x-
        for i in range(n):
            k = ph[i] / S                       # K = P- H' S^-1
            x[o + i] += k * e                   # x+ = x- + K (y - H x-)
            for j in range(n):
                P[o + i, o + j] -= k * ph[j]    # P+ = (I - K H) P-
    if symmetrise:
        nx = x.shape[0]
        for i in range(nx):
            for j in range(i + 1, nx):
                v = 0.5 * (P[i, j] + P[j, i])
                P[i, j] = v
                P[j, i] = v


@njit(cache=True, error_model="numpy")
def _kalman_step(x: np.ndarray, P: np.ndarray, x_prior: np.ndarray, row: np.ndarray,
                 ph: np.ndarray, y: np.ndarray, phase: float, orders: np.ndarray, i0: int,
                 q: float, r: float, symmetrise: bool) -> None:
    """:func:`_predict` then :func:`_update` (one call from Python per sample)."""
    _predict(x, P, x_prior, q)
    _update(x, P, row, ph, y, phase, orders, i0, r, symmetrise)


class KalmanHarmonicEstimator:
    """Random-walk Kalman filter on the Fourier coefficients of a measured signal.

    For each channel the state is ``[c0, a_1, b_1, ..., a_m, b_m]`` and the measurement
    model is ``y = c0 + sum_k a_k cos(k phi) + b_k sin(k phi) + v`` with ``phi`` the
    blade-passing (tachometer) phase: the measurement row ``h(phi)`` is built from the
    rotor phase each sample. Each coefficient is a random walk, ``x_{n+1} = x_n + w``
    (``F = I``, ``Q = q I``), and ``v`` has variance ``r`` (``R = r``).

    The filter is a ``filterpy.kalman.KalmanFilter`` (``self.kf``: ``x``, ``P``, ``Q``,
    ``R``, ``x_prior``, ``x_post``, ``P_prior``, ``P_post`` as filterpy names them). The
    per-sample :meth:`step` runs the same equations, written for a scalar measurement per
    channel, as one compiled (numba) call working in place on ``kf.x`` and ``kf.P``
    (about 2 us against 11 us for the numpy form and more for ``kf.predict/update``;
    :meth:`predict` and :meth:`update` alone use the same compiled halves);
    ``use_filterpy_update=True`` calls filterpy itself (the tests check both agree).

    Tuning: one ratio ``q_over_r = q / r`` [-]. For a slowly varying harmonic the
    steady-state gain on a cosine/sine coefficient is about ``sqrt(q / (2 r))`` per sample
    (the regressor's mean square is 1/2), i.e. a tracking time constant of
    ``tau ~ sqrt(2 r / q)`` samples. The default (``None``) sets ``tau`` to one
    blade-passing revolution at the nominal frequency, ``q/r = 2 / N^2`` with ``N``
    samples per revolution: the estimate follows amplitude and phase within a
    revolution. Larger ratios track faster and are noisier.

    Parameters
    ----------
    harmonics : sequence of int
        Orders of the blade-passing frequency to estimate [-].
    q_over_r : float or None
        Process to measurement noise variance ratio [-] (see above).
    measurement_std : float
        Measurement noise standard deviation, sensor units (e.g. [N]); scales the
        reported covariance only.
    include_mean : bool
        Estimate the mean (order 0) too.
    n_channels : int
        Number of measured signals filtered side by side.
    initial_std : float or None
        Prior standard deviation of every coefficient, sensor units; default
        ``1e3 * measurement_std``.
    use_filterpy_update : bool
        Call ``KalmanFilter.predict/update`` instead of the equivalent fast update.
    """

    def __init__(self, harmonics: Sequence[int] = (1, 2, 3, 4, 5), q_over_r: float | None = None,
                 measurement_std: float = 1.0, include_mean: bool = True, n_channels: int = 1,
                 initial_std: float | None = None, use_filterpy_update: bool = False) -> None:
        h = tuple(int(k) for k in harmonics)
        if not h or any(k < 1 for k in h) or any(int(k) != k for k in harmonics):
            raise ValueError(f"KalmanHarmonicEstimator.harmonics = {harmonics!r} [-]: "
                             "positive integers")
        if q_over_r is not None:
            check_value("KalmanHarmonicEstimator.q_over_r", q_over_r, "-")
        check_value("KalmanHarmonicEstimator.measurement_std", measurement_std, "sensor units")
        if initial_std is not None:
            check_value("KalmanHarmonicEstimator.initial_std", initial_std, "sensor units")
        if int(n_channels) != n_channels or n_channels < 1:
            raise ValueError(f"KalmanHarmonicEstimator.n_channels = {n_channels!r} [-]: >= 1")
        self.harmonics = h
        self.orders = np.asarray(h, dtype=float)
        self.include_mean = bool(include_mean)
        self.measurement_std = float(measurement_std)
        self.initial_std = float(initial_std) if initial_std is not None else 1e3 * measurement_std
        self.use_filterpy_update = bool(use_filterpy_update)
        self._q_over_r_user = q_over_r
        self.q_over_r = q_over_r if q_over_r is not None else 2.0 / 100.0 ** 2
        self.n_channels = int(n_channels)
        self._build()

    # ------------------------------------------------------------------ set-up
    @property
    def n_per_channel(self) -> int:
        """States per channel [-]."""
        return 2 * len(self.harmonics) + (1 if self.include_mean else 0)

    @property
    def first_harmonic_index(self) -> int:
        """Index of the first harmonic's cosine state within a channel's states [-]
        (1 when the mean is estimated, else 0)."""
        return 1 if self.include_mean else 0

    @property
    def time_constant_samples(self) -> float:
        """Approximate tracking time constant ``sqrt(2 r / q)`` [samples]."""
        return math.sqrt(2.0 / self.q_over_r)

    def configure(self, sample_rate_hz: float, frequency_hz: float,
                  n_channels: int | None = None) -> None:
        """Set the default ratio (one revolution time constant) and reinitialise.

        Parameters
        ----------
        sample_rate_hz : float
            Sample rate [Hz].
        frequency_hz : float
            Nominal blade-passing frequency [Hz].
        n_channels : int or None
            Number of channels (unchanged if None).
        """
        fs = check_value("KalmanHarmonicEstimator.sample_rate_hz", sample_rate_hz, "Hz")
        f = check_value("KalmanHarmonicEstimator.frequency_hz", frequency_hz, "Hz")
        if n_channels is not None:
            self.n_channels = int(n_channels)
        if self._q_over_r_user is None:
            n_rev = fs / f
            self.q_over_r = 2.0 / n_rev ** 2
        self._build()

    def reset(self, info: ControllerInfo) -> None:
        """Configure from a :class:`acsr.ControllerInfo` (one channel per sensor)."""
        self.n_skipped = 0
        self.configure(info.sample_rate_hz, info.nominal_frequency_hz, info.n_sensors)

    def _build(self) -> None:
        n, c = self.n_per_channel, self.n_channels
        r = self.measurement_std ** 2
        kf = KalmanFilter(dim_x=n * c, dim_z=c)
        kf.x = np.zeros(n * c)  # 1-D state (filterpy accepts it)
        kf.P = np.eye(n * c) * self.initial_std ** 2
        kf.Q = np.eye(n * c) * self.q_over_r * r  # random walk, eq: x_{n+1} = x_n + w
        kf.R = np.eye(c) * r
        kf.F = np.eye(n * c)
        kf.H = np.zeros((c, n * c))
        self.kf = kf
        self._q = self.q_over_r * r
        self._r = r
        self._n_steps = 0
        self._i0 = 1 if self.include_mean else 0
        self._row = np.zeros(n)
        if self.include_mean:
            self._row[0] = 1.0
        self._ph = np.empty(n)  # work space of the compiled update
        self._x_prior = np.zeros(n * c)
        kf.x_prior = self._x_prior
        self._y1 = np.empty(1)
        self._x_checked = self._P_checked = None  # the arrays _state() last accepted

    # ------------------------------------------------------------------ filter
    def row(self, phase: float) -> np.ndarray:
        """Measurement row ``h(phi) = [1, cos(k phi), sin(k phi), ...]`` [-], shape (n,)."""
        out = self._row.copy()
        fill_row(out, self.orders, float(phase), self._i0)
        return out

    def _state(self) -> tuple[np.ndarray, np.ndarray]:
        """filterpy's ``x`` and ``P`` as the compiled update needs them (1-D, float64,
        contiguous); replaced in the filter only if someone set other ones."""
        kf = self.kf
        x, P = kf.x, kf.P
        if x is self._x_checked and P is self._P_checked:
            return x, P
        if x.ndim != 1 or x.dtype != np.float64 or not x.flags.c_contiguous:
            x = kf.x = np.ascontiguousarray(x, dtype=float).reshape(-1)
        if P.dtype != np.float64 or not P.flags.c_contiguous:
            P = kf.P = np.ascontiguousarray(P, dtype=float)
        self._x_checked, self._P_checked = x, P
        return x, P

    def _measurement(self, measurement: Any) -> np.ndarray:
        if type(measurement) is np.ndarray and measurement.dtype == np.float64 \
                and measurement.shape == (self.n_channels,):
            return measurement
        if self.n_channels == 1 and isinstance(measurement, (float, int)):
            self._y1[0] = measurement
            return self._y1
        y = np.asarray(measurement, dtype=float).reshape(-1)
        if y.shape[0] < self.n_channels:
            raise ValueError(f"KalmanHarmonicEstimator: measurement has {y.shape[0]} entries, "
                             f"expected n_channels = {self.n_channels}")
        return y

    def predict(self) -> None:
        """Random-walk time update: ``x- = x``, ``P- = P + Q``."""
        kf = self.kf
        if self.use_filterpy_update:
            kf.predict()
            return
        x, P = self._state()
        _predict(x, P, self._x_prior, self._q)
        kf.x_prior = self._x_prior
        kf.P_prior = P  # alias; copied on inspection

    def update(self, measurement: Any, phase: float) -> np.ndarray:
        """Measurement update with ``y`` (shape (n_channels,)) at rotor phase ``phase`` [rad].

        Returns the posterior state ``x_post`` (a view; copy to keep).
        """
        y = self._measurement(measurement)
        kf = self.kf
        if self.use_filterpy_update:
            n = self.n_per_channel
            h = self.row(phase)
            H = np.zeros((self.n_channels, n * self.n_channels))
            for c in range(self.n_channels):
                H[c, c * n:(c + 1) * n] = h
            kf.update(y, H=H)
            return kf.x_post
        x, P = self._state()
        self._n_steps += 1
        _update(x, P, self._row, self._ph, y, float(phase), self.orders, self._i0, self._r,
                self._n_steps % 64 == 0)
        kf.x_post = x
        kf.P_post = P
        return x

    def step(self, measurement: Any, phase: float) -> np.ndarray:
        """``predict()`` then ``update(measurement, phase)``; returns ``x_post`` (a view).

        Unless ``use_filterpy_update``, one compiled call does both, in place on the
        filterpy filter's own ``x`` and ``P`` (``x_prior`` is kept in a buffer of the
        estimator: copy it to keep it across samples).
        """
        y = self._measurement(measurement)
        if not (math.isfinite(float(y.sum())) and math.isfinite(phase)):
            # a bad sample (NaN from a dropped-out sensor, a lost tachometer): time update
            # only, the estimate is not corrupted; counted in ``n_skipped``
            self.n_skipped = getattr(self, "n_skipped", 0) + 1
            self.predict()
            return self.kf.x
        if self.use_filterpy_update:
            self.predict()
            return self.update(y, phase)
        kf = self.kf
        x, P = self._state()
        self._n_steps += 1
        _kalman_step(x, P, self._x_prior, self._row, self._ph, y, float(phase), self.orders,
                     self._i0, self._q, self._r, self._n_steps % 64 == 0)
        kf.x_prior = self._x_prior
        kf.P_prior = P  # alias; copied on inspection
        kf.x_post = x
        kf.P_post = P
        return x

    # ------------------------------------------------------------------ accessors
    @property
    def x(self) -> np.ndarray:
        """Current state estimate, shape (n_channels * n,)."""
        return self.kf.x

    @property
    def x_prior(self) -> np.ndarray:
        """State after the last predict (copy)."""
        return np.array(self.kf.x_prior, copy=True)

    @property
    def x_post(self) -> np.ndarray:
        """State after the last update (copy)."""
        return np.array(self.kf.x_post, copy=True)

    @property
    def P(self) -> np.ndarray:
        """State covariance, sensor units squared (copy)."""
        return np.array(self.kf.P, copy=True)

    def _blocks(self) -> np.ndarray:
        return self.kf.x.reshape(self.n_channels, self.n_per_channel)

    def mean(self) -> np.ndarray:
        """Estimated mean per channel, sensor units, shape (n_channels,)."""
        if not self.include_mean:
            return np.zeros(self.n_channels)
        return self._blocks()[:, 0].copy()

    def phasors(self, x: np.ndarray | None = None) -> np.ndarray:
        """Complex phasors ``c_k = a_k - i b_k`` (signal ``Re{c_k e^{i k phi}}``),
        sensor units, shape (m, n_channels).

        Parameters
        ----------
        x : np.ndarray or None
            A state vector laid out as ``x`` (e.g. a sum or average of states); None: the
            current estimate.
        """
        i0 = self._i0
        x = self.kf.x if x is None else np.asarray(x, dtype=float).reshape(-1)
        if self.n_channels == 1:
            return (x[i0::2] - 1j * x[i0 + 1::2])[:, None]
        b = x.reshape(self.n_channels, self.n_per_channel)
        return (b[:, i0::2] - 1j * b[:, i0 + 1::2]).T.copy()

    def amplitude(self) -> np.ndarray:
        """Amplitude ``|c_k|`` per harmonic and channel, sensor units, shape (m, n_ch)."""
        return np.abs(self.phasors())

    def phase(self) -> np.ndarray:
        """Phase ``theta_k`` in ``A cos(k phi + theta_k)`` [rad], shape (m, n_ch)."""
        return np.angle(self.phasors())

    def phasor_covariance(self) -> np.ndarray:
        """Covariance of ``(a_k, b_k)`` per harmonic and channel, sensor units squared,
        shape (m, n_channels, 2, 2)."""
        n, i0 = self.n_per_channel, (1 if self.include_mean else 0)
        out = np.empty((len(self.harmonics), self.n_channels, 2, 2))
        P = self.kf.P
        for c in range(self.n_channels):
            for j in range(len(self.harmonics)):
                i = c * n + i0 + 2 * j
                out[j, c] = P[i:i + 2, i:i + 2]
        return out

    def amplitude_std(self) -> np.ndarray:
        """Approximate standard deviation of each amplitude estimate, sensor units,
        shape (m, n_channels) (trace of the 2x2 coefficient covariance / 2, square root)."""
        cov = self.phasor_covariance()
        return np.sqrt(0.5 * (cov[..., 0, 0] + cov[..., 1, 1]))

    def diagnostics(self) -> dict[str, Any]:
        """Current estimate: mean, amplitudes, phases, amplitude std, ratio."""
        return {
            "mean": self.mean(),
            "amplitude": self.amplitude(),
            "phase_rad": self.phase(),
            "amplitude_std": self.amplitude_std(),
            "q_over_r": self.q_over_r,
        }
