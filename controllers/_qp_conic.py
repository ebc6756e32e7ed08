"""The QPAllocator's update problem in Clarabel's conic form, assembled directly.

:class:`controllers.qp.QPAllocator` states its update as a cvxpy problem (DPP, built once
and re-solved with new parameter values). cvxpy's per-solve work -- validating and
applying some 30 parameters, the reduction chain's bookkeeping, unpacking -- costs
several times the Clarabel solve itself on this small problem, and its first solve
compiles the problem (once per controller: every run of a sweep pays it; the measured
figures are in docs/performance.md, "2026-12-17, night", issue 14).
:class:`ConicUpdate` writes the same problem straight into Clarabel's form (``min x'Px/2
+ q'x`` s.t. ``Ax + s = b``, ``s`` in zero, non-negative and second-order cones) with numpy
and solves it with ``clarabel`` directly, the solver cvxpy calls by default.

It is the same optimisation problem: the objective is cvxpy's up to its constant term,
and each sum of norms ``sum_k |v_k| <= c`` becomes ``sum_k t_k <= c`` with the
epigraph cones ``|v_k| <= t_k`` (``|mean| + sum <= peak`` as the two signs); the optimal
``(Du, mean, slack)`` is therefore the same up to the interior-point tolerance
(``tests/test_qp_conic.py`` compares the two on the updates of closed-loop runs, with
the tolerance stated there). The parameter holders (``self.p[name].value``) and the
variable holders (``dr``, ``di``, ``mean``, ``slack``, ``stroke_slack``: ``.value``)
have the names and shapes of the cvxpy problem's, so that QPAllocator fills and reads
either in the same way.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import scipy.sparse as sp

__all__ = ["ConicUpdate", "Holder"]


class Holder:
    """A named value (the ``.value`` of a cvxpy Parameter or Variable)."""

    __slots__ = ("value",)

    def __init__(self, value: Any = None) -> None:
        self.value = value


_STATUS = {"Solved": "optimal", "AlmostSolved": "optimal_inaccurate",
           "PrimalInfeasible": "infeasible", "DualInfeasible": "unbounded",
           "AlmostPrimalInfeasible": "infeasible_inaccurate",
           "AlmostDualInfeasible": "unbounded_inaccurate"}


class ConicUpdate:
    """The update problem of a QPAllocator (see :class:`controllers.qp.QPAllocator` for
    its statement) for fixed sizes and constraint set.

    Parameters
    ----------
    m, na, ns, nst : int
        Harmonics, actuators, sensors, stroke-limited actuators.
    sign : float
        Drive direction ``s`` (+1 or -1).
    sampled : bool
        Sampled peak constraint (``C``, ``S`` [-], ``shrink`` [-] given), else worst case.
    non_reversing : bool
        The pump-shaft constraint with the mean optimised; False: the mean fixed.
    change_limit_nm, mean_change_limit_nm : float
        Per-update limits [N m].
    """

    def __init__(self, m: int, na: int, ns: int, nst: int, sign: float, sampled: bool,
                 non_reversing: bool, change_limit_nm: float, mean_change_limit_nm: float,
                 C: np.ndarray | None = None, S: np.ndarray | None = None,
                 shrink: float = 1.0) -> None:
        self.m, self.na, self.ns, self.nst = m, na, ns, nst
        self.sign, self.sampled, self.non_reversing = float(sign), sampled, non_reversing
        self.cl, self.mcl = float(change_limit_nm), float(mean_change_limit_nm)
        self.C, self.S, self.shrink = C, S, float(shrink)
        self.p: dict[str, Any] = {
            name: Holder() for name in ("zr", "zi", "uor", "uoi", "mold", "t0r", "t0i",
                                        "rho", "peak", "rms", "margin", "mlim", "mfix")}
        for name in ("Tr", "Ti", "Pr", "Pi"):
            self.p[name] = [Holder() for _ in range(m)]
        if nst:
            self.p["s0r"], self.p["s0i"] = Holder(), Holder()
            self.p["Sr"] = [Holder() for _ in range(m)]
            self.p["Si"] = [Holder() for _ in range(m)]
        self.dr, self.di, self.mean, self.slack = Holder(), Holder(), Holder(), Holder()
        self.stroke_slack = Holder() if nst else None
        self.status = "not run"
        # variable layout
        n = 0
        self.i_dr = np.arange(m * na).reshape(m, na)
        self.i_di = m * na + self.i_dr
        n = 2 * m * na
        self.i_mean = n + np.arange(na)
        self.i_slack = n + na + np.arange(na)
        n += 2 * na
        self.i_ss = n + np.arange(nst)
        n += nst
        self.i_t = None
        if not sampled:
            self.i_t = n + np.arange(m * na).reshape(m, na)
            n += m * na
        self.i_g = None
        if non_reversing:
            self.i_g = n + np.arange(m * na).reshape(m, na)
            n += m * na
        self.i_h = None
        if nst:
            self.i_h = n + np.arange(m * nst).reshape(m, nst)
            n += m * nst
        self.n = n
        self._settings = None

    # ------------------------------------------------------------------ assembly
    def _objective(self) -> tuple[np.ndarray, np.ndarray]:
        m, na, p = self.m, self.na, self.p
        P = np.zeros((self.n, self.n))
        q = np.zeros(self.n)
        zr, zi = np.asarray(p["zr"].value, float), np.asarray(p["zi"].value, float)
        for k in range(m):
            Tr, Ti = p["Tr"][k].value, p["Ti"][k].value
            M = np.block([[Tr, -Ti], [Ti, Tr]])  # [er; ei] = e0 + M [dr_k; di_k]
            e0 = np.concatenate([zr[k], zi[k]])
            cols = np.concatenate([self.i_dr[k], self.i_di[k]])
            P[np.ix_(cols, cols)] += 2.0 * (M.T @ M)
            q[cols] += 2.0 * (M.T @ e0)
        rho = float(p["rho"].value)
        du = np.arange(2 * m * na)
        P[du, du] += 2.0 * rho
        if self.non_reversing:
            q[self.i_mean] += 1e-8 * self.sign
            q[self.i_slack] += 1e4
        if self.nst:
            q[self.i_ss] += 1e4
        return P, q

    def _constraints(self) -> tuple[np.ndarray, np.ndarray, list[Any]]:
        import clarabel

        m, na, nst, s, p = self.m, self.na, self.nst, self.sign, self.p
        n = self.n
        uor, uoi = np.asarray(p["uor"].value, float), np.asarray(p["uoi"].value, float)
        peak, rms = np.asarray(p["peak"].value, float), np.asarray(p["rms"].value, float)
        mold = np.asarray(p["mold"].value, float)
        zero_rows: list[np.ndarray] = []
        zero_b: list[float] = []
        lin_rows: list[np.ndarray] = []
        lin_b: list[float] = []
        soc: list[tuple[np.ndarray, np.ndarray]] = []

        def row() -> np.ndarray:
            return np.zeros(n)

        def affine_cone(k: int, t_col: int, re: np.ndarray, im: np.ndarray, c_re: float,
                        c_im: float) -> None:
            """|c + (re + i im) Du_k| <= x[t_col]: the modulus of a complex affine
            function of order k's command change, as a 3-row second-order cone."""
            G = np.zeros((3, n))
            G[0, t_col] = -1.0
            G[1, self.i_dr[k]] = -re
            G[1, self.i_di[k]] = im
            G[2, self.i_di[k]] = -re
            G[2, self.i_dr[k]] = -im
            soc.append((G, np.array([0.0, c_re, c_im])))

        if not self.non_reversing:
            mfix = np.asarray(p["mfix"].value, float)
            for a in range(na):
                r = row()
                r[self.i_mean[a]] = 1.0
                zero_rows.append(r)
                zero_b.append(mfix[a])
                r = row()
                r[self.i_slack[a]] = 1.0
                zero_rows.append(r)
                zero_b.append(0.0)
        for a in range(na):
            if self.sampled:
                C, S = self.C, self.S
                base = C @ uor[:, a] - S @ uoi[:, a]  # the held command's samples
                for j in range(C.shape[0]):
                    for sg in (1.0, -1.0):
                        r = row()
                        r[self.i_mean[a]] = sg
                        r[self.i_dr[:, a]] = sg * C[j]
                        r[self.i_di[:, a]] = -sg * S[j]
                        lin_rows.append(r)
                        lin_b.append(self.shrink * peak[a] - sg * base[j])
            else:
                for sg in (1.0, -1.0):
                    r = row()
                    r[self.i_mean[a]] = sg
                    r[self.i_t[:, a]] = 1.0
                    lin_rows.append(r)
                    lin_b.append(peak[a])
                for k in range(m):  # |u_k + Du_k| <= t_k
                    G = np.zeros((3, n))
                    G[0, self.i_t[k, a]] = -1.0
                    G[1, self.i_dr[k, a]] = -1.0
                    G[2, self.i_di[k, a]] = -1.0
                    soc.append((G, np.array([0.0, uor[k, a], uoi[k, a]])))
            # RMS: |(mean, (u + Du) / sqrt 2)| <= rms
            G = np.zeros((2 + 2 * m, n))
            h = np.zeros(2 + 2 * m)
            h[0] = rms[a]
            G[1, self.i_mean[a]] = -1.0
            r2 = 1.0 / math.sqrt(2.0)
            G[2 + np.arange(m), self.i_dr[:, a]] = -r2
            G[2 + m + np.arange(m), self.i_di[:, a]] = -r2
            h[2:2 + m] = uor[:, a] * r2
            h[2 + m:] = uoi[:, a] * r2
            soc.append((G, h))
            for k in range(m):  # |Du_k| <= change limit
                G = np.zeros((3, n))
                G[1, self.i_dr[k, a]] = -1.0
                G[2, self.i_di[k, a]] = -1.0
                soc.append((G, np.array([self.cl, 0.0, 0.0])))
            for sg in (1.0, -1.0):  # |mean - mean_old| <= mean change limit
                r = row()
                r[self.i_mean[a]] = sg
                lin_rows.append(r)
                lin_b.append(self.mcl + sg * mold[a])
            r = row()  # slack >= 0
            r[self.i_slack[a]] = -1.0
            lin_rows.append(r)
            lin_b.append(0.0)
        if self.non_reversing:
            t0r, t0i = np.asarray(p["t0r"].value, float), np.asarray(p["t0i"].value, float)
            margin = np.asarray(p["margin"].value, float)
            mlim = np.asarray(p["mlim"].value, float)
            for a in range(na):
                r = row()  # s mean - sum_k g_k + slack >= margin
                r[self.i_mean[a]] = -s
                r[self.i_g[:, a]] = 1.0
                r[self.i_slack[a]] = -1.0
                lin_rows.append(r)
                lin_b.append(-margin[a])
                r = row()  # s mean >= margin
                r[self.i_mean[a]] = -s
                lin_rows.append(r)
                lin_b.append(-margin[a])
                r = row()  # s mean <= cavitation limit
                r[self.i_mean[a]] = s
                lin_rows.append(r)
                lin_b.append(mlim[a])
                for k in range(m):  # |tau_k| <= g_k, tau_k = t0_k + P_k Du_k
                    affine_cone(k, self.i_g[k, a], p["Pr"][k].value[a],
                                p["Pi"][k].value[a], t0r[k, a], t0i[k, a])
        if nst:
            s0r, s0i = np.asarray(p["s0r"].value, float), np.asarray(p["s0i"].value, float)
            for j in range(nst):
                r = row()  # sum_k h_k <= 1 + stroke slack
                r[self.i_h[:, j]] = 1.0
                r[self.i_ss[j]] = -1.0
                lin_rows.append(r)
                lin_b.append(1.0)
                r = row()
                r[self.i_ss[j]] = -1.0
                lin_rows.append(r)
                lin_b.append(0.0)
                for k in range(m):  # |s_kj| <= h_kj, s_kj = s0_kj + S_k[j] Du_k
                    affine_cone(k, self.i_h[k, j], p["Sr"][k].value[j],
                                p["Si"][k].value[j], s0r[k, j], s0i[k, j])
        blocks = zero_rows + lin_rows
        A = np.vstack([np.array(blocks).reshape(-1, n)] + [G for G, _ in soc])
        b = np.concatenate([np.asarray(zero_b + lin_b, float)] + [h for _, h in soc])
        cones: list[Any] = []
        if zero_rows:
            cones.append(clarabel.ZeroConeT(len(zero_rows)))
        cones.append(clarabel.NonnegativeConeT(len(lin_rows)))
        cones.extend(clarabel.SecondOrderConeT(G.shape[0]) for G, _ in soc)
        return A, b, cones

    # ------------------------------------------------------------------ solve
    def solve(self) -> str:
        """Solve with the present parameter values; sets the variable holders (None when
        the solver returns no solution) and returns the status (cvxpy's names:
        ``"optimal"``, ``"optimal_inaccurate"``, ``"infeasible"`` ...)."""
        import clarabel

        P, q = self._objective()
        A, b, cones = self._constraints()
        if self._settings is None:
            self._settings = clarabel.DefaultSettings()
            self._settings.verbose = False
        solver = clarabel.DefaultSolver(sp.csc_matrix(np.triu(P)), q, sp.csc_matrix(A), b,
                                        cones, self._settings)
        sol = solver.solve()
        name = str(sol.status).split(".")[-1]
        self.status = _STATUS.get(name, name.lower())
        m, na = self.m, self.na
        if self.status in ("optimal", "optimal_inaccurate"):
            x = np.asarray(sol.x, float)
            self.dr.value = x[self.i_dr].reshape(m, na)
            self.di.value = x[self.i_di].reshape(m, na)
            self.mean.value = x[self.i_mean]
            self.slack.value = x[self.i_slack]
            if self.stroke_slack is not None:
                self.stroke_slack.value = x[self.i_ss]
        else:
            for v in (self.dr, self.di, self.mean, self.slack, self.stroke_slack):
                if v is not None:
                    v.value = None
        return self.status
