"""Diagnostic: where the nonlinear airframe's integrator spends its steps (issue 13).

Replays a command sequence on ``GearboxAirframe.aw101_scale("nonlinear")`` through a copy
of :func:`plants._airframe_kernel.advance_many` whose stepper is the same
:func:`plants._dp5.make_stepper` binding of the same ``_rhs`` and the same kink function,
with the interval integrator's counters on (trial steps, rejections, rhs evaluations,
kink cuts, the state that dominated each step's error norm) and the kinks classified
(which EHA, which edge: free play +-theta_Fp, the friction band ends). The step
sequence is that of the production kernel (the kink hook returns the same fraction; it
only also counts), so the counts are those of the benchmark's run.

``python -m experiments._diag_airframe_steps [--hhc] [--duration S]``.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from numba import njit

from plants._airframe_kernel import N_ROWS, _begin, _fill_outputs, _rhs
from plants._components import _FAST
from plants._dp5 import CNT_LIMIT, R_K1, R_K7, R_Y, R_YN, edge_crossing, make_stepper
from plants._eha_layout import N_PARAM, P_FC_GRAD, P_FC_NEG, P_FC_POS, P_FP, S_THM, S_THP, S_WP

R_KC = N_ROWS  # kink-class counters: 4 per EHA (+fp, -fp, +band, -band)


@njit(cache=True, error_model="numpy", fastmath=_FAST, inline="always")
def _kinks_counted(ctx, W, h):
    """:func:`plants._airframe_kernel._kinks` (split shaft, the same fraction) that also
    counts which edge gave the first crossing of a trial (row ``R_KC``)."""
    P = ctx[0]
    is_eha = ctx[12]
    yo = ctx[16]
    th = 2.0
    best = -1
    for i in range(4):
        if not is_eha[i]:
            continue
        po = i * N_PARAM
        y = yo[i]
        fp = P[po + P_FP]
        tw0 = W[R_Y, y + S_THM] - W[R_Y, y + S_THP]
        tw1 = W[R_YN, y + S_THM] - W[R_YN, y + S_THP]
        d0 = h * (W[R_K1, y + S_THM] - W[R_K1, y + S_THP])
        d1 = h * (W[R_K7, y + S_THM] - W[R_K7, y + S_THP])
        grad = P[po + P_FC_GRAD]
        g0 = grad * W[R_Y, y + S_WP]
        g1 = grad * W[R_YN, y + S_WP]
        e0 = h * grad * W[R_K1, y + S_WP]
        e1 = h * grad * W[R_K7, y + S_WP]
        cand = (edge_crossing(2.0, tw0, tw1, d0, d1, fp) if fp > 0.0 else 2.0,
                edge_crossing(2.0, tw0, tw1, d0, d1, -fp) if fp > 0.0 else 2.0,
                edge_crossing(2.0, g0, g1, e0, e1, P[po + P_FC_POS]),
                edge_crossing(2.0, g0, g1, e0, e1, -P[po + P_FC_NEG]))
        for c in range(4):
            if cand[c] < th:
                th = cand[c]
                best = 4 * i + c
    if best >= 0 and th < 1.0 and th > 1e-6:
        W[R_KC, best] += 1.0
    return th


_diag_trial, _diag_interval = make_stepper(__name__, _rhs, _begin, _kinks_counted,
                                           name="_diag_dp5")


@njit(cache=True, error_model="numpy", fastmath=_FAST)
def advance_counted(y, t0, dt, commands, phase0, omega, orders, int_orders, g_re, g_im, P,
                    mbt, om2, bt, cdg, cu, cut, cw, bmat, is_eha, tgain, yo, nq, rtol, scale,
                    bound, angle, locate, max_steps, cs_sens, k_el, c_el, m_el, outs,
                    counters, kinkc, per_sample):
    """``advance_many`` with counters (``counters`` (CNT_LIMIT + n), ``kinkc`` (16)) and
    per-sample (steps, rhs, kink cuts, rejected) in ``per_sample`` (n, 4)."""
    n = y.shape[0] - 1
    W = np.zeros((N_ROWS + 1, max(n + 1, 4 * 19, 8 + nq)))
    W[R_Y, :n + 1] = y
    W[10, :n] = scale[:n]
    W[11, :n] = bound[:n]
    for j in range(n):
        W[12, j] = 2.0 if angle[j] else 1.0
    acc, dv, lr = np.empty(nq), np.empty(8), np.empty(max(cw.shape[0], 1))
    hc, hs = np.empty(orders.shape[0]), np.empty(orders.shape[0])
    for k in range(commands.shape[0]):
        tk = t0 + k * dt
        cmd = commands[k].copy()
        h = W[R_Y, n]
        if not (h > 0.0) or h > dt:
            h = min(dt, 1e-5)
        ctx = (P, tk, phase0[k], omega[k], orders, g_re, g_im, mbt, om2, bt, cdg, bmat,
               is_eha, tgain, cmd, nq, yo, acc, dv, cut, int_orders, hc, hs, cu, cw, lr)
        c0, c1, c2, c3 = counters[0], counters[1], counters[2], counters[3]
        status, _, t = _diag_interval(ctx, W, n, n, n, tk, tk + dt, h, n, rtol, locate,
                                      max_steps, False, counters)
        per_sample[k, 0] = counters[0] - c0
        per_sample[k, 1] = counters[2] - c2
        per_sample[k, 2] = counters[3] - c3
        per_sample[k, 3] = counters[1] - c1
        if status != 0:
            return status
        _fill_outputs(ctx, W, tk + dt, cs_sens, k_el, c_el, m_el, outs[k])
    y[:] = W[R_Y, :n + 1]
    for j in range(16):
        kinkc[j] = W[R_KC, j]
    return 0


def replay(plant, scenario, commands, fs=2000.0):
    """Counted replay of ``commands`` (n, 4) on ``plant`` (nonlinear airframe) under
    ``scenario``; returns a dict of counts (per sample) and the outputs."""
    from acsr.loop import _Setup

    setup = _Setup(plant, scenario, fs, "all", 0.0)
    y = np.array(plant.reset(scenario), float)
    fixed = plant._kernel_fixed(plant._orders, plant._hub)
    nq = plant._nq
    n = commands.shape[0]
    outs = np.zeros((n, plant._n_out))
    counters = np.zeros(CNT_LIMIT + y.shape[0], np.int64)
    kinkc = np.zeros(16)
    per = np.zeros((n, 4), np.int64)
    t = time.process_time()
    st = advance_counted(y, setup.t_start[0], setup.dt, np.ascontiguousarray(commands, float),
                         np.ascontiguousarray(setup.phase_start),
                         np.ascontiguousarray(setup.omega), *fixed, outs, counters, kinkc,
                         per)
    cpu = time.process_time() - t
    if st != 0:
        raise RuntimeError(f"status {st}")
    names = plant.state_names
    lim = counters[CNT_LIMIT:]
    top = sorted(((int(lim[j]), names[j]) for j in range(len(names) - 1) if lim[j]),
                 reverse=True)[:12]
    return {"samples": n, "cpu_us_per_sample": 1e6 * cpu / n,
            "steps": counters[0] / n, "rejected": counters[1] / n, "rhs": counters[2] / n,
            "kink_cuts": counters[3] / n,
            "kinks_by_edge": kinkc.reshape(4, 4) / n,
            "error_limited_by": [(nm, c / counters[0]) for c, nm in top],
            "per_sample": per, "outs": outs, "state": y, "nq": nq}


def _print(tag, d, rev_samples):
    print(f"== {tag}: {d['samples']} samples, {d['cpu_us_per_sample']:.1f} us CPU/sample")
    print(f"   per sample: steps {d['steps']:.2f} (rejected {d['rejected']:.2f}), "
          f"rhs {d['rhs']:.1f}, kink cuts {d['kink_cuts']:.2f}")
    kb = d["kinks_by_edge"] * rev_samples
    print("   kink crossings per revolution (rows EHA 1-4; +fp, -fp, +band, -band):")
    for i in range(4):
        print("     " + "  ".join(f"{v:7.1f}" for v in kb[i]))
    print("   error norm dominated by (fraction of steps):")
    for nm, f in d["error_limited_by"]:
        print(f"     {nm:18s} {f:.3f}")


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--duration", type=float, default=1.0)
    ap.add_argument("--hhc", action="store_true")
    a = ap.parse_args(argv)
    from acsr.loop import run_open_loop, simulate
    from controllers import HHC
    from experiments._bench_airframe import _SineEach
    from plants import GearboxAirframe, hub_load_scenario

    lin = GearboxAirframe.aw101_scale("linear")
    hub = lin.hub_loads_aw101((1, 2, 3))
    limit = lin.controller_info_data()["torque_limit_nm"]
    nl = lin.with_actuators("nonlinear")
    fs = 2000.0
    rev = fs / 18.0
    sc = hub_load_scenario(hub, (1, 2, 3), duration_s=a.duration, offset_torque_nm=-1.0)
    r = simulate(nl, _SineEach(), sc, sample_rate_hz=fs, torque_limit_nm=limit)
    cmds = np.asarray(r.signals["command"], float)
    d = replay(nl, sc, cmds, fs)
    ref = run_open_loop(nl, sc, commands=cmds, sample_rate_hz=fs)
    diff = np.max(np.abs(d["outs"][:, 0] - ref.signals["a_1"]))
    print(f"replay vs run_open_loop a_1 max |diff| = {diff:.3g}")
    _print("_SineEach commands", d, rev)
    d0 = replay(nl, sc, np.full_like(cmds, -1.0), fs)
    _print("passive (-1 N m)", d0, rev)
    if a.hhc:
        rms = lin.controller_info_data()["rms_torque_limit_nm"]
        sch = hub_load_scenario(hub, (1, 2, 3), duration_s=max(a.duration, 2.0),
                                offset_torque_nm=-limit / 6)
        rh = simulate(nl, HHC(), sch, sample_rate_hz=fs, harmonics=(1, 2, 3),
                      torque_limit_nm=limit, rms_torque_limit_nm=rms)
        dh = replay(nl, sch, np.asarray(rh.signals["command"], float), fs)
        _print("HHC commands", dh, rev)
    return d


if __name__ == "__main__":
    main()
