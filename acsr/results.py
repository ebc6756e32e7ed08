"""Simulation results: time, named signals, metadata, harmonic analysis, save/load.

A :class:`Result` holds the time vector ``time`` (n,) [s] and named signals, each
time-first: (n,) for a scalar signal, (n, k) for a multichannel one. ``result["F_net"]``
returns one. :func:`acsr.loop.simulate` records, at every sample time ``time[k]``:

* every plant output (``F_net`` [N], ``P1`` [Pa], ...) as its own signal;
* ``measurement`` (n, n_sensors): the sensor outputs plus noise/faults the controller
  reads at ``time[k]`` (at the next step);
* ``command`` (n, n_actuators) [N m]: the command held over the interval that ends at
  ``time[k]`` (zero-order hold);
* ``rotor_phase`` (n,) [rad]: the *unwrapped* blade-passing phase at ``time[k]``, and
  ``rotor_speed`` (n,) [rad/s] the blade-passing rate held over the interval.

Controller diagnostics are kept separately (``diagnostics``, on their own ``diagnostics_time``
grid, usually decimated). Files are ``.npz`` with the metadata as a JSON string inside;
no pickle is ever used.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any, Mapping, NamedTuple

import numpy as np

from acsr._io import atomic_path, pyplot, to_jsonable

__all__ = ["Result", "Harmonics", "harmonic_analysis", "phase_fourier"]

_TWO_PI = 2.0 * math.pi


class Harmonics(NamedTuple):
    """Harmonic content of a signal, sine convention ``y = mean + sum A_h sin(h phi + psi_h)``.

    Attributes
    ----------
    amplitude : np.ndarray
        Amplitude A_h of orders 1..n [signal unit], shape (n,) (or (n, k) multichannel).
    phase : np.ndarray
        Phase psi_h [rad] relative to the blade-passing phase phi (i.e. to the
        displacement input's fundamental), in (-pi, pi].
    """

    amplitude: np.ndarray
    phase: np.ndarray

    @property
    def phasor(self) -> np.ndarray:
        """Complex amplitude ``A_h exp(i psi_h)`` (sine convention)."""
        return self.amplitude * np.exp(1j * self.phase)

    @property
    def cosine_phasor(self) -> np.ndarray:
        """The same harmonics in the controllers' convention (``controllers._harmonic``):
        ``c_h`` with ``y = mean + sum Re{c_h exp(i h phi)}``, i.e. ``c_h = -i A_h
        exp(i psi_h)``. Secondary paths, controller weights (``controller.u``) and the
        Kalman estimator's phasors are in this convention; ratios of two phasors (a
        transfer function) are the same in both."""
        return -1j * self.phasor


def _window(phase: np.ndarray, revolutions: float) -> int:
    """First index of the last ``revolutions`` whole revolutions of an unwrapped phase."""
    if phase[-1] - phase[0] < _TWO_PI * revolutions * (1.0 - 1e-9):
        have = (phase[-1] - phase[0]) / _TWO_PI
        raise ValueError(f"last_revolutions = {revolutions} but the record spans only "
                         f"{have:.3f} revolutions")
    target = phase[-1] - _TWO_PI * revolutions
    # sample weights are the phase increment *into* each sample, so the window starts at
    # the sample after the one closest to ``target``
    i = int(np.searchsorted(phase, target))
    if i > 0 and abs(phase[i - 1] - target) < abs(phase[i] - target):
        i -= 1
    return i + 1


def harmonic_analysis(y: np.ndarray, phase: np.ndarray, n: int = 5,
                      last_revolutions: float = 10) -> tuple[Harmonics, np.ndarray]:
    """Fourier coefficients of ``y`` over its last whole revolutions of ``phase``.

    The integral ``(1/(pi R)) int (y - mean) exp(-i h phi) dphi`` over exactly the last
    ``R`` revolutions is evaluated by :func:`phase_fourier` (trapezoidal rule in the
    recorded phase, the window's start interpolated between samples, the mean removed by
    the same quadrature). For a constant speed with an integer number of samples per
    revolution this is the exact DFT of a signal periodic over the window (the two end
    samples carry half weight, so noise or drift is weighted slightly differently from an
    FFT of the window); otherwise the error is third order in the phase step (a large
    static force no longer leaks into the harmonics at non-integer samples per
    revolution); with a speed schedule it follows the recorded phase.

    Parameters
    ----------
    y : np.ndarray
        Samples, shape (m,) or (m, k) [any unit].
    phase : np.ndarray
        Unwrapped blade-passing phase at the same samples [rad], shape (m,), increasing.
    n : int
        Highest order returned [-].
    last_revolutions : float
        Number of whole revolutions at the end of the record to analyse [-].

    Returns
    -------
    Harmonics, np.ndarray
        Amplitude and phase of orders 1..n; the mean over the window [unit of y].
    """
    if n < 1 or int(n) != n:
        raise ValueError(f"n = {n!r} - must be a positive integer")
    y = np.asarray(y, dtype=float)
    phase = np.asarray(phase, dtype=float)
    if y.shape[0] != phase.shape[0] or phase.shape[0] < 3:
        raise ValueError(f"harmonic_analysis: y has {y.shape[0]} samples, phase "
                         f"{phase.shape[0]} (need equal, >= 3)")
    _window(phase, last_revolutions)  # checks the record is long enough
    start = max(phase[-1] - _TWO_PI * float(last_revolutions), phase[0])
    i0 = max(int(np.searchsorted(phase, start)) - 1, 0)  # the window and the sample before
    c, mean = phase_fourier(y[i0:], phase[i0:], np.array([start, phase[-1]]), int(n))
    z = c[0]
    mean = mean[0] if y.ndim > 1 else float(mean[0])
    phasor = 1j * z  # sine convention: A exp(i psi) = i z
    return Harmonics(np.abs(phasor), np.angle(phasor)), mean


def _exp_orders(ph: np.ndarray, n: int) -> np.ndarray:
    """``np.exp(-1j * np.outer(ph, orders)).T`` for orders 0..n, shape (n + 1, M), the
    same bits with less work: the product ``-1j * x`` of a real ``x`` is ``0 - x j`` (real
    part +0: ``-0 x + 0``), so the argument is built from ``-(h ph)`` directly, and order
    0's ``exp(-(0 ph) j)`` is ``1 - (0 ph) j`` (``cos 0``, ``sin(+-0)``) without an exp."""
    e = np.empty((n + 1, ph.shape[0]), complex)
    e[0].real = 1.0
    np.multiply(ph, -0.0, out=e[0].imag)  # -(0 ph)
    if n:
        arg = np.zeros((n, ph.shape[0]), complex)
        np.multiply(np.arange(1, n + 1, dtype=float)[:, None], ph, out=arg.imag)
        np.negative(arg.imag, out=arg.imag)
        np.exp(arg, out=e[1:])
    return e


def phase_fourier(y: np.ndarray, phase: np.ndarray, edges: np.ndarray, n: int
                  ) -> tuple[np.ndarray, np.ndarray]:
    """Fourier phasors of ``y`` over consecutive phase segments (cosine convention).

    For each segment ``[edges[j], edges[j+1]]`` [rad] and order ``h = 1..n``:
    ``c_h = (2 / span) int (y - mean) exp(-i h phi) dphi`` (so that
    ``y ~ mean + sum Re{c_h exp(i h phi)}``) and the segment mean, by the trapezoidal rule
    on the samples with ``y`` interpolated linearly at the edges. The mean is removed
    with the same quadrature (``int y e - mean int e``), so a constant leaks into no
    harmonic even when a segment does not start and end on samples.

    Parameters
    ----------
    y : np.ndarray
        Samples, shape (m,) or (m, k).
    phase : np.ndarray
        Unwrapped, increasing phase of the samples [rad], shape (m,).
    edges : np.ndarray
        Increasing segment edges within ``[phase[0], phase[-1]]`` [rad], shape (E,).
    n : int
        Highest order.

    Returns
    -------
    c : np.ndarray
        Phasors, shape (E - 1, n) or (E - 1, n, k).
    mean : np.ndarray
        Segment means, shape (E - 1,) or (E - 1, k).
    """
    y = np.asarray(y, dtype=float)
    y2 = y.reshape(y.shape[0], -1)
    phase = np.asarray(phase, dtype=float)
    edges = np.asarray(edges, dtype=float)
    pos = np.searchsorted(phase, edges)
    loc = pos + np.arange(edges.size)  # where the edges sit in the merged arrays
    # the samples with the edges inserted before ``pos`` (np.insert's result, without
    # its general-purpose set-up); the sums run along time in the last axis (rows of
    # orders and columns: long inner loops, the same operations on every element as
    # time-first arrays)
    kept = np.ones(phase.shape[0] + edges.size, dtype=bool)
    kept[loc] = False
    ph = np.empty(kept.shape[0])
    ph[loc] = edges
    ph[kept] = phase
    yy = np.empty((y2.shape[1], kept.shape[0]))  # (k, M)
    for j in range(y2.shape[1]):
        yy[j, loc] = np.interp(edges, phase, y2[:, j])
        yy[j, kept] = y2[:, j]
    e = _exp_orders(ph, int(n))  # (n + 1, M); order 0 = 1
    dph = np.diff(ph)
    # the interval integrals 0.5 (a[1:] + a[:-1]) dph, in place (the same operations in
    # the same order), summed into arrays whose first entry is the zero before the first
    trap_e = e[:, 1:] + e[:, :-1]  # int of e alone, per interval
    trap_e *= 0.5
    trap_e *= dph
    g = e[:, None, :] * yy[None, :, :]  # (n + 1, k, M)
    trap_g = g[..., 1:] + g[..., :-1]
    trap_g *= 0.5
    trap_g *= dph
    cum_e = np.empty(trap_e.shape[:-1] + (trap_e.shape[-1] + 1,), complex)
    cum_e[:, 0] = 0.0
    np.cumsum(trap_e, axis=-1, out=cum_e[:, 1:])
    cum_g = np.empty(trap_g.shape[:-1] + (trap_g.shape[-1] + 1,), complex)
    cum_g[..., 0] = 0.0
    np.cumsum(trap_g, axis=-1, out=cum_g[..., 1:])
    ie = (cum_e[:, loc[1:]] - cum_e[:, loc[:-1]]).T  # (E - 1, n + 1)
    ig = (cum_g[..., loc[1:]] - cum_g[..., loc[:-1]]).transpose(2, 0, 1)  # (E - 1, n + 1, k)
    span = np.diff(edges)
    mean = ig[:, 0, :].real / span[:, None]
    c = (ig[:, 1:, :] - mean[:, None, :] * ie[:, 1:, None]) / (span[:, None, None] / 2.0)
    if y.ndim == 1:
        return c[:, :, 0], mean[:, 0]
    return c, mean


class Result:
    """Time, named signals and metadata of one simulation.

    Parameters
    ----------
    time : np.ndarray
        Sample times [s], shape (n,).
    signals : Mapping[str, np.ndarray]
        Named signals, time-first, shape (n,) or (n, k).
    metadata : Mapping[str, Any]
        JSON-able description: ``plant``, ``controller``, ``scenario``,
        ``sample_rate_hz``, names of channels ...
    diagnostics_time : np.ndarray | None
        Times of the controller diagnostics [s], shape (m,).
    diagnostics : Mapping[str, np.ndarray] | None
        Controller diagnostic scalars, each shape (m,).
    """

    def __init__(self, time: np.ndarray, signals: Mapping[str, np.ndarray],
                 metadata: Mapping[str, Any] | None = None,
                 diagnostics_time: np.ndarray | None = None,
                 diagnostics: Mapping[str, np.ndarray] | None = None) -> None:
        self.time = np.asarray(time, dtype=float)
        n = self.time.shape[0]
        self.signals: dict[str, np.ndarray] = {}
        for name, value in signals.items():
            arr = np.asarray(value)
            if arr.shape[:1] != (n,):
                raise ValueError(f"Result signal {name!r} has shape {arr.shape}; expected "
                                 f"({n}, ...) to match time")
            self.signals[name] = arr
        self.metadata: dict[str, Any] = dict(metadata or {})
        self.diagnostics_time = (np.zeros(0) if diagnostics_time is None
                                 else np.asarray(diagnostics_time, dtype=float))
        self.diagnostics: dict[str, np.ndarray] = {
            k: np.asarray(v) for k, v in (diagnostics or {}).items()}
        m = self.diagnostics_time.shape[0]
        for k, v in self.diagnostics.items():
            if v.shape[:1] != (m,):
                raise ValueError(f"Result diagnostic {k!r} has shape {v.shape}; expected "
                                 f"({m},) to match diagnostics_time")

    # ---- access ----------------------------------------------------------------------
    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self.signals[name]
        except KeyError:
            if name in self.diagnostics:
                return self.diagnostics[name]
            raise KeyError(f"no signal {name!r}; available: {sorted(self.signals)}") from None

    def __contains__(self, name: object) -> bool:
        return name in self.signals

    @property
    def names(self) -> tuple[str, ...]:
        """Names of the recorded signals."""
        return tuple(self.signals)

    def __repr__(self) -> str:
        dur = self.time[-1] - self.time[0] if self.time.size else 0.0
        return (f"Result({self.time.size} samples, {dur:.3f} s, signals={list(self.signals)}, "
                f"controller={self.metadata.get('controller', {}).get('name')!r})")

    @property
    def failed(self) -> bool:
        """True for the partial result of a run that failed (``metadata["failed"]``; the
        error and its time are ``metadata["error"]`` and ``metadata["error_time_s"]``)."""
        return bool(self.metadata.get("failed", False))

    @property
    def sample_rate_hz(self) -> float:
        """Sample rate [Hz]."""
        if "sample_rate_hz" in self.metadata:
            return float(self.metadata["sample_rate_hz"])
        return 1.0 / float(np.median(np.diff(self.time)))

    def channel(self, name: str, index: int = 0) -> np.ndarray:
        """One channel of a (possibly multichannel) signal, shape (n,)."""
        arr = self[name]
        return arr if arr.ndim == 1 else arr[:, index]

    # ---- analysis --------------------------------------------------------------------
    def _phase(self) -> np.ndarray:
        if "rotor_phase" in self.signals:
            return self.signals["rotor_phase"]
        f = self.metadata.get("scenario", {}).get("frequency_hz")
        if f is None:
            raise ValueError("Result has no 'rotor_phase' signal and no scenario frequency")
        return _TWO_PI * float(f) * self.time

    def harmonics(self, signal: str, n: int = 5, last_revolutions: float = 10) -> Harmonics:
        """Amplitude and phase of orders 1..n of ``signal`` over whole revolutions.

        Parameters
        ----------
        signal : str
            Signal name, e.g. ``"F_net"``.
        n : int
            Highest order [-].
        last_revolutions : float
            Number of whole revolutions at the end of the record [-].

        Returns
        -------
        Harmonics
            ``amplitude`` [signal unit] and ``phase`` [rad, relative to the displacement
            input's fundamental], shape (n,) (or (n, k)).
        """
        h, _ = harmonic_analysis(self[signal], self._phase(), n, last_revolutions)
        return h

    def mean(self, signal: str, last_revolutions: float = 10) -> np.ndarray | float:
        """Mean of ``signal`` over the last whole revolutions [signal unit]: a float for a
        single-channel signal (shape (n,) or (n, 1)), else an array of shape (k,)."""
        _, m = harmonic_analysis(self[signal], self._phase(), 1, last_revolutions)
        if np.ndim(m) and np.size(m) == 1:
            return float(np.ravel(m)[0])
        return m

    def window(self, signal: str, last_revolutions: float = 10) -> np.ndarray:
        """Samples of ``signal`` in the last whole revolutions, shape (m,) or (m, k)."""
        i0 = _window(self._phase(), last_revolutions)
        return self[signal][i0:]

    def revolutions(self) -> float:
        """Number of blade-passing revolutions recorded [-]."""
        ph = self._phase()
        return float((ph[-1] - ph[0]) / _TWO_PI)

    # ---- persistence -----------------------------------------------------------------
    def save(self, path: str | Path) -> Path:
        """Write the result to ``path`` atomically and return ``path`` unchanged.

        The format is ``.npz`` (arrays plus a JSON metadata string, readable with
        ``allow_pickle=False``); a path without a suffix gets ``.npz`` appended, any other
        suffix (``x.json``, ``x.h5``) is refused rather than silently renamed. The file is
        written to a temporary file beside it and renamed over it (:func:`acsr._io.
        atomic_path`): a reader sees the old complete file or the new one, never a
        partial one. Object-dtype arrays (which only pickle could store) are refused.
        """
        path = Path(path)
        if not path.name:
            raise ValueError(f"Result.save: path = {str(path)!r} names no file")
        if path.suffix == "":
            path = path.with_name(path.name + ".npz")
        elif path.suffix != ".npz":
            raise ValueError(f"Result.save: {str(path)!r} - only the .npz format is written "
                             "(give a name ending in .npz, or none)")
        arrays: dict[str, np.ndarray] = {"time": self.time,
                                         "diagnostics_time": self.diagnostics_time}
        for k, v in self.signals.items():
            arrays[f"signal/{k}"] = v
        for k, v in self.diagnostics.items():
            arrays[f"diag/{k}"] = v
        for k, v in arrays.items():
            if np.asarray(v).dtype.kind not in "biufc":
                raise ValueError(f"Result.save: array {k!r} has dtype {np.asarray(v).dtype}; "
                                 "only numeric arrays are stored (no pickle)")
        arrays["metadata_json"] = np.array(json.dumps(to_jsonable(self.metadata, fallback=repr)))
        with atomic_path(path) as tmp:
            with open(tmp, "wb") as fh:
                np.savez_compressed(fh, **arrays)
        return path

    @classmethod
    def load(cls, path: str | Path) -> "Result":
        """Read a file written by :meth:`save`; every error names the file."""
        path = Path(path)
        if not path.exists() and path.suffix == "":
            path = path.with_name(path.name + ".npz")
        if not path.exists():
            raise FileNotFoundError(f"Result.load: no file {str(path)!r}")
        try:
            with np.load(path, allow_pickle=False) as data:
                files = set(data.files)
                missing = {"time", "diagnostics_time", "metadata_json"} - files
                if missing:
                    raise ValueError(f"not a Result file: missing {sorted(missing)}")
                signals = {k[len("signal/"):]: data[k] for k in data.files
                           if k.startswith("signal/")}
                diags = {k[len("diag/"):]: data[k] for k in data.files if k.startswith("diag/")}
                metadata = json.loads(str(data["metadata_json"]))
                return cls(data["time"], signals, metadata, data["diagnostics_time"], diags)
        except Exception as exc:  # zipfile.BadZipFile, EOFError, ValueError, KeyError ...
            raise ValueError(f"Result.load: {str(path)!r} is not a readable Result file "
                             f"({type(exc).__name__}: {exc})") from exc

    # ---- export ----------------------------------------------------------------------
    def _columns(self) -> list[tuple[str, np.ndarray]]:
        """Flat columns: a 1-D signal by its name, channel j of a (n, k) signal as
        ``name[j]``; non-numeric signals are refused."""
        cols: list[tuple[str, np.ndarray]] = [("time", self.time)]
        for name, arr in self.signals.items():
            if arr.dtype.kind not in "biuf":
                raise ValueError(f"Result signal {name!r} has dtype {arr.dtype}; only numeric "
                                 "signals can be exported")
            if arr.ndim == 1:
                cols.append((name, arr))
            else:
                flat = arr.reshape(arr.shape[0], -1)
                cols.extend((f"{name}[{j}]", flat[:, j]) for j in range(flat.shape[1]))
        return cols

    def units(self) -> dict[str, str]:
        """Units of the signals that have known ones: the loop's own (``time``
        [s], ``command`` [N m], ``rotor_phase`` [rad], ``rotor_speed`` [rad/s]) and any
        the plant recorded in ``metadata["units"]``."""
        out = {"time": "s", "command": "N m", "rotor_phase": "rad", "rotor_speed": "rad/s"}
        out.update({str(k): str(v) for k, v in dict(self.metadata.get("units", {})).items()})
        return {k: v for k, v in out.items() if k == "time" or k in self.signals}

    def to_dataframe(self):
        """The signals as a :class:`pandas.DataFrame` indexed by ``time`` [s] (one column
        per 1-D signal, ``name[j]`` per channel of a multichannel one). Needs pandas."""
        try:
            import pandas as pd
        except ImportError as exc:  # pragma: no cover - pandas is in the test/export extras
            raise ImportError("Result.to_dataframe needs pandas (pip install "
                              "'acsr[export]')") from exc
        cols = self._columns()
        df = pd.DataFrame({k: v for k, v in cols[1:]}, index=pd.Index(self.time, name="time"))
        df.attrs["units"] = self.units()
        return df

    def to_xarray(self):
        """The record as an :class:`xarray.Dataset`: coordinate ``time`` [s], one variable
        per signal (dims ``("time",)`` or ``("time", "<name>_channel")``), the controller
        diagnostics on their own ``diagnostics_time`` [s] coordinate (``diag_<name>``),
        ``units`` attributes where known (:meth:`units`) and the metadata as a JSON string
        attribute ``metadata_json`` (netCDF attributes hold no nested mappings). Needs
        xarray."""
        try:
            import xarray as xr
        except ImportError as exc:  # pragma: no cover - xarray is in the test/export extras
            raise ImportError("Result.to_xarray needs xarray (pip install "
                              "'acsr[export]')") from exc
        units = self.units()
        data = {}
        for name, arr in self.signals.items():
            if arr.dtype.kind not in "biuf":
                raise ValueError(f"Result signal {name!r} has dtype {arr.dtype}; only numeric "
                                 "signals can be exported")
            dims = ("time",) if arr.ndim == 1 else ("time",) + tuple(
                f"{name}_channel" if i == 1 else f"{name}_dim{i}" for i in range(1, arr.ndim))
            attrs = {"units": units[name]} if name in units else {}
            data[name] = xr.Variable(dims, arr, attrs)
        for name, arr in self.diagnostics.items():
            if arr.dtype.kind in "biuf":
                data[f"diag_{name}"] = xr.Variable(("diagnostics_time",) + tuple(
                    f"diag_{name}_dim{i}" for i in range(1, arr.ndim)), arr)
        coords = {"time": ("time", self.time, {"units": "s"}),
                  "diagnostics_time": ("diagnostics_time", self.diagnostics_time,
                                       {"units": "s"})}
        return xr.Dataset(data, coords=coords, attrs={
            "metadata_json": json.dumps(to_jsonable(self.metadata, fallback=repr))})

    def to_csv(self, path: str | Path) -> Path:
        """Write the signals as CSV atomically (temporary file, then rename): a header
        row (``time`` then the columns of :meth:`to_dataframe`), one row per sample,
        numbers with full precision (``repr`` of the float, so they read back exactly).
        The path is used as given; returns it."""
        import csv
        import io

        from acsr._io import atomic_write_text

        path = Path(path)
        cols = self._columns()
        buf = io.StringIO(newline="")
        w = csv.writer(buf)
        w.writerow([c[0] for c in cols])
        block = np.column_stack([c[1].astype(float) for c in cols])
        w.writerows([repr(float(v)) for v in row] for row in block)
        atomic_write_text(path, buf.getvalue())
        return path

    # ---- plotting --------------------------------------------------------------------
    def plot(self, signals: tuple[str, ...] | None = None, fig=None):
        """Plot signals against time, one axis each; return the matplotlib figure.

        Parameters
        ----------
        signals : tuple[str, ...] | None
            Names to plot; default ``F_net`` and ``command`` (those present).
        """
        plt = pyplot()
        if signals is None:
            signals = tuple(s for s in ("F_net", "command", "P1", "P2") if s in self.signals)
            signals = signals or self.names[:2]
        if fig is None:
            fig, axes = plt.subplots(len(signals), 1, sharex=True, squeeze=False,
                                     figsize=(8, 2.2 * len(signals)))
            axes = axes[:, 0]
        else:
            axes = fig.subplots(len(signals), 1, sharex=True, squeeze=False)[:, 0]
        for ax, name in zip(axes, signals):
            ax.plot(self.time, self[name], lw=0.8)
            ax.set_ylabel(name)
            ax.grid(True, alpha=0.3)
        axes[-1].set_xlabel("time [s]")
        title = self.metadata.get("controller", {}).get("name")
        if title:
            axes[0].set_title(str(title))
        return fig
