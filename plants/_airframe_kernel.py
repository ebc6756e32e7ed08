"""Compiled integrators of the four-strut airframe (:class:`plants.GearboxAirframe`).

Nonlinear: one Dormand-Prince 5(4) integrator advances the structure (gearbox and
fuselage generalised coordinates and velocities) and the internal states of the four
nonlinear Resonant EHAs together, because the 100 kN/mm struts couple them too stiffly for
a sample-delayed co-simulation (:meth:`plants.GearboxAirframe.cosimulation_error`
quantifies its error; ``tests/test_airframe.py`` requires it to be large at 2 kHz). It
is composed from the shared kernels (``docs/kernels.md``): each EHA's right-hand side is
the single strut's own :func:`plants._eha_rhs.eha_rhs_rows`, called on that EHA's slice
of the state with its strut extension and extension rate as the piston motion, and the
time loop is the one stepper of :mod:`plants._dp5`, bound to this kernel's rhs by
:func:`plants._dp5.make_stepper`, with the EHAs' kinks
(:func:`plants._eha_rhs.eha_kink_fraction`) -- called, never copied.

Work array columns: the structure's modal coordinates ``eta`` (0 .. nq-1) and their rates
(nq .. 2nq-1; ``q = Phi eta`` in the undamped, mass-normalised modes, :func:`_rhs`), then
``NE`` states per EHA strut, then the carried step size. User rows: ``R_HV`` (unused),
``R_OUT`` the EHA outputs (19 per strut, written at step ends), ``R_F`` the
strut tensions of the last evaluation.

Linear: :func:`linear_step` (one exact sample, dense); n samples in the block-diagonal
coordinates of :mod:`plants._modal` are :func:`plants._modal_kernel.modal_run`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from plants._components import _FAST
from plants._dp5 import (
    NORM_ABS,
    NORM_REL,
    R_BOUND,
    R_K1,
    R_NORM,
    R_SCALE,
    R_USER,
    R_Y,
    make_stepper,
)
from plants._eha_layout import N_EHA_TORQUE, N_OUT, N_PARAM, S_THM, S_THP, S_WM
from plants._eha_rhs import eha_kink_fraction, eha_rhs_rows

#: EHA states integrated per strut (torque-mode enclosed circuit: S_THM .. S_SAC)
NE = N_EHA_TORQUE
R_HV = R_USER
R_OUT = R_USER + 1
R_F = R_USER + 2
N_ROWS = R_USER + 3
P_ELEC = 11  # electrical_power in OUTPUT_NAMES


def work_width(n_state: int, nq: int) -> int:
    """Columns the work array needs for ``n_state`` states (step size included)."""
    return max(n_state + 1, 4 * N_OUT, 8 + nq)


@njit(cache=True, error_model="numpy", fastmath=_FAST, inline="always")
def _powers(c1, s1, orders, c, s):
    """``c[k] + 1j s[k] = (c1 + 1j s1)^orders[k]`` for integer orders (ascending or not:
    an order below the previous one restarts the powers)."""
    pc, ps, m = 1.0, 0.0, 0
    for k in range(orders.shape[0]):
        o = int(orders[k])
        if o < m:
            pc, ps, m = 1.0, 0.0, 0
        while m < o:
            pc, ps = pc * c1 - ps * s1, pc * s1 + ps * c1
            m += 1
        c[k] = pc
        s[k] = ps


@njit(cache=True, error_model="numpy", fastmath=_FAST, inline="always")
def _harmonics(phi, orders, int_orders, c, s):
    """``c[k] + 1j s[k] = exp(1j orders[k] phi)``; for integer orders by powers of
    ``exp(1j phi)`` (:func:`_powers`: two transcendental calls instead of two per
    order)."""
    if int_orders:
        _powers(math.cos(phi), math.sin(phi), orders, c, s)
    else:
        for k in range(orders.shape[0]):
            c[k] = math.cos(orders[k] * phi)
            s[k] = math.sin(orders[k] * phi)


@njit(cache=True, error_model="numpy", fastmath=_FAST, inline="always")
def _rhs(ctx, W, ry, rdy, s, t):
    """f(t, W[ry]) into W[rdy]: hub loads, structure, the four struts (module docstring).

    The structure is integrated in its undamped modes (``q = Phi eta``, ``Phi^T M Phi =
    I``, ``Phi^T K Phi = diag(om2)``: :meth:`plants.GearboxAirframe._build_kernel`), where
    the stiffness is diagonal and the damping ``Phi^T C Phi = diag(cdg) + cu^T diag(cw)
    cu`` a diagonal plus a low-rank part (exact: the restraint's damping is proportional
    to its stiffness, the modal damping of the fuselage modes and the isolators' dampers
    add the rank ``nr``): ``eta'' = sum_k (g_re[k] sin + g_im[k] cos)(o_k phi) - om2 eta
    - cdg eta' - cu^T (cw * (cu eta')) - mbt^T F`` with ``g_re``, ``g_im`` (n_orders, nq)
    the hub loads' modal forces per order, ``mbt`` (4, nq) ``= b Phi`` the strut rows in
    modal coordinates, ``bt`` their transpose (the strut extensions ``b q = bt^T
    eta``); non-EHA struts (their spring in ``om2``, ``cdg``, ``cu``) add ``tgain T``.
    Every product is a sum of contiguous columns (it vectorises without fast-math).
    ``nr`` (the rows of ``cu``, ``cw``) is a multiple of 4 (zero rows pad it); ``acc``
    (nq), ``dv`` (8), ``lr`` (nr) are scratch, ``hc`` and ``hs`` (n_orders) the
    harmonics; ``int_orders``: by powers of ``exp(1j phi)`` (:func:`_harmonics`)."""
    (P, t0, phase0, omega, orders, g_re, g_im, mbt, om2, bt, cdg, bmat, is_eha, tgain, cmd,
     nq, yo, acc, dv, cut, int_orders, hc, hs, cu, cw, lr) = ctx
    phi = phase0 + omega * (t - t0)
    _harmonics(phi, orders, int_orders, hc, hs)  # cos, sin of each orders * phi
    for r in range(nq):
        acc[r] = -(om2[r] * W[ry, r] + cdg[r] * W[ry, nq + r])
    for k in range(orders.shape[0]):
        sn = hs[k]
        cn = hc[k]
        for r in range(nq):
            acc[r] += g_re[k, r] * sn + g_im[k, r] * cn  # Im(G e^{i o phi})
    # strut extensions and rates (dv) and the damping's low-rank projections (lr, in
    # blocks of four rows: cu is padded with zero rows) in scalar accumulators
    d0 = d1 = d2 = d3 = e0 = e1 = e2 = e3 = 0.0
    for j in range(nq):
        qj = W[ry, j]
        vj = W[ry, nq + j]
        d0 += bt[j, 0] * qj
        d1 += bt[j, 1] * qj
        d2 += bt[j, 2] * qj
        d3 += bt[j, 3] * qj
        e0 += bt[j, 0] * vj
        e1 += bt[j, 1] * vj
        e2 += bt[j, 2] * vj
        e3 += bt[j, 3] * vj
    dv[0], dv[1], dv[2], dv[3], dv[4], dv[5], dv[6], dv[7] = d0, d1, d2, d3, e0, e1, e2, e3
    for b in range(cw.shape[0] // 4):
        m = 4 * b
        l0 = l1 = l2 = l3 = 0.0
        for j in range(nq):
            vj = W[ry, nq + j]
            l0 += cut[j, m] * vj
            l1 += cut[j, m + 1] * vj
            l2 += cut[j, m + 2] * vj
            l3 += cut[j, m + 3] * vj
        lr[m], lr[m + 1], lr[m + 2], lr[m + 3] = (cw[m] * l0, cw[m + 1] * l1, cw[m + 2] * l2,
                                                  cw[m + 3] * l3)
    for m in range(cw.shape[0]):
        cm = lr[m]
        for r in range(nq):
            acc[r] -= cu[m, r] * cm
    ro = R_OUT if s == 7 else -1
    for i in range(4):
        if is_eha[i]:
            fi = eha_rhs_rows(W, ry, rdy, yo[i], P, i * N_PARAM, cmd[i], dv[i], dv[4 + i],
                              ro, i * N_OUT)[0]  # the single strut's rhs
        else:
            fi = tgain[i] * cmd[i]
        W[R_F, i] = fi
        for r in range(nq):
            acc[r] -= mbt[i, r] * fi
    for r in range(nq):
        W[rdy, r] = W[ry, nq + r]
        W[rdy, nq + r] = acc[r]


@njit(cache=True, error_model="numpy", fastmath=_FAST, inline="always")
def _begin(ctx, W, t, h, last):
    return None


@njit(cache=True, error_model="numpy", fastmath=_FAST, inline="always")
def _kinks(ctx, W, h):
    P = ctx[0]
    is_eha = ctx[12]
    yo = ctx[16]
    th = 2.0
    for i in range(4):
        if is_eha[i]:
            th = min(th, eha_kink_fraction(W, yo[i], P, i * N_PARAM, h))
    return th


#: the one DP5(4) stepper of plants._dp5, compiled with this kernel's rhs and hooks bound
_air_trial, _air_interval = make_stepper(__name__, _rhs, _begin, _kinks, name="_air_dp5")


@njit(cache=True, error_model="numpy", fastmath=_FAST)
def make_work(y, scale, bound, angle, nq):
    """The work array for state ``y`` (step size last) with error scales, bounds and norm
    kinds (``angle``: absolute weights)."""
    n = y.shape[0] - 1
    W = np.zeros((N_ROWS, max(n + 1, 4 * N_OUT, 8 + nq)))
    W[R_Y, :n + 1] = y
    W[R_SCALE, :n] = scale[:n]
    W[R_BOUND, :n] = bound[:n]
    for j in range(n):
        W[R_NORM, j] = NORM_ABS if angle[j] else NORM_REL
    return W


@njit(cache=True, error_model="numpy", fastmath=_FAST)
def _fill_outputs(ctx, W, t, cs_sens, k_el, c_el, m_el, o):
    """Outputs of the state in row R_Y at time ``t`` (one step-end evaluation into R_K1)."""
    bmat, is_eha, nq, yo = ctx[11], ctx[12], ctx[15], ctx[16]
    _rhs(ctx, W, R_Y, R_K1, 7, t)
    m = cs_sens.shape[0]
    for sidx in range(m):
        acc = 0.0
        for j in range(nq):
            acc += cs_sens[sidx, j] * W[R_K1, nq + j]
        o[sidx] = acc
    for i in range(4):
        d = 0.0
        dd = 0.0
        ddd = 0.0
        for j in range(nq):
            d += bmat[i, j] * W[R_Y, j]
            dd += bmat[i, j] * W[R_Y, nq + j]
            ddd += bmat[i, j] * W[R_K1, nq + j]
        if is_eha[i]:
            o[m + i] = W[R_F, i]
            o[m + 8 + i] = W[R_Y, yo[i] + S_WM]
            o[m + 12 + i] = W[R_OUT, i * N_OUT + P_ELEC]
        else:
            o[m + i] = k_el[i] * d + c_el[i] * dd + m_el[i] * ddd + W[R_F, i]
            o[m + 8 + i] = 0.0
            o[m + 12 + i] = 0.0
        o[m + 4 + i] = d


@njit(cache=True, error_model="numpy", fastmath=_FAST)
def outputs_at(y, t, phase0, omega, orders, int_orders, g_re, g_im, P, mbt, om2, bt, cdg,
               cu, cut, cw, bmat, is_eha, tgain, cmd, yo, nq, scale, bound, angle, cs_sens,
               k_el, c_el, m_el, o):
    """Outputs (as :func:`advance_many`) of state ``y`` at time ``t`` [s]."""
    W = make_work(y, scale, bound, angle, nq)
    no = orders.shape[0]
    ctx = (P, t, phase0, omega, orders, g_re, g_im, mbt, om2, bt, cdg, bmat, is_eha, tgain,
           cmd, nq, yo, np.empty(nq), np.empty(8), cut, int_orders, np.empty(no),
           np.empty(no), cu, cw, np.empty(max(cw.shape[0], 1)))
    _fill_outputs(ctx, W, t, cs_sens, k_el, c_el, m_el, o)


@njit(cache=True, error_model="numpy", fastmath=_FAST)
def advance_many(y, t0, dt, commands, phase0, omega, orders, int_orders, g_re, g_im, P, mbt,
                 om2, bt, cdg, cu, cut, cw, bmat, is_eha, tgain, yo, nq, rtol, scale, bound,
                 angle, locate, max_steps, cs_sens, k_el, c_el, m_el, outs, first_index):
    """``n`` samples with the commands (n, 4) held, ``phase0``, ``omega`` (n,); ``y``
    (state, step size last) advanced in place; ``outs`` (n, M + 16): accelerations,
    strut tensions, strokes, EHA rotor speeds, electrical powers at each sample end.
    Structure matrices as :func:`_rhs` takes them (``cut`` is ``cu`` transposed, ``bmat``
    and ``cs_sens`` the strut and sensor rows in modal coordinates). Sample ``k`` starts at ``t0 +
    (first_index + k) dt`` (``first_index``: the block's first sample within a run that
    starts at ``t0``, so that a run advanced block by block, or sample by sample with
    ``t0`` the sample's own start, sees the same times). Returns (status, sample index,
    t)."""
    n = y.shape[0] - 1
    W = make_work(y, scale, bound, angle, nq)
    acc, dv, lr = np.empty(nq), np.empty(8), np.empty(max(cw.shape[0], 1))
    hc, hs = np.empty(orders.shape[0]), np.empty(orders.shape[0])
    for k in range(commands.shape[0]):
        tk = t0 + (first_index + k) * dt
        cmd = commands[k].copy()
        h = W[R_Y, n]
        if not (h > 0.0) or h > dt:
            h = min(dt, 1e-5)
        ctx = (P, tk, phase0[k], omega[k], orders, g_re, g_im, mbt, om2, bt, cdg, bmat,
               is_eha, tgain, cmd, nq, yo, acc, dv, cut, int_orders, hc, hs, cu, cw, lr)
        status, _, t = _air_interval(ctx, W, n, n, n, tk, tk + dt, h, n, rtol, locate,
                                     max_steps, False, None)
        if status != 0:
            y[:] = W[R_Y, :n + 1]
            return status, k, t
        _fill_outputs(ctx, W, tk + dt, cs_sens, k_el, c_el, m_el, outs[k])
    y[:] = W[R_Y, :n + 1]
    return 0, commands.shape[0], t0 + (first_index + commands.shape[0]) * dt


@njit(cache=True, error_model="numpy", fastmath=_FAST)
def linear_step(phi, gam, c_phi, c_u, w_load, orders, phase0, x, u, r_over_kt2, ke_over_kt):
    """One exact sample of the linear airframe (``GearboxAirframe.advance``): state
    ``phi x + gam u + Im(e0 w)`` and outputs ``c_phi x + c_u u + Im(e0 w)`` plus the
    electrical powers ``R i^2 - K_e w i`` (``i = u / K_t``)."""
    nx = x.shape[0]
    ny = c_phi.shape[0]
    nu = u.shape[0]
    f = np.zeros(nx + ny)
    for k in range(orders.shape[0]):
        a = orders[k] * phase0
        c, s = math.cos(a), math.sin(a)
        for j in range(nx + ny):
            w = w_load[k, j]
            f[j] += c * w.imag + s * w.real  # Im(e^{ia} w)
    x1 = np.empty(nx)
    for i in range(nx):
        acc = f[i]
        for j in range(nx):
            acc += phi[i, j] * x[j]
        for j in range(nu):
            acc += gam[i, j] * u[j]
        x1[i] = acc
    out = np.empty(ny + nu)
    for i in range(ny):
        acc = f[nx + i]
        for j in range(nx):
            acc += c_phi[i, j] * x[j]
        for j in range(nu):
            acc += c_u[i, j] * u[j]
        out[i] = acc
    for i in range(nu):
        out[ny + i] = r_over_kt2 * u[i] * u[i] - ke_over_kt * out[ny - nu + i] * u[i]
    return x1, out


__all__ = [
    "NE",
    "S_THM",
    "S_THP",
    "advance_many",
    "linear_step",
    "make_work",
    "outputs_at",
    "work_width",
]
