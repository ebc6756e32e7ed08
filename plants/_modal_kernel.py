"""Compiled open-loop run of the linear airframe in block-diagonal (modal) coordinates.

:func:`modal_run` steps the exact ZOH discretisation of :class:`plants.GearboxAirframe`'s
linear kinds in the real block-diagonal form of :mod:`plants._modal` (its own module, so
that the nonlinear airframe kernel's numba cache does not depend on it).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from plants._airframe_kernel import _harmonics, _powers
from plants._components import _FAST

__all__ = ["MODAL_CHUNK", "ROTATE_EVERY", "modal_run"]


#: samples per chunk of :func:`modal_run`: its output product ``S M`` (chunk x (nc + nu +
#: 2 n_orders)) @ ((...) x ny) stays below OpenBLAS's single-thread size (M N K <= 262144
#: for 256 x 38 x 20) and in the L2 cache
MODAL_CHUNK = 256

#: samples between exact ``cos``/``sin`` of the phase in :func:`modal_run` (rotations in
#: between)
ROTATE_EVERY = 16


@njit(cache=True, error_model="numpy", fastmath=_FAST)
def _lazy_advance(phi, lo, hi, x, p):
    """``x[lo:hi] = Phi_b^p x[lo:hi]`` for the dense block ``Phi_b = phi[lo:hi, lo:hi]``:
    p matrix-vector products for small p, else binary powers (log2 p squarings)."""
    k = hi - lo
    if p <= 0 or k == 0:
        return
    v = x[lo:hi].copy()
    w = np.empty(k)
    if p <= 3 * k:
        for _ in range(p):
            for i in range(k):
                acc = 0.0
                for j in range(k):
                    acc += phi[lo + i, lo + j] * v[j]
                w[i] = acc
            v[:] = w
    else:
        mat = phi[lo:hi, lo:hi].copy()
        while p > 0:
            if p & 1:
                for i in range(k):
                    acc = 0.0
                    for j in range(k):
                        acc += mat[i, j] * v[j]
                    w[i] = acc
                v[:] = w
            p >>= 1
            if p > 0:
                mat = mat @ mat
    x[lo:hi] = v


@njit(cache=True, error_model="numpy", fastmath=_FAST)
def modal_run(phi, blk, forced, seen, pairs, nd, gam_t, g_lo, c_lo, out_mat, use_d, multi_rate,
              pm_re, pm_im, yp_re, yp_im, rate, phase0, omega, dt, orders, int_orders, xt,
              commands, r_over_kt2, ke_over_kt, outs, x_end):
    """n exact samples of the linear airframe in block-diagonal (modal) coordinates.

    State ``xt`` is the modal state less the hub loads' particular solution at the start
    of the sample, ``x~_k = x_k - Im(e0_k P)``; per sample ``x~' = Phi x~ + Gamma u``,
    outputs ``y = C x~' + D u + Im(e1_k Y)`` with ``Y = P C^T + D_h`` (``e1_k = exp(1j
    orders (phase0_k + omega_k dt))``), and the particular solution is re-based, ``x~ +=
    Im(e1_k P_r) - Im(e0_{k+1} P_r')``, only where the rate table entry ``rate`` changes
    or the phase jumps (more than 4 ulp; in exact arithmetic the two terms are equal
    otherwise).

    ``Phi`` is block diagonal: dense blocks ``blk[b, 0] .. blk[b, 1] - 1`` of ``phi`` in
    states ``0 .. nd - 1``, then ``m = pairs.shape[1]`` 2x2 blocks, pair p acting on states
    ``nd + p`` and ``nd + m + p`` with entries ``pairs[:, p]`` = (a11, a12, a21, a22), so
    that the loop over pairs runs over contiguous states. A dense block no torque reaches
    (``forced[b]`` False) is skipped while its state is exactly zero; one that no output
    sees either (``seen[b]`` False: the rigid-body modes of the airframe) is not stepped
    per sample at all: it is advanced by ``Phi_b^p`` (:func:`_lazy_advance`) where the
    particular solution is re-based and at the end (equal in exact arithmetic). Gamma
    (``gam_t`` (nu, n), transposed) has no rows below ``g_lo``; C no columns below
    ``c_lo``.

    Outputs: the recurrence writes, per sample of a chunk of :data:`MODAL_CHUNK`, the row
    ``[x~'[c_lo:], u, cos(orders phi1), sin(orders phi1)]`` (``u`` only if ``use_d``:
    without a feedthrough ``D`` it is left out of rows and ``out_mat``); one matrix
    product with ``out_mat`` = ``[C[:, c_lo:], D, Im Y, Re Y]^T`` (BLAS, one thread at
    this size) gives the chunk's outputs. With several rates (``multi_rate``) the ``Y``
    rows of ``out_mat`` are zero and the rate's ``Im(e1 Y)`` is added per sample.
    ``outs`` (n_samples, ny + 4) gets the outputs and the electrical powers ``R i^2 -
    K_e w i``; ``x_end`` the modal state after the last sample (particular solution
    included). Returns the first sample with a non-finite output, or -1.

    ``exp(1j phi1)`` comes from ``cos``/``sin`` at every :data:`ROTATE_EVERY`-th sample,
    at a rate change or a phase jump (the re-basing test above), and in between by
    rotating the previous sample's by ``exp(1j w dt)``, ``w`` the rate at the last exact
    evaluation, while ``|omega_k - w| dt`` stays within 4 ulp of the phase (``omega`` is
    the phase difference over ``dt``, so it varies in its last bits). The harmonics then
    differ from ``cos``/``sin`` of the rounded phase by about that phase's own rounding
    (4 s at 18 Hz: outputs equal to ~3e-13 of each signal)."""
    n = xt.shape[0]
    ny = out_mat.shape[1]
    nu = commands.shape[1]
    no = orders.shape[0]
    ns = commands.shape[0]
    nb = blk.shape[0]
    m = pairs.shape[1]
    nc = n - c_lo
    a11, a12, a21, a22 = pairs[0], pairs[1], pairs[2], pairs[3]
    x = xt.copy()
    xn = np.zeros(n)
    c1 = np.empty(no)
    s1 = np.empty(no)
    c0 = np.empty(no)
    s0 = np.empty(no)
    ch = MODAL_CHUNK
    nuc = nu if use_d else 0
    rows = np.zeros((ch, nc + nuc + 2 * no))
    yc = np.empty((ch, ny))
    # views from index 0, so that the inner loops have non-negative induction variables
    # (no wrap-around checks: they vectorise)
    x_a, x_b, xn_a, xn_b = x[nd:nd + m], x[nd + m:n], xn[nd:nd + m], xn[nd + m:n]
    xn_g = xn[g_lo:]
    gam_g = np.ascontiguousarray(gam_t[:, g_lo:])  # (no views inside the loops: each
    # costs a reference count)
    fuse = nu == 4 and g_lo <= nd
    ngd = max(nd - g_lo, 0)  # the dense blocks' Gamma rows (the pairs' in ga, gb)
    ga = np.ascontiguousarray(gam_t[:, nd:nd + m])
    gb = np.ascontiguousarray(gam_t[:, nd + m:n])
    xn_c = xn[c_lo:]
    x_d, xn_d = x[nd:], xn[nd:]
    ng, nr = n - g_lo, n - nd
    live = np.zeros(nb, dtype=np.bool_)
    lazy = np.zeros(nb, dtype=np.bool_)
    for b in range(nb):
        lazy[b] = not forced[b] and not seen[b]
        for i in range(blk[b, 0], blk[b, 1]):
            if x[i] != 0.0:
                live[b] = True
    pending = 0  # samples the lazy blocks are behind
    bad = -1
    cph, sph, cr, sr = 1.0, 0.0, 1.0, 0.0  # exp(1j phi1) and its rotation per sample
    rot_w = math.inf  # no rate yet (|omega - inf| fails every test below)
    since = ROTATE_EVERY
    for k0 in range(0, ns, ch):
        k1 = min(ns, k0 + ch)
        for k in range(k0, k1):
            kk = k - k0
            r = rate[k]
            ph1 = phase0[k] + omega[k] * dt
            if not int_orders:
                _harmonics(ph1, orders, int_orders, c1, s1)
            else:
                if since < ROTATE_EVERY and abs(omega[k] - rot_w) * dt <= 8.9e-16 * abs(ph1):
                    cph, sph = cph * cr - sph * sr, cph * sr + sph * cr
                    since += 1
                else:
                    cph, sph = math.cos(ph1), math.sin(ph1)
                    if not abs(omega[k] - rot_w) * dt <= 8.9e-16 * abs(ph1):
                        rot_w = omega[k]
                        cr, sr = math.cos(rot_w * dt), math.sin(rot_w * dt)
                    since = 1
                _powers(cph, sph, orders, c1, s1)
            for o in range(no):
                rows[kk, nc + nuc + o] = c1[o]
                rows[kk, nc + nuc + no + o] = s1[o]
            for b in range(nb):
                if forced[b] or (live[b] and not lazy[b]):
                    for i in range(blk[b, 0], blk[b, 1]):
                        acc = 0.0
                        for j in range(blk[b, 0], blk[b, 1]):
                            acc += phi[i, j] * x[j]
                        xn[i] = acc
            pending += 1
            if fuse:  # four torques, the pairs' Gamma in the same loop (same sums)
                u0, u1, u2, u3 = commands[k, 0], commands[k, 1], commands[k, 2], commands[k, 3]
                for p in range(m):
                    xa, xb = x_a[p], x_b[p]
                    xn_a[p] = (a11[p] * xa + a12[p] * xb + ga[0, p] * u0 + ga[1, p] * u1
                               + ga[2, p] * u2 + ga[3, p] * u3)
                    xn_b[p] = (a21[p] * xa + a22[p] * xb + gb[0, p] * u0 + gb[1, p] * u1
                               + gb[2, p] * u2 + gb[3, p] * u3)
                for q in range(nu):
                    uq = commands[k, q]
                    for i in range(ngd):
                        xn_g[i] += gam_g[q, i] * uq
            else:
                for p in range(m):
                    xn_a[p] = a11[p] * x_a[p] + a12[p] * x_b[p]
                    xn_b[p] = a21[p] * x_a[p] + a22[p] * x_b[p]
                for q in range(nu):
                    uq = commands[k, q]
                    for i in range(ng):
                        xn_g[i] += gam_g[q, i] * uq
            if use_d:
                for q in range(nu):
                    rows[kk, nc + q] = commands[k, q]
            for j in range(nc):
                rows[kk, j] = xn_c[j]
            if k + 1 < ns:
                r2 = rate[k + 1]
                if r2 != r or abs(phase0[k + 1] - ph1) > 8.9e-16 * abs(ph1):
                    for b in range(nb):
                        if lazy[b]:
                            _lazy_advance(phi, blk[b, 0], blk[b, 1], x, pending)
                            for i in range(blk[b, 0], blk[b, 1]):
                                xn[i] = x[i]
                    pending = 0
                    since = ROTATE_EVERY  # the next phase from cos/sin
                    _harmonics(phase0[k + 1], orders, int_orders, c0, s0)
                    for o in range(no):
                        for i in range(n):
                            xn[i] += (c1[o] * pm_im[r, o, i] + s1[o] * pm_re[r, o, i]
                                      - c0[o] * pm_im[r2, o, i] - s0[o] * pm_re[r2, o, i])
                    for b in range(nb):
                        live[b] = True
                        if lazy[b]:
                            for i in range(blk[b, 0], blk[b, 1]):
                                x[i] = xn[i]
            for b in range(nb):
                if forced[b] or (live[b] and not lazy[b]):
                    for i in range(blk[b, 0], blk[b, 1]):
                        x[i] = xn[i]
            for i in range(nr):
                x_d[i] = xn_d[i]
        nk = k1 - k0
        np.dot(rows[:nk], out_mat, yc[:nk])
        for k in range(k0, k1):
            kk = k - k0
            if multi_rate:
                r = rate[k]
                for o in range(no):
                    co, so = rows[kk, nc + nuc + o], rows[kk, nc + nuc + no + o]
                    for i in range(ny):
                        yc[kk, i] += co * yp_im[r, o, i] + so * yp_re[r, o, i]  # Im(e1 Y)
            ok = True
            for i in range(ny):
                yi = yc[kk, i]
                outs[k, i] = yi
                if not math.isfinite(yi):
                    ok = False
            for q in range(nu):
                uq = commands[k, q]
                outs[k, ny + q] = r_over_kt2 * uq * uq - ke_over_kt * yc[kk, ny - nu + q] * uq
            if not ok and bad < 0:
                bad = k
    for b in range(nb):
        if lazy[b]:
            _lazy_advance(phi, blk[b, 0], blk[b, 1], x, pending)
    r = rate[ns - 1]
    for i in range(n):
        acc = x[i]
        for o in range(no):
            acc += c1[o] * pm_im[r, o, i] + s1[o] * pm_re[r, o, i]
        x_end[i] = acc
    return bad
