"""Kalman estimate of the mean and the harmonic cosine/sine coefficients of a signal."""

from __future__ import annotations

import math
from typing import Any, Sequence

import numpy as np
from filterpy.kalman import KalmanFilter

from acsr.params import check_value
from acsr.protocols import ControllerInfo

__all__ = ["KalmanHarmonicEstimator"]


class KalmanHarmonicEstimator:
    """Random-walk Kalman filter on the Fourier coefficients of a measured signal.

    For each channel the state is ``[c0, a_1, b_1, ..., a_m, b_m]`` and the measurement
    model is ``y = c0 + sum_k a_k cos(k phi) + b_k sin(k phi) + v`` with ``phi`` the
    blade-passing (tachometer) phase: the measurement row ``h(phi)`` is built from the
    rotor phase each sample. Each coefficient is a random walk, ``x_{n+1} = x_n + w``
    (``F = I``, ``Q = q I``), and ``v`` has variance ``r`` (``R = r``).

    The filter is a ``filterpy.kalman.KalmanFilter`` (``self.kf``: ``x``, ``P``, ``Q``,
    ``R``, ``x_prior``, ``x_post``, ``P_prior``, ``P_post`` as filterpy names them). The
    per-sample update uses the same equations written for a scalar measurement per
    channel, which is 3x faster than ``kf.update``; ``use_filterpy_update=True`` calls
    filterpy itself (the tests check both agree).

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
        self._P_flat = kf.P.reshape(-1)  # view: diagonal = [:: n + 1]
        self._row = np.empty(n)
        if self.include_mean:
            self._row[0] = 1.0

    # ------------------------------------------------------------------ filter
    def row(self, phase: float) -> np.ndarray:
        """Measurement row ``h(phi) = [1, cos(k phi), sin(k phi), ...]`` [-], shape (n,)."""
        kp = self.orders * phase
        out = self._row
        i0 = 1 if self.include_mean else 0
        out[i0::2] = np.cos(kp)
        out[i0 + 1::2] = np.sin(kp)
        return out.copy()

    def predict(self) -> None:
        """Random-walk time update: ``x- = x``, ``P- = P + Q``."""
        if self.use_filterpy_update:
            self.kf.predict()
            return
        kf = self.kf
        if self._P_flat.base is not kf.P and self._P_flat.base is not kf.P.base:
            self._P_flat = kf.P.reshape(-1)  # kf.P was replaced by the user
        self._P_flat[:: kf.P.shape[0] + 1] += self._q  # P- = F P F' + Q with F = I
        kf.x_prior = kf.x.copy()
        kf.P_prior = kf.P  # alias; copied on inspection

    def update(self, measurement: Any, phase: float) -> np.ndarray:
        """Measurement update with ``y`` (shape (n_channels,)) at rotor phase ``phase`` [rad].

        Returns the posterior state ``x_post`` (a view; copy to keep).
        """
        y = np.asarray(measurement, dtype=float).reshape(-1)
        h = self.row(phase)
        kf, n = self.kf, self.n_per_channel
        if self.use_filterpy_update:
            H = np.zeros((self.n_channels, n * self.n_channels))
            for c in range(self.n_channels):
                H[c, c * n:(c + 1) * n] = h
            kf.update(y, H=H)
            return kf.x_post
        x, P = kf.x, kf.P
        if self.n_channels == 1:
            Ph = P @ h
            S = float(h @ Ph) + self._r          # S = H P- H' + R
            K = Ph / S                            # K = P- H' S^-1
            x += K * (y[0] - float(h @ x))        # x+ = x- + K (y - H x-)
            P -= np.outer(K, Ph)                  # P+ = (I - K H) P-
        for c in range(self.n_channels if self.n_channels > 1 else 0):
            s = slice(c * n, (c + 1) * n)
            Pc = P[s, s]
            Ph = Pc @ h
            S = float(h @ Ph) + self._r          # S = H P- H' + R
            K = Ph / S                            # K = P- H' S^-1
            x[s] += K * (y[c] - float(h @ x[s]))  # x+ = x- + K (y - H x-)
            Pc -= np.outer(K, Ph)                 # P+ = (I - K H) P-
        self._n_steps += 1
        if self._n_steps % 64 == 0:
            P[...] = 0.5 * (P + P.T)
        kf.x_post = x
        kf.P_post = P
        return x

    def step(self, measurement: Any, phase: float) -> np.ndarray:
        """``predict()`` then ``update(measurement, phase)``; returns ``x_post``."""
        self.predict()
        return self.update(measurement, phase)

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

    def phasors(self) -> np.ndarray:
        """Complex phasors ``c_k = a_k - i b_k`` (signal ``Re{c_k e^{i k phi}}``),
        sensor units, shape (m, n_channels)."""
        i0 = 1 if self.include_mean else 0
        if self.n_channels == 1:
            x = self.kf.x
            return (x[i0::2] - 1j * x[i0 + 1::2])[:, None]
        b = self._blocks()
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
