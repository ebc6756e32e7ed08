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

The sparsity of ``P`` and ``A``, the cones and every constant entry are built once per
process for each size and constraint set (:meth:`ConicUpdate._build_structure`, shared by
the controllers of a sweep); each update writes only the numbers
that change, vectorised, and drops the zero entries as ``scipy.sparse.csc_matrix`` of
the dense matrices did, so that Clarabel receives bit for bit the matrices of the dense
assembly this replaced (``tests/test_qp_conic.py`` checks it against that assembly) and
returns the same solution. A new ``clarabel.DefaultSolver`` is made per update:
``DefaultSolver.update`` (clarabel >= 0.6, with ``presolve_enable = False`` and the
zeros kept) rescales the new data with the first problem's equilibration, a different
computation -- measured on the 20 Hz proof-of-concept updates: 0.33 against 0.39 ms CPU
per solve, solutions apart by up to 2.3e-5 in ``x`` (docs/performance.md, 2026-12-18).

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

import functools
import math
from typing import Any

import numpy as np
import scipy.sparse as sp
from numba import njit

__all__ = ["ConicUpdate", "Holder", "Stack"]


class Holder:
    """A named value (the ``.value`` of a cvxpy Parameter or Variable)."""

    __slots__ = ("value",)

    def __init__(self, value: Any = None) -> None:
        self.value = value


class _Item(Holder):
    """Holder ``k`` of a :class:`Stack`: its value is ``stack.whole[k]`` while the stack
    holds a whole array; setting it drops the whole array (the items then hold their own
    values)."""

    __slots__ = ("_stack", "_k", "_v")

    def __init__(self, stack: "Stack", k: int) -> None:
        self._stack, self._k, self._v = stack, k, None

    def __getstate__(self) -> tuple[Any, int, Any]:  # (copies and pickles: not ``value``)
        return self._stack, self._k, self._v

    def __setstate__(self, state: tuple[Any, int, Any]) -> None:
        self._stack, self._k, self._v = state

    @property  # type: ignore[override]
    def value(self) -> Any:
        w = self._stack.whole
        return self._v if w is None else w[self._k]

    @value.setter
    def value(self, v: Any) -> None:
        st = self._stack
        if st.whole is not None:  # the other items keep their slices of it
            for i, item in enumerate(st):
                item._v = st.whole[i]
            st.whole = None
        self._v = v


class Stack(list):
    """The per-order parameters ``p[name][k].value`` (cvxpy: one Parameter each) as
    holders that may also be given all at once: ``whole`` (shape (m, ...)), read by the
    assembly without stacking the holders' values."""

    whole: Any = None

    def __init__(self, m: int) -> None:
        super().__init__(_Item(self, k) for k in range(m))

    def stacked(self) -> np.ndarray:
        """The values as one float array (m, ...)."""
        if self.whole is not None:
            return np.asarray(self.whole, float)
        return np.array([h.value for h in self], float)


_STATUS = {"Solved": "optimal", "AlmostSolved": "optimal_inaccurate",
           "PrimalInfeasible": "infeasible", "DualInfeasible": "unbounded",
           "AlmostPrimalInfeasible": "infeasible_inaccurate",
           "AlmostDualInfeasible": "unbounded_inaccurate"}
_STATUS_OF: dict[Any, str] = {}  # clarabel status value -> the name above


#: what :meth:`ConicUpdate._build_structure` sets, shared by the instances of one
#: structure (arrays read-only)
_SHARED = ("_b_groups", "_g_shaft", "_g_stroke", "n_rows", "_b0", "_a_order", "_a_tmpl",
           "_a_rows", "_a_cols", "_a_indptr", "_p_iu", "_p_diag", "_p_order", "_p_rows",
           "_p_cols", "_p_indptr", "_q0", "_cols_k", "_cone_dims", "_kern")
_STRUCTURES: dict[tuple[Any, ...], dict[str, Any]] = {}
_EMPTY1, _EMPTY2 = np.zeros(0), np.zeros((0, 0))


@njit(cache=True, error_model="numpy")
def _compact(vals, idx, ptr, ncol, data_out, idx_out, ptr_out):
    """The CSC entries ``vals`` (pattern ``idx``, ``ptr``) without their zeros, as
    ``scipy.sparse.csc_matrix`` of the dense matrix drops them (``v != 0``: -0.0 goes,
    NaN stays), into the ``*_out`` buffers; returns the number kept."""
    n = 0
    ptr_out[0] = 0
    for c in range(ncol):
        for i in range(ptr[c], ptr[c + 1]):
            v = vals[i]
            if v != 0.0:
                data_out[n] = v
                idx_out[n] = idx[i]
                n += 1
        ptr_out[c + 1] = n
    return n


@njit(cache=True, error_model="numpy")
def _normal_inputs(Tr, Ti, zr, zi, M, e0):
    """``M_k = [[Tr_k, -Ti_k], [Ti_k, Tr_k]]`` into ``M`` (m, 2 ns, 2 na) and ``e0_k =
    [zr_k, zi_k]`` into ``e0`` (m, 2 ns): the copies and negations of the numpy blocks
    they replace."""
    m, ns, na = Tr.shape
    for k in range(m):
        for s in range(ns):
            for a in range(na):
                M[k, s, a] = Tr[k, s, a]
                M[k, s, na + a] = -Ti[k, s, a]
                M[k, ns + s, a] = Ti[k, s, a]
                M[k, ns + s, na + a] = Tr[k, s, a]
            e0[k, s] = zr[k, s]
            e0[k, ns + s] = zi[k, s]


@njit(cache=True, error_model="numpy")
def _assemble(G, g, rho2, q0, cols_k, p_k, p_r, p_c, p_dg, q, p_vals,
              b, uor, uoi, peak, rms, mold, mfix, margin, mlim, t0r, t0i, Pr, Pi,
              s0r, s0i, Sr, Si, base, shrink, mcl, sampled, non_reversing,
              g_mfix, g_peak, g_t, g_mold, g_rms0, g_rmsu, g_margin, g_mlim, g_shaft,
              g_stroke, a_const, a_shaft, a_stroke, a_vals):
    """One update's numbers of the problem, the same operations as the numpy assembly
    they replace (:meth:`ConicUpdate._objective_numpy`, ``_constraints_numpy``), entry by
    entry: ``P``'s entries in CSC order (``p_vals``, zeros kept) and ``q`` from the
    normal matrices ``G = M_k' M_k`` and ``g = M_k' e0_k`` (numpy's products, passed
    in); ``b``'s changing rows in place; ``A``'s entries in CSC order (``a_vals``, zeros
    kept). ``base`` (sampled peak): the held command's samples per actuator."""
    # objective: v = 2 G[k, i, j] (+ 2 rho on the diagonal), q = q0 + 2 g at cols_k
    for i in range(p_vals.shape[0]):
        v = 2.0 * G[p_k[i], p_r[i], p_c[i]]
        if p_dg[i]:
            v = v + rho2
        p_vals[i] = v
    for i in range(q0.shape[0]):
        q[i] = q0[i]
    m, n2 = cols_k.shape
    for k in range(m):
        for i in range(n2):
            c = cols_k[k, i]
            q[c] = q0[c] + 2.0 * g[k, i, 0]
    # constraints: b
    na = peak.shape[0]
    if not non_reversing:
        for a in range(na):
            b[g_mfix[a]] = mfix[a]
    if sampled:
        n_c = base.shape[1]
        for a in range(na):
            sp_ = shrink * peak[a]
            for j in range(n_c):
                b[g_peak[2 * (a * n_c + j)]] = sp_ - base[a, j]
                b[g_peak[2 * (a * n_c + j) + 1]] = sp_ + base[a, j]
    else:
        for a in range(na):
            b[g_peak[2 * a]] = peak[a]
            b[g_peak[2 * a + 1]] = peak[a]
            for k in range(m):
                b[g_t[a, k, 0]] = uor[k, a]
                b[g_t[a, k, 1]] = uoi[k, a]
    r2 = 1.0 / math.sqrt(2.0)
    for a in range(na):
        b[g_mold[2 * a]] = mcl + 1.0 * mold[a]
        b[g_mold[2 * a + 1]] = mcl + -1.0 * mold[a]
        b[g_rms0[a]] = rms[a]
        for k in range(m):
            b[g_rmsu[a, k]] = uor[k, a] * r2
            b[g_rmsu[a, m + k]] = uoi[k, a] * r2
    for i in range(a_const.shape[0]):
        a_vals[i] = a_const[i]
    if non_reversing:
        for a in range(na):
            b[g_margin[a, 0]] = -margin[a]
            b[g_margin[a, 1]] = -margin[a]
            b[g_mlim[a]] = mlim[a]
        _affine_into(b, g_shaft, t0r, t0i, Pr, Pi, a_shaft, a_vals)
    if s0r.shape[1]:
        _affine_into(b, g_stroke, s0r, s0i, Sr, Si, a_stroke, a_vals)


@njit(cache=True, error_model="numpy", inline="always")
def _affine_into(b, rows, c_re, c_im, re, im, pos, a_vals):
    """The affine cones ``|c + (re + i im) Du_k|`` of ``affine`` in
    :meth:`ConicUpdate._build_structure`: ``b`` rows (j, k) = (Re c, Im c), the ``A``
    entries (j, k, [-re, im, -re, -im], actuator) at their CSC positions ``pos``."""
    m, nj, na = re.shape
    n = 0
    for j in range(nj):
        for k in range(m):
            b[rows[j, k, 0]] = c_re[k, j]
            b[rows[j, k, 1]] = c_im[k, j]
            for a in range(na):
                a_vals[pos[n + a]] = -re[k, j, a]
                a_vals[pos[n + na + a]] = im[k, j, a]
                a_vals[pos[n + 2 * na + a]] = -re[k, j, a]
                a_vals[pos[n + 3 * na + a]] = -im[k, j, a]
            n += 4 * na


@functools.lru_cache(maxsize=64)
def _clarabel_cones(dims: tuple[tuple[str, int], ...]) -> list[Any]:
    """The clarabel cone objects of ``dims`` (kind, size), made once per process: they
    cannot be pickled or deep-copied, so a ConicUpdate (and a QPAllocator holding one)
    keeps only the sizes."""
    import clarabel

    kinds = {"zero": clarabel.ZeroConeT, "nonneg": clarabel.NonnegativeConeT,
             "soc": clarabel.SecondOrderConeT}
    return [kinds[k](d) for k, d in dims]


@functools.lru_cache(maxsize=1)
def _clarabel() -> Any:
    """The clarabel module (imported at the first solve, not with this module)."""
    import clarabel

    return clarabel


@functools.lru_cache(maxsize=1)
def _settings() -> Any:
    """Clarabel's default settings, quiet (one object: each solver copies it; not
    picklable either)."""
    import clarabel

    s = clarabel.DefaultSettings()
    s.verbose = False
    return s


class _CscLists:
    """A CSC matrix as the attributes ``clarabel.DefaultSolver`` reads, held as Python
    lists: the solver copies each array element by element, which from lists costs
    about a third of what it costs from numpy arrays (measured with clarabel 0.11.1 on
    the 20 Hz proof-of-concept update, 85 + 15 entries: 90 against 59 us per solver
    construction; docs/performance.md, 2026-12-18, q6). The same numbers, so the same
    solve."""

    __slots__ = ("data", "indices", "indptr", "shape", "has_canonical_format")

    def __init__(self, data: list[float], indices: list[int], indptr: list[int],
                 shape: tuple[int, int]) -> None:
        self.data, self.indices, self.indptr, self.shape = data, indices, indptr, shape
        self.has_canonical_format = True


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
            self.p[name] = Stack(m)
        if nst:
            self.p["s0r"], self.p["s0i"] = Holder(), Holder()
            self.p["Sr"] = Stack(m)
            self.p["Si"] = Stack(m)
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
        # the structure depends on the sizes and the constant data alone: built once per
        # process for each (every run of a sweep builds the same one)
        key = (m, na, ns, nst, self.sign, sampled, non_reversing, self.cl, self.mcl,
               self.shrink, None if C is None else (C.shape, C.tobytes(), S.tobytes()))
        shared = _STRUCTURES.get(key)
        if shared is None:
            self._build_structure()
            shared = {k: getattr(self, k) for k in _SHARED}
            for v in shared.values():
                if isinstance(v, np.ndarray):
                    v.flags.writeable = False
            if len(_STRUCTURES) >= 32:
                _STRUCTURES.clear()
            _STRUCTURES[key] = shared
        else:
            self.__dict__.update(shared)
        self._b = self._b0.copy()  # b: the constants, the changing rows written per update
        self._M = np.empty((m, 2 * ns, 2 * na))
        self._e0 = np.empty((m, 2 * ns))
        # per-update values of the compiled assembly (:meth:`_fill`) and the buffers of
        # the matrices without their zeros (:meth:`_dropped`)
        n_p, n_a = self._p_rows.shape[0], self._a_rows.shape[0]
        self._qv, self._pv, self._av = np.empty(n), np.empty(n_p), np.empty(n_a)
        self._pbuf = (np.empty(n_p), np.empty(n_p, np.int32), np.empty(n + 1, np.int32))
        self._abuf = (np.empty(n_a), np.empty(n_a, np.int32), np.empty(n + 1, np.int32))
        self._z2, self._z3 = np.zeros((m, 0)), np.zeros((m, 0, na))  # absent parts
        self._mats: dict[str, sp.csc_matrix] = {}
        # name -> (indices, indptr) of the full pattern and the same as lists
        self._pattern_lists: dict[str, tuple[np.ndarray, np.ndarray, list[int], list[int]]] = {}

    # ------------------------------------------------------------------ structure
    def _build_structure(self) -> None:
        """The problem's rows, cones and sparsity, once: every constant entry of ``A`` and
        ``b`` written here, and the positions of the entries that change per update.

        Rows in order: the zero cone (the fixed mean, ``non_reversing=False``), the
        non-negative cone (peak, mean change, slack >= 0, shaft, stroke sums), then the
        second-order cones in order (per actuator: the peak epigraphs ``|u_k + Du_k| <=
        t_k`` (worst case), the RMS cone, the change limits; then the shaft cones
        ``|tau_k| <= g_k`` and the stroke cones ``|s_kj| <= h_kj``). Entries are kept in
        a *template* order (constants first, then each per-update group contiguous) and
        mapped once to the CSC order of the matrix.
        """
        m, na, nst, n, s = self.m, self.na, self.nst, self.n, self.sign
        n_c = self.C.shape[0] if self.sampled else 0
        n_zero = 0 if self.non_reversing else 2 * na
        n_lin = na * ((2 * n_c if self.sampled else 2) + 3) \
            + (3 * na if self.non_reversing else 0) + 2 * nst
        rows: list[int] = []  # A entries in template order
        cols: list[int] = []
        vals: list[float] = []  # constant values (placeholders 0.0 for the groups)
        b0: list[tuple[int, float]] = []  # constant entries of b (rows not listed: 0)
        self._b_groups: dict[str, np.ndarray] = {}  # name -> rows of b, value order

        def const(r: int, c: Any, v: Any) -> None:
            c = np.atleast_1d(c)
            rows.extend([r] * c.size)
            cols.extend(int(x) for x in c)
            vals.extend(np.broadcast_to(np.asarray(v, float), c.shape).tolist())

        zr = 0  # next zero-cone row
        lr = n_zero  # next non-negative row
        b_mfix, b_mold, b_margin, b_mlim = [], [], [], []
        peak_rows = []
        if not self.non_reversing:
            for a in range(na):
                const(zr, self.i_mean[a], 1.0)  # mean = mfix
                b_mfix.append(zr)
                const(zr + 1, self.i_slack[a], 1.0)  # slack = 0
                zr += 2
        for a in range(na):
            if self.sampled:
                C, S = self.C, self.S
                for j in range(n_c):
                    for sg in (1.0, -1.0):  # sg (mean + samples) <= shrink peak
                        const(lr, self.i_mean[a], sg)
                        const(lr, self.i_dr[:, a], sg * C[j])
                        const(lr, self.i_di[:, a], -sg * S[j])
                        peak_rows.append(lr)
                        lr += 1
            else:
                for sg in (1.0, -1.0):  # sg mean + sum_k t_k <= peak
                    const(lr, self.i_mean[a], sg)
                    const(lr, self.i_t[:, a], 1.0)
                    peak_rows.append(lr)
                    lr += 1
            for sg in (1.0, -1.0):  # |mean - mean_old| <= mean change limit
                const(lr, self.i_mean[a], sg)
                b_mold.append(lr)
                lr += 1
            const(lr, self.i_slack[a], -1.0)  # slack >= 0
            lr += 1
        if self.non_reversing:
            for a in range(na):
                const(lr, self.i_mean[a], -s)  # s mean - sum_k g_k + slack >= margin
                const(lr, self.i_g[:, a], 1.0)
                const(lr, self.i_slack[a], -1.0)
                const(lr + 1, self.i_mean[a], -s)  # s mean >= margin
                b_margin.append((lr, lr + 1))
                const(lr + 2, self.i_mean[a], s)  # s mean <= cavitation limit
                b_mlim.append(lr + 2)
                lr += 3
        for j in range(nst):
            const(lr, self.i_h[:, j], 1.0)  # sum_k h_k <= 1 + stroke slack
            const(lr, self.i_ss[j], -1.0)
            b0.append((lr, 1.0))
            const(lr + 1, self.i_ss[j], -1.0)
            lr += 2
        assert zr == n_zero and lr == n_zero + n_lin
        r = lr  # next second-order-cone row
        soc: list[int] = []
        b_t, b_rms0, b_rmsu, b_cl = [], [], [], []
        r2 = 1.0 / math.sqrt(2.0)
        for a in range(na):
            if not self.sampled:
                for k in range(m):  # |u_k + Du_k| <= t_k: b = (0, Re u_k, Im u_k)
                    const(r, self.i_t[k, a], -1.0)
                    const(r + 1, self.i_dr[k, a], -1.0)
                    const(r + 2, self.i_di[k, a], -1.0)
                    b_t.append((r + 1, r + 2))
                    soc.append(3)
                    r += 3
            # RMS: |(mean, (u + Du) / sqrt 2)| <= rms
            b_rms0.append(r)
            const(r + 1, self.i_mean[a], -1.0)
            for k in range(m):
                const(r + 2 + k, self.i_dr[k, a], -r2)
            for k in range(m):
                const(r + 2 + m + k, self.i_di[k, a], -r2)
            b_rmsu.append(r + 2 + np.arange(2 * m))
            soc.append(2 + 2 * m)
            r += 2 + 2 * m
            for k in range(m):  # |Du_k| <= change limit
                const(r + 1, self.i_dr[k, a], -1.0)
                const(r + 2, self.i_di[k, a], -1.0)
                b_cl.append(r)
                soc.append(3)
                r += 3

        def affine(t_cols: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            """Cones ``|c + (re + i im) Du_k| <= x[t_col]`` for each (row j, order k):
            their constant entries and the rows of ``b`` for ``(Re c, Im c)``; the
            changing entries (row 1: ``-re`` on ``dr_k``, ``im`` on ``di_k``; row 2:
            ``-re`` on ``di_k``, ``-im`` on ``dr_k``) are appended in the order
            (j, k, those four, actuator)."""
            nonlocal r
            first = r
            cr = []
            for j in range(t_cols.shape[1]):
                for k in range(m):
                    const(r, t_cols[k, j], -1.0)
                    cr.append((r + 1, r + 2))
                    soc.append(3)
                    r += 3
            r = first
            for j in range(t_cols.shape[1]):
                for k in range(m):
                    for rr, cc in ((r + 1, self.i_dr[k]), (r + 1, self.i_di[k]),
                                   (r + 2, self.i_di[k]), (r + 2, self.i_dr[k])):
                        rows.extend([rr] * na)
                        cols.extend(int(x) for x in cc)
                        vals.extend([0.0] * na)
                    r += 3
            return np.asarray(cr, int).reshape(t_cols.shape[1], m, 2), \
                np.arange(len(rows) - 4 * na * m * t_cols.shape[1], len(rows))

        self._g_shaft = self._g_stroke = None
        if self.non_reversing:
            self._b_groups["shaft"], self._g_shaft = affine(self.i_g)
        if nst:
            self._b_groups["stroke"], self._g_stroke = affine(self.i_h)
        self.n_rows = r
        grp = {"mfix": b_mfix, "peak": peak_rows, "mold": b_mold, "margin": b_margin,
               "mlim": b_mlim, "t": b_t, "rms0": b_rms0, "rmsu": b_rmsu, "cl": b_cl}
        for key, v in grp.items():
            self._b_groups[key] = np.asarray(v, int)
        self._b0 = np.zeros(r)
        for rr, v in b0:
            self._b0[rr] = v
        self._b0[self._b_groups["cl"]] = self.cl
        # A: template order -> CSC order (column-major, rows ascending)
        rows_a, cols_a = np.asarray(rows, np.int64), np.asarray(cols, np.int64)
        order = np.lexsort((rows_a, cols_a))
        self._a_order = order
        self._a_tmpl = np.asarray(vals, float)
        self._a_rows = rows_a[order].astype(np.int32)
        self._a_cols = cols_a[order]
        self._a_indptr = np.searchsorted(self._a_cols, np.arange(n + 1)).astype(np.int32)
        assert len(set(zip(rows, cols))) == len(rows), "an entry of A written twice"
        # P (upper triangle): per order k the block of (dr_k, di_k), rows <= cols
        iu0, iu1 = np.triu_indices(2 * na)
        blk = np.concatenate([self.i_dr, self.i_di], axis=1)  # (m, 2 na), ascending
        pr, pc = blk[:, iu0].ravel(), blk[:, iu1].ravel()
        self._p_iu = (iu0, iu1)
        self._p_diag = np.tile(iu0 == iu1, m)
        order = np.lexsort((pr, pc))
        self._p_order = order
        self._p_rows = pr[order].astype(np.int32)
        self._p_cols = pc[order]
        self._p_indptr = np.searchsorted(self._p_cols, np.arange(n + 1)).astype(np.int32)
        self._q0 = np.zeros(n)
        if self.non_reversing:
            self._q0[self.i_mean] += 1e-8 * self.sign
            self._q0[self.i_slack] += 1e4
        if nst:
            self._q0[self.i_ss] += 1e4
        self._cols_k = blk
        self._cone_dims = ((("zero", n_zero),) if n_zero else ()) + (("nonneg", n_lin),) \
            + tuple(("soc", d) for d in soc)
        # the compiled assembly's constant arrays (:func:`_assemble`): P's entries in CSC
        # order as (order k, row, column, diagonal) of the normal matrices; A's constant
        # entries in CSC order and the CSC positions of the per-update ones
        ntri = iu0.shape[0]
        a_inv = np.empty_like(self._a_order)
        a_inv[self._a_order] = np.arange(self._a_order.shape[0])
        t = self._p_order % ntri
        g = self._b_groups
        i64 = np.int64

        def rows3(key: str) -> np.ndarray:
            v = g.get(key)
            return np.zeros((0, m, 2), i64) if v is None or not v.size \
                else np.ascontiguousarray(v, i64)

        self._kern = {
            "p_k": (self._p_order // ntri).astype(i64), "p_r": iu0[t].astype(i64),
            "p_c": iu1[t].astype(i64), "p_dg": (iu0 == iu1)[t],
            "cols_k": np.ascontiguousarray(blk, i64),
            "g_mfix": g["mfix"].astype(i64), "g_peak": g["peak"].astype(i64).ravel(),
            "g_t": g["t"].astype(i64).reshape(na, m, 2) if g["t"].size
            else np.zeros((0, 0, 2), i64),
            "g_mold": g["mold"].astype(i64).ravel(), "g_rms0": g["rms0"].astype(i64),
            "g_rmsu": g["rmsu"].astype(i64).reshape(na, 2 * m),
            "g_margin": g["margin"].astype(i64).reshape(-1, 2),
            "g_mlim": g["mlim"].astype(i64), "g_shaft": rows3("shaft"),
            "g_stroke": rows3("stroke"),
            "a_const": self._a_tmpl[self._a_order],
            "a_shaft": (a_inv[self._g_shaft] if self._g_shaft is not None
                        else np.zeros(0, np.int64)).astype(i64),
            "a_stroke": (a_inv[self._g_stroke] if self._g_stroke is not None
                         else np.zeros(0, np.int64)).astype(i64),
            # (own copies: these stay writeable in every instance, copied or not, so the
            # kernels see one argument type)
            "q0": self._q0.copy(), "p_rows": self._p_rows.copy(),
            "p_ptr": self._p_indptr.copy(), "a_rows": self._a_rows.copy(),
            "a_ptr": self._a_indptr.copy(),
        }

    # ------------------------------------------------------------------ assembly
    def _fill(self) -> None:
        """The present parameter values into ``P``'s and ``A``'s entries in CSC order
        (``self._pv``, ``self._av``, zeros kept), ``q`` (``self._qv``) and ``b``
        (``self._b``): :func:`_assemble`, the numpy assembly's operations entry by entry;
        the products ``M_k' M_k`` and ``M_k' e0_k`` and the sampled peak's samples of
        the held command stay numpy's (the same bits as before by construction)."""
        na, nst, p, K = self.na, self.nst, self.p, self._kern
        M, e0 = self._M, self._e0
        _normal_inputs(p["Tr"].stacked(), p["Ti"].stacked(), np.asarray(p["zr"].value, float),
                       np.asarray(p["zi"].value, float), M, e0)
        Mt = M.transpose(0, 2, 1)
        G = Mt @ M
        gv = Mt @ e0[:, :, None]

        def f(name: str) -> np.ndarray:
            return np.ascontiguousarray(p[name].value, float)

        uor, uoi = f("uor"), f("uoi")
        if self.sampled:
            C, S = self.C, self.S
            base = np.empty((na, C.shape[0]))
            for a in range(na):
                base[a] = C @ uor[:, a] - S @ uoi[:, a]  # the held command's samples
        else:
            base = _EMPTY2
        z2, z3 = self._z2, self._z3
        if self.non_reversing:
            t0r, t0i = f("t0r"), f("t0i")
            Pr = np.ascontiguousarray(p["Pr"].stacked())
            Pi = np.ascontiguousarray(p["Pi"].stacked())
            margin, mlim = f("margin"), f("mlim")
        else:
            t0r = t0i = z2
            Pr = Pi = z3
            margin = mlim = _EMPTY1
        if nst:
            s0r, s0i = f("s0r"), f("s0i")
            Sr = np.ascontiguousarray(p["Sr"].stacked())
            Si = np.ascontiguousarray(p["Si"].stacked())
        else:
            s0r = s0i = z2
            Sr = Si = z3
        mfix = f("mfix") if not self.non_reversing else _EMPTY1
        _assemble(G, gv, 2.0 * float(p["rho"].value), K["q0"], K["cols_k"], K["p_k"],
                  K["p_r"], K["p_c"], K["p_dg"], self._qv, self._pv, self._b, uor, uoi,
                  f("peak"), f("rms"), f("mold"), mfix, margin, mlim, t0r, t0i, Pr, Pi,
                  s0r, s0i, Sr, Si, base, self.shrink, self.mcl, self.sampled,
                  self.non_reversing, K["g_mfix"], K["g_peak"], K["g_t"], K["g_mold"],
                  K["g_rms0"], K["g_rmsu"], K["g_margin"], K["g_mlim"], K["g_shaft"],
                  K["g_stroke"], K["a_const"], K["a_shaft"], K["a_stroke"], self._av)

    def _dropped(self, name: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``P``'s or ``A``'s ``(data, indices, indptr)`` after :meth:`_fill` with the
        zero entries dropped as ``scipy.sparse.csc_matrix`` of the dense matrix drops
        them; the indices and pointers are the structure's own arrays while nothing is
        dropped (the lists of the pattern are then kept, :meth:`_lists`)."""
        K = self._kern
        if name == "P":
            vals, rows, ptr, buf = self._pv, K["p_rows"], K["p_ptr"], self._pbuf
        else:
            vals, rows, ptr, buf = self._av, K["a_rows"], K["a_ptr"], self._abuf
        data, idx, ptr_out = buf
        nk = _compact(vals, rows, ptr, ptr.shape[0] - 1, data, idx, ptr_out)
        if nk == vals.shape[0]:
            return data, rows, ptr
        return data[:nk], idx[:nk], ptr_out

    def _csc(self, name: str, shape: tuple[int, int]) -> sp.csc_matrix:
        """:meth:`_dropped` as a CSC matrix. One matrix object per ``name``, its arrays
        replaced at each call (the constructor's checks cost more than the assembly): the
        indices are sorted and unique by construction."""
        data, rows, indptr = (v.copy() for v in self._dropped(name))
        mat = self._mats.get(name)
        if mat is None:
            mat = self._mats[name] = sp.csc_matrix((data, rows, indptr), shape=shape)
            assert mat.has_canonical_format
        else:
            mat.data, mat.indices, mat.indptr = data, rows, indptr
        return mat

    def _lists(self, name: str, shape: tuple[int, int]) -> _CscLists:
        """:meth:`_dropped` as lists for the solver; the pattern's lists kept while no
        entry is dropped (the pattern is then the structure's)."""
        data, idx, ptr = self._dropped(name)
        pat = self._pattern_lists.get(name)
        if pat is None:
            K = self._kern
            full = (K["p_rows"], K["p_ptr"]) if name == "P" else (K["a_rows"], K["a_ptr"])
            pat = self._pattern_lists[name] = (full[0], full[1], full[0].tolist(),
                                               full[1].tolist())
        if idx is pat[0]:
            return _CscLists(data.tolist(), pat[2], pat[3], shape)
        return _CscLists(data.tolist(), idx.tolist(), ptr.tolist(), shape)

    def _objective(self) -> tuple[sp.csc_matrix, np.ndarray]:
        """``P`` (upper triangle, CSC) and ``q``: sum_k |e0_k + M_k [dr_k; di_k]|^2 + rho
        |Du|^2 = x'Px/2 + q'x + const, ``M_k = [[Tr, -Ti], [Ti, Tr]]``."""
        self._fill()
        return self._csc("P", (self.n, self.n)), self._qv.copy()

    def _constraints(self) -> tuple[sp.csc_matrix, np.ndarray, list[Any]]:
        """``A`` (CSC), ``b`` and the cones for the present parameter values."""
        self._fill()
        return self._csc("A", (self.n_rows, self.n)), self._b, \
            _clarabel_cones(self._cone_dims)

    # ------------------------------------------------------------------ solve
    def solve(self) -> str:
        """Solve with the present parameter values; sets the variable holders (None when
        the solver returns no solution) and returns the status (cvxpy's names:
        ``"optimal"``, ``"optimal_inaccurate"``, ``"infeasible"`` ...)."""
        self._fill()
        solver = _clarabel().DefaultSolver(self._lists("P", (self.n, self.n)), self._qv.tolist(),
                                        self._lists("A", (self.n_rows, self.n)),
                                        self._b.tolist(), _clarabel_cones(self._cone_dims),
                                        _settings())
        sol = solver.solve()
        st = sol.status
        status = _STATUS_OF.get(st)  # (clarabel's status values hash by their kind)
        if status is None:
            name = str(st).split(".")[-1]
            status = _STATUS.get(name, name.lower())
            if len(_STATUS_OF) >= 32:
                _STATUS_OF.clear()
            _STATUS_OF[st] = status
        self.status = status
        m, na = self.m, self.na
        if self.status in ("optimal", "optimal_inaccurate"):
            x = np.asarray(sol.x, float)
            # the variables are contiguous ranges of x (see the layout in __init__):
            # slices of this solve's x, the values x[self.i_dr] etc. would copy
            mn = m * na
            self._x_main = x[:2 * mn + na]  # (dr, di, mean), for solution_finite
            self.dr.value = x[:mn].reshape(m, na)
            self.di.value = x[mn:2 * mn].reshape(m, na)
            self.mean.value = x[2 * mn:2 * mn + na]
            self.slack.value = x[2 * mn + na:2 * mn + 2 * na]
            if self.stroke_slack is not None:
                self.stroke_slack.value = x[2 * mn + 2 * na:2 * mn + 2 * na + self.nst]
        else:
            self._x_main = None
            for v in (self.dr, self.di, self.mean, self.slack, self.stroke_slack):
                if v is not None:
                    v.value = None
        return self.status

    def solution_finite(self) -> bool:
        """The last solve's ``dr``, ``di`` and ``mean`` are all finite (False without a
        solution)."""
        x = getattr(self, "_x_main", None)
        return x is not None and bool(np.isfinite(x).all())
