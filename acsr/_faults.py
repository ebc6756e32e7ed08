"""The one place where a scenario's noise and faults act on a run (used by acsr.loop).

:class:`FaultModel` turns a :class:`~acsr.scenarios.Scenario`'s measurement noise and
:class:`~acsr.scenarios.Fault` list into what the controller reads and what the plant
receives, for both the closed loop (one sample at a time) and the open loop (whole
blocks), with the same code:

* measurement at ``t_k`` (k = 0..n): the true sensor outputs ``hist[k]`` (delayed by
  a latency fault), times the sensor gains, plus the biases (dropout, NaN and spikes are
  gains/biases), plus the noise, clipped by saturation, replaced by the held value of a
  stuck channel;
* tachometer readings at ``t_k`` (k = 0..n-1): the true unwrapped phase plus slips,
  frozen by a loss; the rate, zeroed or scaled;
* torque reaching the plant over interval k: the command times the actuator gains
  (dead / runs free = 0, polarity = -1) plus the biases, or the held torque of a stuck
  actuator.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from acsr.scenarios import SPIKE_FRACTION, Fault, Scenario


def _cols(f: Fault, n: int, what: str) -> slice:
    if f.channel is None:
        return slice(None)
    if f.channel >= n:
        raise ValueError(f"Fault {f.kind!r}: channel = {f.channel} but the plant has only "
                         f"{n} {what} channel(s) (indices 0..{n - 1})")
    return slice(f.channel, f.channel + 1)


class _LazyGenerator:
    """``np.random.default_rng(seed)``, made on the first draw (spike faults only)."""

    def __init__(self, seed: Any) -> None:
        self._seed = seed
        self._rng: np.random.Generator | None = None

    def __getattr__(self, name: str) -> Any:
        if self._rng is None:
            self._rng = np.random.default_rng(self._seed)
        return getattr(self._rng, name)


class FaultModel:
    """Noise and faults of one run (see module docstring).

    Parameters
    ----------
    scenario : Scenario
        Noise level, seed and faults.
    t_meas : np.ndarray
        Measurement instants t_0..t_n [s], shape (n + 1,).
    t_cmd : np.ndarray
        Sample (command) instants t_0..t_{n-1} [s], shape (n,).
    phase : np.ndarray
        True unwrapped blade-passing phase at ``t_cmd`` [rad], shape (n,).
    omega : np.ndarray
        True rate held over each interval [rad/s], shape (n,).
    n_sensors, n_actuators : int
        Channel counts.
    dt : float
        Sample interval [s].
    offset_nm : float
        The scenario's offset torque [N m] (held by an actuator stuck from t = 0).
    """

    def __init__(self, scenario: Scenario, t_meas: np.ndarray, t_cmd: np.ndarray,
                 phase: np.ndarray, omega: np.ndarray, n_sensors: int, n_actuators: int,
                 dt: float, offset_nm: float) -> None:
        n1, n = len(t_meas), len(t_cmd)
        ns, na = n_sensors, n_actuators
        self._dt = float(dt)
        # noise first, from the scenario's generator (same draws as before faults existed);
        # the generators are made only when drawn from (each costs ~30 us)
        self.noise = (np.random.default_rng(scenario.seed).normal(0.0, scenario.noise, (n1, ns))
                      if scenario.noise > 0 else None)
        spike_rng = _LazyGenerator([scenario.seed, 1])
        self.gain = self.bias = self.lo = self.hi = self.delay = None
        self.stuck: list[tuple[int, int, slice]] = []  # (k_on, k_off, cols)
        self.a_gain = self.a_bias = None
        self.a_stuck: list[tuple[int, int, slice]] = []
        self.tach_phase = phase
        self.tach_speed = omega
        self.has_tach = False
        self.offset_nm = float(offset_nm)
        self.windows: list[dict[str, Any]] = []
        for f in scenario.faults:
            target = f.target
            self.windows.append({"kind": f.kind, "start_s": f.time_s,
                                 "end_s": f.end_s, "channel": f.channel, "value": f.value})
            if target == "sensor":
                on = f.active(t_meas)
                cols = _cols(f, ns, "sensor")
                self._sensor(f, on, cols, n1, ns, spike_rng)
            elif target == "tachometer":
                self._tach(f, f.active(t_cmd), phase)
            else:
                on = f.active(t_cmd)
                cols = _cols(f, na, "actuator")
                self._actuator(f, on, cols, n, na)
        self.has_sensor_faults = any(a is not None for a in
                                     (self.gain, self.bias, self.lo, self.delay)) or \
            bool(self.stuck)
        self.has_actuator_faults = self.a_gain is not None or self.a_bias is not None or \
            bool(self.a_stuck)
        self._hold: dict[int, np.ndarray] = {}  # stuck sensor values by onset
        self._a_hold: dict[int, np.ndarray] = {}

    # ---------------------------------------------------------------- set-up
    def _ones(self, name: str, shape: tuple[int, int], fill: float) -> np.ndarray:
        arr = getattr(self, name)
        if arr is None:
            arr = np.full(shape, fill)
            setattr(self, name, arr)
        return arr

    def _sensor(self, f: Fault, on: np.ndarray, cols: slice, n1: int, ns: int,
                rng: np.random.Generator) -> None:
        k = f.kind
        if k in ("sensor_gain", "sensor_polarity", "sensor_dropout", "sensor_nan"):
            g = {"sensor_gain": f.value, "sensor_polarity": -1.0}.get(k, 0.0)
            self._ones("gain", (n1, ns), 1.0)[on, cols] *= g
        if k in ("sensor_bias", "sensor_dropout", "sensor_nan", "sensor_spikes"):
            b = self._ones("bias", (n1, ns), 0.0)
            if k == "sensor_spikes":
                rows = np.flatnonzero(on)
                hit = rows[rng.random(rows.size) < SPIKE_FRACTION]
                sign = rng.choice((-1.0, 1.0), size=hit.size)
                b[hit, cols] += (f.value * sign)[:, None]
            else:
                b[on, cols] += math.nan if k == "sensor_nan" else f.value
        if k == "sensor_saturation":
            lo = self._ones("lo", (n1, ns), -math.inf)
            hi = self._ones("hi", (n1, ns), math.inf)
            lo[on, cols] = np.maximum(lo[on, cols], -f.value)
            hi[on, cols] = np.minimum(hi[on, cols], f.value)
        if k == "sensor_latency":
            d = self._ones("delay", (n1, ns), 0).astype(int)
            self.delay = d
            d[on, cols] += int(round(f.value / self._dt))
        if k == "sensor_stuck":
            rows = np.flatnonzero(on)
            if rows.size:
                self.stuck.append((int(rows[0]), int(rows[-1]) + 1, cols))

    def _tach(self, f: Fault, on: np.ndarray, phase: np.ndarray) -> None:
        if not on.any():
            return
        if not self.has_tach:
            self.tach_phase = np.array(self.tach_phase, dtype=float)
            self.tach_speed = np.array(self.tach_speed, dtype=float)
            self.has_tach = True
        if f.kind == "tach_phase_slip":
            self.tach_phase[on] += f.value
        elif f.kind == "tach_loss":
            k0 = int(np.flatnonzero(on)[0])
            self.tach_phase[on] = self.tach_phase[k0 - 1] if k0 else self.tach_phase[0]
            self.tach_speed[on] = 0.0
        elif f.kind == "tach_zero_speed":
            self.tach_speed[on] = 0.0
        else:  # tach_implausible_speed
            self.tach_speed[on] *= f.value

    def _actuator(self, f: Fault, on: np.ndarray, cols: slice, n: int, na: int) -> None:
        k = f.kind
        if k in ("actuator_gain", "actuator_dead", "actuator_free", "actuator_polarity"):
            g = {"actuator_gain": f.value, "actuator_polarity": -1.0}.get(k, 0.0)
            self._ones("a_gain", (n, na), 1.0)[on, cols] *= g
        elif k == "actuator_bias":
            self._ones("a_bias", (n, na), 0.0)[on, cols] += f.value
        else:  # actuator_stuck
            rows = np.flatnonzero(on)
            if rows.size:
                self.a_stuck.append((int(rows[0]), int(rows[-1]) + 1, cols))

    # ---------------------------------------------------------------- measurement
    def _raw(self, k0: int, k1: int, hist: np.ndarray) -> np.ndarray:
        """Measurement rows k0..k1-1 without stuck channels, shape (k1 - k0, n_s)."""
        if self.delay is None:
            m = np.array(hist[k0:k1], dtype=float)
        else:
            rows = np.maximum(np.arange(k0, k1)[:, None] - self.delay[k0:k1], 0)
            m = hist[rows, np.arange(hist.shape[1])[None, :]].astype(float)
        if self.gain is not None:
            m *= self.gain[k0:k1]
        if self.bias is not None:
            m += self.bias[k0:k1]
        if self.noise is not None:
            m += self.noise[k0:k1]
        if self.lo is not None:
            np.clip(m, self.lo[k0:k1], self.hi[k0:k1], out=m)
        return m

    def measure(self, k0: int, k1: int, hist: np.ndarray) -> np.ndarray:
        """Measurements at t_k0..t_{k1-1} from the true sensor outputs ``hist`` (rows
        0..k1-1 filled), shape (k1 - k0, n_s)."""
        m = self._raw(k0, k1, hist)
        for on, off, cols in self.stuck:
            a, b = max(on, k0), min(off, k1)
            if a < b:
                if on not in self._hold:  # the reading before the onset is held
                    self._hold[on] = (self._raw(on - 1, on, hist)[0] if on > 0
                                      else self._raw(0, 1, hist)[0])
                m[a - k0:b - k0, cols] = self._hold[on][cols]
        return m

    def measure_one(self, k: int, hist: np.ndarray) -> np.ndarray:
        """Measurement at t_k, shape (n_s,) (the fast path of :meth:`measure`)."""
        if not self.has_sensor_faults:
            return hist[k] if self.noise is None else hist[k] + self.noise[k]
        return self.measure(k, k + 1, hist)[0]

    # ---------------------------------------------------------------- actuator
    def applied(self, k0: int, k1: int, commands: np.ndarray, before: np.ndarray | None = None
                ) -> np.ndarray:
        """Torque reaching the plant over intervals k0..k1-1 for ``commands`` rows
        k0..k1-1 (shape (k1 - k0, n_a)) [N m]; ``before`` is the applied torque of interval
        k0 - 1 (held by an actuator that sticks at k0; None = the offset)."""
        ua = np.array(commands, dtype=float)
        if self.a_gain is not None:
            ua *= self.a_gain[k0:k1]
        if self.a_bias is not None:
            ua += self.a_bias[k0:k1]
        for on, off, cols in self.a_stuck:
            a, b = max(on, k0), min(off, k1)
            if a < b:
                if on not in self._a_hold:
                    if on == 0:
                        self._a_hold[on] = np.full(ua.shape[1], self.offset_nm)
                    elif on - 1 >= k0:
                        self._a_hold[on] = ua[on - 1 - k0].copy()
                    else:
                        self._a_hold[on] = (np.full(ua.shape[1], self.offset_nm)
                                            if before is None else np.array(before, float))
                ua[a - k0:b - k0, cols] = self._a_hold[on][cols]
        return ua
