"""Batches of parameter-varied Resonant EHA plants in one compiled call.

:func:`simulate_batch` runs N :class:`plants.ResonantEHA` plants (any parameters, same
tolerance and drive) open loop, on the scalar kernel (:mod:`plants._eha_kernel`, one
``prange`` over the plants) or the SIMD lane kernel (:mod:`plants._eha_lanes`, same
results bit for bit). It takes from each plant only what the plant publishes for it:
``reset(scenario)``, ``parameter_vector``, ``error_scale``, ``divergence_bound``,
``rtol``, ``max_steps`` and ``diverged_error``. Throughput per backend:
``experiments.benchmark`` (docs/performance.md).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numba
import numpy as np

from acsr.params import check_value
from plants import _eha_kernel as K
from plants import _eha_lanes as LANES

if TYPE_CHECKING:
    from plants.eha import ResonantEHA

__all__ = ["LaneBlocks", "simulate_batch"]


def simulate_batch(plants: list["ResonantEHA"], scenario: Any, sample_rate_hz: float = 2000.0,
                   commands: np.ndarray | None = None, backend: str = "auto",
                   n_jobs: int = 2) -> tuple[np.ndarray, np.ndarray]:
    """Run N plants (different parameters, same options and drive) open loop.

    Parameters
    ----------
    plants : list of ResonantEHA
        The plants; they must share ``rtol`` and the state layout (any parameters,
        circuits and modes may differ).
    scenario : acsr.scenarios.Scenario
        Drive, duration and offset torque (constant speed or any schedule).
    sample_rate_hz : float
        Output / command-hold rate [Hz].
    commands : np.ndarray | None
        Torque per plant and sample [N m], shape (N, n); None = the scenario's offset.
    backend : {"auto", "lanes", "lanes_serial", "numba", "serial", "joblib"}
        ``lanes``: the SIMD kernel (:mod:`plants._eha_lanes`: 16 plants per vector
        lane block, one block per thread, the blocks' lanes sharing one pool of the
        plants in 250-sample segments, longest remaining work first; same results bit
        for bit) -- enclosed circuit, Dormand-Prince 5(4), no energy bookkeeping, plants
        sharing motor mode, shaft model and kink location;
        ``lanes_serial``: the same on one core; ``numba``: the scalar kernel, one compiled
        call with ``prange`` over the plants (all cores); ``serial``: the scalar kernel on
        one core; ``joblib``: ``n_jobs`` worker processes each running a serial compiled
        call on a share of the plants; ``auto`` (default): ``lanes`` where it applies and
        the batch fills at least three quarters of a lane block, else ``numba``.
    n_jobs : int
        Workers for ``joblib``.

    Returns
    -------
    (states, outputs) : tuple of np.ndarray
        Final states (N, N_STATE) and outputs (N, n, N_OUT) at the sample ends.

    Raises
    ------
    PlantDivergedError
        If any plant diverges (the first one, by index).
    """
    if not plants:
        raise ValueError("plants must be a non-empty list of ResonantEHA")
    backends = ("auto", "lanes", "lanes_serial", "numba", "serial", "joblib")
    if backend not in backends:
        raise ValueError(f"backend = {backend!r}: expected one of {backends}")
    fs = check_value("sample_rate_hz", sample_rate_hz, "Hz")
    n = int(round(scenario.duration_s * fs))
    if n < 1:
        raise ValueError(f"scenario.duration_s = {scenario.duration_s} s is shorter than one "
                         "sample")
    dt = 1.0 / fs
    t = np.arange(n) * dt
    phase0 = np.ascontiguousarray(scenario.phase(t), dtype=float)
    omega = np.ascontiguousarray(scenario.interval_rates(t, dt), dtype=float)
    orders, amps, phases = (np.ascontiguousarray(np.asarray(v, dtype=float))
                            for v in (scenario.orders, scenario.amplitudes, scenario.phases))
    m = len(plants)
    if commands is None:
        cmds = np.full((m, n), float(getattr(scenario, "offset_torque_nm", -1.0)))
    else:
        cmds = np.ascontiguousarray(np.asarray(commands, dtype=float))
        if cmds.shape != (m, n):
            raise ValueError(f"commands has shape {cmds.shape}, expected ({m}, {n}) [N m]")
    rtol = plants[0].rtol
    for i, p in enumerate(plants):
        if p.rtol != rtol or p.max_steps != plants[0].max_steps:
            raise ValueError(
                f"plants[{i}] has rtol = {p.rtol} and max_steps = {p.max_steps}, plants[0] "
                f"{rtol} and {plants[0].max_steps}: a batch integrates all plants with one "
                f"tolerance and one step limit")
    y0 = np.ascontiguousarray(np.stack([p.reset(scenario) for p in plants]))
    params = np.ascontiguousarray(np.stack([p.parameter_vector for p in plants]))
    scale = np.ascontiguousarray(np.stack([p.error_scale for p in plants]))
    bound = np.ascontiguousarray(np.stack([p.divergence_bound for p in plants]))
    max_steps = plants[0].max_steps
    outputs = np.empty((m, n, K.N_OUT))
    status = np.zeros((m, 2), dtype=np.int64)
    if backend in ("auto", "lanes", "lanes_serial"):
        taylor, low = LANES.drive_taylor_table(dt, phase0, omega, orders, amps, phases)
        why = LANES.lanes_supported(params, np.array([low]))
        if not why and backend == "auto" and 4 * m < 3 * LANES.NL:
            # below three quarters of a block the idle lanes cost more than the SIMD
            # gains (experiments.benchmark, docs/performance.md)
            why = ("a batch filling less than three quarters of a lane block runs faster "
                   "on the scalar prange")
        if why and backend != "auto":
            raise ValueError(f"backend = {backend!r} cannot run this batch: {why}")
        if not why:
            args = (y0, np.zeros(m, dtype=np.int64), 0.0, dt, cmds, taylor, params, rtol,
                    scale, bound, max_steps, outputs, status)
            seg = int(LANES.SEGMENT_SAMPLES)
            if backend == "lanes_serial":
                LANES.lanes_batch_kernel_serial(*args, seg)
            else:
                LANES.lanes_batch_kernel(*args, int(numba.get_num_threads()), seg)
        else:
            backend = "numba"
    if backend == "numba":
        K.batch_kernel(y0, 0.0, dt, cmds, phase0, omega, orders, amps, phases, params, rtol,
                       scale, bound, max_steps, outputs, status)
    elif backend == "serial":
        K.batch_kernel_serial(y0, 0.0, dt, cmds, phase0, omega, orders, amps, phases, params,
                              rtol, scale, bound, max_steps, outputs, status)
    elif backend == "joblib":
        from joblib import Parallel, delayed

        chunks = np.array_split(np.arange(m), max(1, int(n_jobs)))

        def work(ix: np.ndarray):
            yy = y0[ix].copy()
            oo = np.empty((ix.size, n, K.N_OUT))
            st = np.zeros((ix.size, 2), dtype=np.int64)
            K.batch_kernel_serial(yy, 0.0, dt, cmds[ix], phase0, omega, orders, amps, phases,
                                  params[ix], rtol, scale[ix], bound[ix], max_steps, oo, st)
            return ix, yy, oo, st

        for ix, yy, oo, st in Parallel(n_jobs=int(n_jobs))(delayed(work)(c) for c in chunks
                                                           if c.size):
            y0[ix], outputs[ix], status[ix] = yy, oo, st
    bad = np.flatnonzero(status[:, 0] != 0)
    if bad.size:
        i = int(bad[0])
        k = int(status[i, 1])
        raise plants[i].diverged_error(int(status[i, 0]), k * dt, y0[i])
    return y0, outputs


class LaneBlocks:
    """Blocks of many runs' plants advanced together on the lane kernel, each run on its
    own time base: what a block-stepped closed loop (``acsr.simulate``) asks of
    :meth:`ResonantEHA.advance_many` with ``first_index``, for many runs at once.

    The runs share one drive (``phase0``, ``omega`` per sample of the run [rad, rad/s],
    ``orders``, ``amplitudes`` [m], ``phases`` [rad]), ``dt`` [s] and ``t0`` [s]; the
    drive's Taylor table (:func:`plants._eha_lanes.drive_taylor_table`) is built once for
    the whole run here. :meth:`advance` takes, per plant, its state at its own first
    sample ``first[j]`` and advances all of them to the common sample ``stop``
    (:func:`_lanes_block_serial`: one lane block on one core; the lane loop equals the
    scalar kernel bit for bit, ``tests/test_eha_lanes.py``, and here each plant starts at
    its own sample on the run's time base, ``tests/test_lane_block.py``).
    """

    def __init__(self, t0: float, dt: float, phase0: np.ndarray, omega: np.ndarray,
                 orders: np.ndarray, amplitudes: np.ndarray, phases: np.ndarray) -> None:
        self.t0 = check_value("t0", t0, "s", "finite")
        self.dt = check_value("dt", dt, "s")
        ph = np.ascontiguousarray(np.asarray(phase0, dtype=float).reshape(-1))
        om = np.ascontiguousarray(np.asarray(omega, dtype=float).reshape(-1))
        if ph.shape != om.shape:
            raise ValueError(f"LaneBlocks: phase0 {ph.shape} and omega {om.shape} differ "
                             "in length [samples]")
        o, a, f = (np.ascontiguousarray(np.asarray(v, dtype=float).reshape(-1))
                   for v in (orders, amplitudes, phases))
        self.n = ph.shape[0]
        self.taylor, self.low_degree = LANES.drive_taylor_table(self.dt, ph, om, o, a, f)
        self._out = np.empty((0, self.n, K.N_OUT))
        self._stacks: dict[tuple[int, ...], tuple] = {}

    def why_not(self, plants: list["ResonantEHA"]) -> str:
        """'' when the lane kernel takes ``plants`` on this drive in one call, else why
        not (the caller then advances them one by one)."""
        try:
            p0 = plants[0]
            for i, p in enumerate(plants):
                if p.rtol != p0.rtol or p.max_steps != p0.max_steps:
                    return (f"plants[{i}] has rtol = {p.rtol}, max_steps = {p.max_steps}; "
                            f"plants[0] {p0.rtol}, {p0.max_steps}")
            params = np.stack([p.parameter_vector for p in plants])
        except (AttributeError, TypeError, ValueError, IndexError) as exc:
            return f"not a list of ResonantEHA plants ({type(exc).__name__}: {exc})"
        return LANES.lanes_supported(params, np.array([self.low_degree]))

    def advance(self, plants: list["ResonantEHA"], states: np.ndarray, first: np.ndarray,
                stop: int, commands: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Advance ``plants[j]`` from sample ``first[j]`` (state ``states[j]``) to sample
        ``stop`` with ``commands[j, k]`` [N m] held over sample ``k`` (shape
        (len(plants), stop); columns before ``first[j]`` are not read). The caller checks
        :meth:`why_not` first.

        Returns ``(states, outputs, status)``: final states (m, N_STATE), outputs
        (m, stop, N_OUT) with rows ``first[j] .. stop - 1`` written (a view of a buffer
        the next call overwrites), and per plant
        ``(code, sample)`` (code 0: reached ``stop``; else the kernel's failure code at
        that sample, as :meth:`ResonantEHA.diverged_error` takes it)."""
        m = len(plants)
        if not 0 < stop <= self.n:
            raise ValueError(f"stop = {stop}: expected 1 .. {self.n} [samples]")
        y0 = np.array(states, dtype=float).reshape(m, K.N_STATE)
        fi = np.ascontiguousarray(np.asarray(first, dtype=np.int64).reshape(m))
        cmds = np.ascontiguousarray(np.asarray(commands, dtype=float))
        if cmds.shape != (m, stop):
            raise ValueError(f"commands has shape {cmds.shape}, expected ({m}, {stop}) [N m]")
        p0 = plants[0]
        params, scale, bound = self._rows(plants)
        # outputs indexed by the run's sample: one buffer for the whole run, reused
        # (rows first .. stop - 1 written; the caller copies them before the next call)
        if self._out.shape[0] < m:
            self._out = np.empty((m, self.n, K.N_OUT))
        outputs = self._out[:m]
        status = np.zeros((m, 2), dtype=np.int64)
        _lanes_block_serial(y0, fi, self.t0, self.dt, cmds, self.taylor[:stop], params,
                            float(p0.rtol), scale, bound, int(p0.max_steps), outputs, status)
        return y0, outputs[:, :stop], status

    def _rows(self, plants: list["ResonantEHA"]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The stacked parameter vectors, error scales and bounds of ``plants`` (kept for
        the last few plant lists: a closed loop asks for the same plants every block)."""
        key = tuple(id(p) for p in plants)
        hit = self._stacks.get(key)
        if hit is None or any(a is not b for a, b in zip(hit[0], plants)):
            if len(self._stacks) >= 16:
                self._stacks.clear()
            hit = self._stacks[key] = (
                list(plants),
                np.ascontiguousarray(np.stack([p.parameter_vector for p in plants])),
                np.ascontiguousarray(np.stack([p.error_scale for p in plants])),
                np.ascontiguousarray(np.stack([p.divergence_bound for p in plants])))
        return hit[1], hit[2], hit[3]


def _lanes_block_serial(y0: np.ndarray, first: np.ndarray, t0: float, dt: float,
                        commands: np.ndarray, taylor: np.ndarray, params: np.ndarray,
                        rtol: float, scale: np.ndarray, bound: np.ndarray, max_steps: int,
                        outputs: np.ndarray, status: np.ndarray) -> None:
    """:func:`plants._eha_lanes.lanes_batch_kernel_serial` with plant ``i`` starting at
    sample ``first[i]`` of a run started at ``t0`` (sample ``k`` starts at ``t0 + k dt``,
    the run's own time base, as ``advance_many(first_index=k)`` computes it: the step
    ends depend on the absolute times) and running to ``commands.shape[1]``; the same
    compiled specialisation as :func:`simulate_batch`'s (no compilation of its own).
    ``y0`` in: the states at the first samples, out: the final (or failing) states;
    ``status[i]`` = (code, sample)."""
    LANES.lanes_batch_kernel_serial(y0, np.ascontiguousarray(first, dtype=np.int64), float(t0),
                                    float(dt), commands, taylor, params, float(rtol), scale,
                                    bound, int(max_steps), outputs, status,
                                    int(LANES.SEGMENT_SAMPLES))
