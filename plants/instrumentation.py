"""Instruments for measuring the compiled EHA integrators: the work a run costs, the raw
right-hand side under a reference integrator, the Dormand-Prince tableau and the lane
width. The benchmark (``experiments/benchmark.py``) measures the kernels through these,
and so can a researcher who wants to know why a plant runs at the speed it does; the
kernels themselves stay private.

work_counts        integrator work per simulated second (steps, rejections, kink cuts,
                   right-hand-side calls, which state limits the step)
reference_force    the strut force F_net from scipy's DOP853 on the kernel's own
                   right-hand side, tight tolerances (the accuracy reference)
dp5_tableau        the Dormand-Prince 5(4) coefficients as arrays (a, b)
airframe_work_counts  the same for the nonlinear four-strut airframe under a command
                   sequence, per sample, with its kinks by EHA and edge
LANE_WIDTH         plants the lane kernel integrates at once
"""

from __future__ import annotations

import math
import time

import numpy as np

from acsr.params import check_value
from plants import _eha_kernel as K
from plants._eha_lanes import NL as LANE_WIDTH
from plants.eha import TYPICAL_MAGNITUDE, ResonantEHA

__all__ = ["work_counts", "reference_force", "dp5_tableau", "LANE_WIDTH",
           "airframe_work_counts"]


def _check_plant(plant) -> None:
    if not isinstance(plant, ResonantEHA):
        raise ValueError(f"plant must be a ResonantEHA, got {type(plant).__name__}")


def work_counts(plant: ResonantEHA, scenario, sample_rate_hz: float = 2000.0) -> dict:
    """The integrator's work in one open-loop run of ``scenario`` (offset torque held),
    per simulated second: load-independent, so that two builds or two machines compare
    by what they do, not by how long it took.

    Returns ``{"steps_per_s", "rejected_per_s", "kink_cuts_per_s", "rhs_per_s",
    "error_limiting_state_counts"}``: attempted Dormand-Prince steps, those rejected by the
    error test, attempts abandoned at a kink of the right-hand side (free play, friction:
    redone to end on it), right-hand-side evaluations, and per state how many steps its
    error dominated (the counters of :func:`plants._dp5.make_stepper`). With
    ``method="dop853"`` the loop keeps no counters: steps only, 12 evaluations each.
    """
    _check_plant(plant)
    fs = check_value("sample_rate_hz", sample_rate_hz, "Hz")
    n = int(round(scenario.duration_s * fs))
    if n < 1:
        raise ValueError(f"scenario.duration_s = {scenario.duration_s!r} s gives no sample "
                         f"at {fs} Hz")
    dt = 1.0 / fs
    t = np.arange(n) * dt
    y = plant.reset(scenario)
    out = np.empty((n, K.N_OUT))
    c = np.zeros(K.N_COUNTERS, dtype=np.int64)
    _, _, _, total = K.advance_many_counted(
        y, 0.0, dt, np.full(n, scenario.offset_torque_nm), scenario.phase(t),
        scenario.interval_rates(t, dt), scenario.orders, scenario.amplitudes,
        scenario.phases, plant.parameter_vector, plant.rtol, plant.error_scale,
        plant.divergence_bound, plant.max_steps, out, c)
    d = scenario.duration_s
    if plant.method == "dop853":
        c[K.CNT_STEPS] = total
        c[K.CNT_RHS] = 12 * total + n
    limit = {plant.state_names[j]: int(c[K.CNT_LIMIT + j]) for j in range(K.N_ERR)
             if c[K.CNT_LIMIT + j]}
    return {"steps_per_s": c[K.CNT_STEPS] / d, "rejected_per_s": c[K.CNT_REJECTED] / d,
            "kink_cuts_per_s": c[K.CNT_KINK] / d, "rhs_per_s": c[K.CNT_RHS] / d,
            "error_limiting_state_counts": limit}


def reference_force(plant: ResonantEHA, scenario, t_eval, y0,
                    rtol: float = 1e-10) -> tuple[np.ndarray, float]:
    """The net strut force F_net [N] at the times ``t_eval`` [s] from scipy's
    ``solve_ivp(method="DOP853")`` on the compiled kernel's own right-hand side
    (:func:`plants._eha_kernel.rhs`), starting from the state ``y0`` at t = 0 with the
    offset torque held, at relative tolerance ``rtol`` and absolute tolerances
    ``TYPICAL_MAGNITUDE * rtol``: an independent integrator on the same physics, the
    reference of the kernel's accuracy. Returns ``(F_net, wall seconds of solve_ivp)``.
    The drive is the scenario's at its constant rotor speed from phase 0 at t = 0 (a
    scenario whose speed varies over ``t_eval`` is refused).

    Raises ``RuntimeError`` when solve_ivp fails (its message)."""
    from scipy.integrate import solve_ivp

    _check_plant(plant)
    rtol = check_value("rtol", rtol, "-")
    t_eval = np.asarray(t_eval, dtype=float)
    if t_eval.ndim != 1 or t_eval.size < 2 or np.any(np.diff(t_eval) <= 0.0):
        raise ValueError("t_eval must be an increasing 1-D array of at least 2 times [s]")
    y0 = np.asarray(y0, dtype=float)
    if y0.shape != (K.N_STATE,):
        raise ValueError(f"y0 must have shape ({K.N_STATE},), got {y0.shape}")
    om = float(scenario.omega(0.0))
    if not np.allclose(scenario.omega(t_eval), om, rtol=0.0, atol=0.0):
        raise ValueError("reference_force holds the rotor speed of t = 0: the scenario's "
                         "rotor speed varies over t_eval")
    p = plant.parameter_vector
    dy = np.empty(K.N_STATE)
    out = np.empty(K.N_OUT)
    o, a, f = scenario.orders, scenario.amplitudes, scenario.phases
    n_int = int(p[K.P_NINT])
    cmd = scenario.offset_torque_nm

    def fun(t, y):
        K.rhs(t, y, dy, p, cmd, 0.0, 0.0, om, o, a, f, out)
        d = dy.copy()
        d[n_int:] = 0.0  # states the kernel holds (drive, step size, unused)
        return d

    atol = np.r_[TYPICAL_MAGNITUDE * rtol, np.full(K.N_STATE - K.N_ERR, 1.0)]
    t0 = time.perf_counter()
    sol = solve_ivp(fun, (0.0, t_eval[-1]), y0, method="DOP853", rtol=rtol, atol=atol,
                    t_eval=t_eval)
    wall = time.perf_counter() - t0
    if not sol.success:
        raise RuntimeError(f"solve_ivp reference failed: {sol.message}")
    fnet = np.empty(t_eval.size)
    for k in range(t_eval.size):
        K.rhs(t_eval[k], sol.y[:, k], dy, p, cmd, 0.0, 0.0, om, o, a, f, out)
        fnet[k] = out[0]
    return fnet, wall


def dp5_tableau() -> tuple[np.ndarray, np.ndarray]:
    """The Dormand-Prince 5(4) Butcher coefficients of the kernels (:mod:`plants._tableau`,
    Hairer, Norsett & Wanner Table II.5.2): ``a`` (7, 7), strictly lower triangular (its
    last row the weights: first same as last), and the fifth-order weights ``b`` (7,)."""
    a = np.zeros((7, 7))
    a[1, 0] = K.A21
    a[2, :2] = (K.A31, K.A32)
    a[3, :3] = (K.A41, K.A42, K.A43)
    a[4, :4] = (K.A51, K.A52, K.A53, K.A54)
    a[5, :5] = (K.A61, K.A62, K.A63, K.A64, K.A65)
    b = np.array([K.B1, 0.0, K.B3, K.B4, K.B5, K.B6, 0.0])
    a[6, :6] = b[:6]
    return a, b


def airframe_work_counts(plant, scenario, commands, sample_rate_hz: float = 2000.0
                         ) -> dict:
    """The integrator's work when the nonlinear :class:`plants.GearboxAirframe` runs the
    command sequence ``commands`` (n, 4) [N m] open loop under ``scenario`` (hub loads;
    a closed loop replayed with its recorded commands), per sample: the production
    kernel's step sequence (``plants._airframe_diag``), counted.

    Returns ``{"samples", "cpu_us_per_sample", "steps", "rejected", "rhs",
    "kink_cuts"}`` (per sample; the CPU time includes the counting), ``"kinks_by_edge"``
    (4, 4): trial steps that crossed a kink first at EHA ``i``'s edge +theta_Fp,
    -theta_Fp, +F_c+/c, -F_c-/c of the friction band, per sample; ``"error_limited_by"``
    the states that dominated the error norm of a step, fraction of steps, largest
    first; ``"outputs"`` (n, n_out) as ``advance_many``; ``"per_sample"`` (n, 4) int:
    steps, rhs, kink cuts, rejected of each sample."""
    from plants import _airframe_diag as AD
    from plants import _dp5

    if not getattr(plant, "_nonlinear", False):
        raise ValueError("plant must be a nonlinear GearboxAirframe (ResonantEHA struts)")
    fs = check_value("sample_rate_hz", sample_rate_hz, "Hz")
    cmds = np.ascontiguousarray(commands, dtype=float)
    y = np.array(plant.reset(scenario), float)
    n = cmds.shape[0]
    if cmds.ndim != 2 or cmds.shape[1] != 4:
        raise ValueError(f"commands has shape {np.shape(commands)}; expected (n, 4) [N m]")
    # the sample-start phases and rates as acsr.run_open_loop takes them
    dt = 1.0 / fs
    t = np.arange(n) * dt
    phase0 = np.ascontiguousarray(scenario.phase(t), dtype=float)
    omega = np.ascontiguousarray((scenario.phase(t + dt) - phase0) / dt, dtype=float)
    fixed = plant._kernel_fixed(plant._orders, plant._hub)
    outs = np.zeros((n, plant._n_out))
    counters = np.zeros(_dp5.CNT_LIMIT + y.shape[0], np.int64)
    kinkc = np.zeros(16)
    per = np.zeros((n, 4), np.int64)
    t = time.process_time()
    st = AD.advance_counted(y, 0.0, dt, cmds, phase0, omega, *fixed, outs, counters,
                            kinkc, per)
    cpu = time.process_time() - t
    if st != 0:
        plant._kernel_failed(int(st), math.nan)
    names = plant.state_names
    lim = counters[_dp5.CNT_LIMIT:]
    steps = max(int(counters[_dp5.CNT_STEPS]), 1)
    top = sorted(((int(lim[j]), names[j]) for j in range(len(names) - 1) if lim[j]),
                 reverse=True)
    return {"samples": n, "cpu_us_per_sample": 1e6 * cpu / max(n, 1),
            "steps": counters[_dp5.CNT_STEPS] / n, "rejected": counters[_dp5.CNT_REJECTED] / n,
            "rhs": counters[_dp5.CNT_RHS] / n, "kink_cuts": counters[_dp5.CNT_KINK] / n,
            "kinks_by_edge": kinkc.reshape(4, 4) / n,
            "error_limited_by": [(nm, c / steps) for c, nm in top],
            "outputs": outs, "per_sample": per}
