"""Controller timings for experiments.benchmark: QP update [ms], estimator + FxLMS step [us]."""

from __future__ import annotations

import time
from typing import Any

import numpy as np

__all__ = ["controller_timings"]


def _info():
    from acsr.loop import controller_info
    from acsr.scenarios import Scenario
    from plants.linear import SingleDOF
    from plants.linear_plant import LinearPlant

    return controller_info(LinearPlant(SingleDOF.table_6_1()), Scenario(), 2000.0)


def controller_timings(quick: bool = False, seed: int = 0) -> dict[str, Any]:
    """Median wall times of the controllers' per-call work on this machine.

    ``qp_update_ms_median``: one :class:`controllers.QPAllocator` block update (parameter
    refresh + warm-started CLARABEL re-solve of the DPP problem + unpacking), 5 harmonics,
    one actuator, on the linear proof-of-concept model's info; the disturbance phasor is
    perturbed each update so that the solver does real work.
    ``estimator_fxlms_step_us_median``: one :meth:`controllers.FxLMS.step` (Kalman
    estimator update of 11 states + weight update + projection check + synthesis) per
    sample; ``kalman_step_us_median``: the estimator alone; ``hhc_step_us_median``: an
    HHC sample between block updates; ``fxlms_identified_step_us_median``: an FxLMS
    sample with the secondary path identified online (a second, identical Kalman filter
    on the command). Targets (issue 4): 5 ms and 50 us.

    Parameters
    ----------
    quick : bool
        Fewer repetitions.
    seed : int
        Seed of the random phasors and measurements.
    """
    from controllers import HHC, FxLMS, KalmanHarmonicEstimator, QPAllocator, SecondaryPath

    rng = np.random.default_rng(seed)
    info = _info()
    n_qp = 15 if quick else 200
    n_step = 2000 if quick else 20000
    qp = QPAllocator()
    qp.reset(info)
    z0 = np.array([1500 + 300j, 2600, 500j, 280, 130])[:, None]
    w = 2 * np.pi * 20.0
    qp_times = []
    for i in range(n_qp + 3):
        z = z0 * (1.0 + 0.05 * rng.normal()) * np.exp(0.05j * rng.normal())
        t0 = time.perf_counter()
        qp._update(0.0, w, z)
        if i >= 3:  # the first solves (cvxpy backend: its one-off canonicalisation)
            qp_times.append(time.perf_counter() - t0)

    def per_step(ctl, n):
        ctl.reset(info)
        phases = (w * np.arange(n) / info.sample_rate_hz) % (2 * np.pi)
        ys = 1000.0 * np.cos(phases) + rng.normal(0, 10.0, n)
        out = np.empty(n)
        for i in range(n):
            t0 = time.perf_counter()
            ctl.step(i / info.sample_rate_hz, phases[i], w, ys[i:i + 1])
            out[i] = time.perf_counter() - t0
        return out[n // 10:]  # after start-up

    fx = per_step(FxLMS(start_revolutions=0.0), n_step)
    hhc = per_step(HHC(), n_step)
    fx_id = per_step(FxLMS(start_revolutions=0.0, secondary_path=SecondaryPath(identify="rls")),
                     n_step)
    est = KalmanHarmonicEstimator()
    est.reset(info)
    kt = np.empty(n_step)
    for i in range(n_step):
        t0 = time.perf_counter()
        est.step(np.array([rng.normal()]), 0.0628 * i)
        kt[i] = time.perf_counter() - t0
    return {
        "qp_update_ms_median": 1e3 * float(np.median(qp_times)),
        "qp_update_ms_p90": 1e3 * float(np.percentile(qp_times, 90)),
        "qp_solver": qp.solver,
        "qp_backend": qp.backend,  # "clarabel": the conic form solved directly
        "estimator_fxlms_step_us_median": 1e6 * float(np.median(fx)),
        "kalman_step_us_median": 1e6 * float(np.median(kt)),
        "hhc_step_us_median": 1e6 * float(np.median(hhc)),
        "fxlms_identified_step_us_median": 1e6 * float(np.median(fx_id)),
        "targets": {"qp_update_ms_median": 5.0, "estimator_fxlms_step_us_median": 50.0},
        "n_qp_updates": n_qp,
        "n_steps": n_step,
    }


if __name__ == "__main__":  # pragma: no cover
    import json

    print(json.dumps(controller_timings(quick=True), indent=2))
