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

__all__ = ["simulate_batch"]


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
            args = (y0, 0.0, dt, cmds, taylor, params, rtol, scale, bound, max_steps,
                    outputs, status)
            if backend == "lanes_serial":
                LANES.lanes_batch_kernel_serial(*args)
            else:
                LANES.lanes_batch_kernel(*args, numba.get_num_threads())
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
