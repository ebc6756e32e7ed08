"""Compiled integrator of the nonlinear four-strut airframe (:class:`plants.GearboxAirframe`).

One Dormand-Prince 5(4) integrator advances the structure (gearbox and fuselage
generalised coordinates and velocities) and the internal states of the four nonlinear
Resonant EHAs together, because the 100 kN/mm struts couple them far too stiffly for a
sample-delayed co-simulation (``tests/test_airframe.py`` shows the delayed coupling
unstable). Each EHA's right-hand side is the single strut's own
(:func:`plants._eha_kernel._rhs_rows`, called on that EHA's work array with its strut
extension and extension rate as the piston motion) -- called, never copied. The stepper
uses the single strut's Dormand-Prince 5(4) tableau and PI step-size factor
(:func:`plants._eha_kernel._pi_factor`), imported from the same module.

State layout ``Y``: ``q`` (nq), ``v`` (nq), then ``NE`` leading states of each EHA strut
(:data:`plants._eha_kernel` ``S_THM .. S_SAC``: torque-mode enclosed circuit), then the
last accepted step size [s].

Status: 0 ok, 1 non-finite state, 3 step-size underflow, 4 too many steps.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from plants._components import _FAST
from plants._eha_kernel import (
    A21, A31, A32, A41, A42, A43, A51, A52, A53, A54, A61, A62, A63, A64, A65,
    B1, B3, B4, B5, B6, C2, C3, C4, C5, E1, E3, E4, E5, E6, E7,
    PI_SAFETY, Q32_FLOOR, Q128_FLOOR, R_K1, R_OUT, R_Y, S_THM, S_THP, S_WM,
    _pi_factor, _rhs_rows,
)

#: EHA states integrated per strut (torque-mode enclosed circuit: S_THM .. S_SAC)
NE = 7


@njit(cache=True, error_model="numpy", fastmath=_FAST)
def rhs(t, y, dy, t0, phase0, omega, orders, h_re, h_im, minv, ks, cs, bh, bmat, is_eha,
        tgain, cmd, work, nq, forces, hv, f):
    """Derivative ``dy`` of ``y`` at time ``t`` [s]; fills ``forces`` (4,) with the strut
    tensions [N] of the EHA struts (0 for the others, whose spring is in ``ks``); ``hv``
    (n_loads,) and ``f`` (nq,) are scratch."""
    phi = phase0 + omega * (t - t0)
    nl = bh.shape[1]
    hv[:] = 0.0
    for k in range(orders.shape[0]):
        s = math.sin(orders[k] * phi)
        c = math.cos(orders[k] * phi)
        for j in range(nl):
            hv[j] += h_re[k, j] * s + h_im[k, j] * c  # Im(H e^{i o phi})
    for r in range(nq):
        acc = 0.0
        for j in range(nl):
            acc += bh[r, j] * hv[j]
        for j in range(nq):
            acc -= ks[r, j] * y[j] + cs[r, j] * y[nq + j]
        f[r] = acc
    off = 2 * nq
    for i in range(4):
        d = 0.0
        dd = 0.0
        for j in range(nq):
            d += bmat[i, j] * y[j]
            dd += bmat[i, j] * y[nq + j]
        if is_eha[i]:
            W = work[i]
            for j in range(NE):
                W[R_Y, j] = y[off + j]
            _rhs_rows(W, R_Y, R_K1, cmd[i], d, dd)  # the single strut's rhs
            for j in range(NE):
                dy[off + j] = W[R_K1, j]
            fi = W[R_OUT, 0]
            off += NE
        else:
            fi = tgain[i] * cmd[i]
        forces[i] = fi
        for j in range(nq):
            f[j] -= bmat[i, j] * fi
    for r in range(nq):
        dy[r] = y[nq + r]
        acc = 0.0
        for j in range(nq):
            acc += minv[r, j] * f[j]
        dy[nq + r] = acc


@njit(cache=True, error_model="numpy", fastmath=_FAST)
def integrate_interval(y, t0, dt, phase0, omega, orders, h_re, h_im, minv, ks, cs, bh, bmat,
                       is_eha, tgain, cmd, work, nq, rtol, scale, angle, max_steps):
    """Advance ``y`` in place over [t0, t0 + dt] [s] with the command held (DP5(4), PI
    control, error norm RMS of ``err / (rtol (scale + |y|))``, angles ``rtol scale``).
    Returns (status, steps, t)."""
    n = y.shape[0] - 1
    forces = np.zeros(4)
    k1 = np.empty(n + 1)
    k2 = np.empty(n + 1)
    k3 = np.empty(n + 1)
    k4 = np.empty(n + 1)
    k5 = np.empty(n + 1)
    k6 = np.empty(n + 1)
    k7 = np.empty(n + 1)
    yt = np.empty(n + 1)
    yn = np.empty(n + 1)
    t = t0
    t_end = t0 + dt
    h = y[n]
    if not (h > 0.0) or h > dt:
        h = min(dt, 1e-5)
    h_min = 1e-14 * max(1.0, abs(t_end))
    q32, q128 = Q32_FLOOR, Q128_FLOOR
    args = (t0, phase0, omega, orders, h_re, h_im, minv, ks, cs, bh, bmat, is_eha, tgain,
            cmd, work, nq, forces, np.zeros(bh.shape[1]), np.zeros(nq))
    rhs(t, y, k1, *args)
    steps = 0
    while t < t_end:
        if steps >= max_steps:
            return 4, steps, t
        last = False
        h_try = h
        if t + h_try >= t_end * (1.0 - 1e-15) or t + 1.01 * h_try > t_end:
            h_try = t_end - t
            last = True
        for j in range(n):
            yt[j] = y[j] + h_try * A21 * k1[j]
        rhs(t + C2 * h_try, yt, k2, *args)
        for j in range(n):
            yt[j] = y[j] + h_try * (A31 * k1[j] + A32 * k2[j])
        rhs(t + C3 * h_try, yt, k3, *args)
        for j in range(n):
            yt[j] = y[j] + h_try * (A41 * k1[j] + A42 * k2[j] + A43 * k3[j])
        rhs(t + C4 * h_try, yt, k4, *args)
        for j in range(n):
            yt[j] = y[j] + h_try * (A51 * k1[j] + A52 * k2[j] + A53 * k3[j] + A54 * k4[j])
        rhs(t + C5 * h_try, yt, k5, *args)
        for j in range(n):
            yt[j] = y[j] + h_try * (A61 * k1[j] + A62 * k2[j] + A63 * k3[j] + A64 * k4[j]
                                    + A65 * k5[j])
        rhs(t + h_try, yt, k6, *args)
        for j in range(n):
            yn[j] = y[j] + h_try * (B1 * k1[j] + B3 * k3[j] + B4 * k4[j] + B5 * k5[j]
                                    + B6 * k6[j])
        rhs(t + h_try, yn, k7, *args)
        acc = 0.0
        for j in range(n):
            e = h_try * (E1 * k1[j] + E3 * k3[j] + E4 * k4[j] + E5 * k5[j] + E6 * k6[j]
                         + E7 * k7[j])
            if angle[j]:
                w = rtol * scale[j]
            else:
                w = rtol * (scale[j] + max(abs(y[j]), abs(yn[j])))
            r = e / w
            acc += r * r
        err = math.sqrt(acc / n)
        steps += 1
        if not math.isfinite(err):
            if h_try <= h_min:
                return 1, steps, t
            h = h_try * 0.1
            continue
        if err <= 1.0:
            t = t_end if last else t + h_try
            for j in range(n):
                y[j] = yn[j]
                k1[j] = k7[j]
            fac, q32, q128 = _pi_factor(err, q32, q128)
            h_new = h_try * fac
            h = max(h, h_new) if last else h_new
            y[n] = h
        else:
            h = h_try * max(0.2, PI_SAFETY * err ** (-0.2))
            if h < h_min:
                return 3, steps, t
    return 0, steps, t


@njit(cache=True, error_model="numpy", fastmath=_FAST)
def outputs(y, t, t0, phase0, omega, orders, h_re, h_im, minv, ks, cs, bh, bmat, is_eha,
            tgain, cmd, work, nq, cs_sens, k_el, c_el, m_el, out):
    """Outputs at state ``y``, time ``t``: accelerations (M), strut tensions (4), strokes
    (4), EHA rotor speeds (4), electrical powers (4) (the EHA rhs's)."""
    n = y.shape[0] - 1
    dy = np.empty(n + 1)
    forces = np.zeros(4)
    rhs(t, y, dy, t0, phase0, omega, orders, h_re, h_im, minv, ks, cs, bh, bmat, is_eha,
        tgain, cmd, work, nq, forces, np.zeros(bh.shape[1]), np.zeros(nq))
    m = cs_sens.shape[0]
    for s in range(m):
        acc = 0.0
        for j in range(nq):
            acc += cs_sens[s, j] * dy[nq + j]
        out[s] = acc
    off = 2 * nq
    for i in range(4):
        d = 0.0
        dd = 0.0
        ddd = 0.0
        for j in range(nq):
            d += bmat[i, j] * y[j]
            dd += bmat[i, j] * y[nq + j]
            ddd += bmat[i, j] * dy[nq + j]
        if is_eha[i]:
            out[m + i] = forces[i]
            out[m + 12 + i] = work[i][R_OUT, 11]
            out[m + 8 + i] = y[off + S_WM]
            off += NE
        else:
            out[m + i] = k_el[i] * d + c_el[i] * dd + m_el[i] * ddd + forces[i]
            out[m + 12 + i] = 0.0
            out[m + 8 + i] = 0.0
        out[m + 4 + i] = d


@njit(cache=True, error_model="numpy", fastmath=_FAST)
def advance_many(y, t0, dt, commands, phase0, omega, orders, h_re, h_im, minv, ks, cs, bh,
                 bmat, is_eha, tgain, work, nq, rtol, scale, angle, max_steps, cs_sens, k_el,
                 c_el, m_el, outs):
    """``n`` samples: ``commands`` (n, 4), ``phase0``, ``omega`` (n,); fills ``outs``
    (n, n_out) at each sample end. Returns (status, sample index, t)."""
    for k in range(commands.shape[0]):
        tk = t0 + k * dt
        cmd = commands[k].copy()
        status, steps, t = integrate_interval(
            y, tk, dt, phase0[k], omega[k], orders, h_re, h_im, minv, ks, cs, bh, bmat, is_eha,
            tgain, cmd, work, nq, rtol, scale, angle, max_steps)
        if status != 0:
            return status, k, t
        outputs(y, tk + dt, tk, phase0[k], omega[k], orders, h_re, h_im, minv, ks, cs, bh,
                bmat, is_eha, tgain, cmd, work, nq, cs_sens, k_el, c_el, m_el, outs[k])
    return 0, commands.shape[0], t0 + commands.shape[0] * dt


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


@njit(cache=True, error_model="numpy", fastmath=_FAST)
def linear_recurrence(phi, x0, g):
    """``x_{k+1} = phi x_k + g_k`` for every row of ``g``: the states (n, nx)."""
    n, m = g.shape
    out = np.empty((n, m))
    x = x0.copy()
    for k in range(n):
        for i in range(m):
            s = g[k, i]
            for j in range(m):
                s += phi[i, j] * x[j]
            out[k, i] = s
        for i in range(m):
            x[i] = out[k, i]
    return out


__all__ = ["NE", "linear_step", "linear_recurrence", "rhs", "integrate_interval", "outputs", "advance_many", "S_THM", "S_THP"]
