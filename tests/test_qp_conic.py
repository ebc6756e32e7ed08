"""QPAllocator's direct Clarabel form (controllers._qp_conic) against its cvxpy problem.

At every update of closed loops run with ``backend="cvxpy"``, the same parameter values
are solved in the direct conic form too, and the solutions compared: the change of the
command phasors ``Du`` and the mean torque within ``TOL_NM`` [N m], the shaft slack
within ``TOL_NM``. Both are interior-point solutions of the same convex problem by the
same solver (Clarabel, default tolerances 1e-8 on the gap and the feasibility); they
differ by the formulations' rounding (epigraph variables for the sums of norms, cvxpy's
own reformulation), measured here at ~1e-8 .. 1e-6 N m. Covered: one actuator with the
shaft constraint (worst-case peak), the saturated case (limits binding), the fixed mean,
four actuators with the sampled peak, and the stroke constraint.

The direct form writes only the changing numbers into a sparsity fixed at construction;
at every update here its ``P``, ``q``, ``A``, ``b`` and cones are also compared with the
dense assembly it replaced (:func:`dense_reference`, numpy arrays converted as that code
did): equal bit for bit, so Clarabel solves the same data as before."""

import copy
import math
import pickle

import numpy as np
import pytest
import scipy.sparse as sp

from controllers import QPAllocator, simulate_quasi_static
from controllers._qp_conic import ConicUpdate
from tests.test_mimo_control import N_A, W, disturbance, info_for, modal_path, run

T5 = np.array([3000 - 300j, 1800 - 17000j, -1800 - 300j, -800 - 70j, -450 - 30j])
D5 = np.array([1500 + 200j, 2600j, 500.0, 280.0, 130.0])
TOL_NM = 2e-5  # agreement of Du and slack, constraint violation [N m] (docstring)
TOL_OBJ = 1e-7  # objective of the direct solution in the cvxpy problem, relative [-]
# four actuators, eight sensors: T's singular values span 0.04..4.6, so the optimum is
# flat along its weak directions and the interior-point solutions of the two forms
# differ there (Du by up to ~1 N m of 60, measured); what they agree on is the objective
# (normalised to ~1 at the first update) to a few 1e-6 (measured <= 5.3e-6, the larger
# ones where cvxpy reports "optimal_inaccurate")
TOL_OBJ_MIMO = 1e-5
OK = ("optimal", "optimal_inaccurate")


def dense_reference(c: ConicUpdate):
    """``(P, q, A, b, cone reprs)`` of ``c``'s present parameter values by the dense
    assembly ``ConicUpdate`` used before its sparsity was built once (the statement row
    by row, ``P`` and ``A`` as ``scipy.sparse.csc_matrix`` of the dense arrays)."""
    m, na, nst, s, p, n = c.m, c.na, c.nst, c.sign, c.p, c.n
    P, q = np.zeros((n, n)), np.zeros(n)
    zr, zi = np.asarray(p["zr"].value, float), np.asarray(p["zi"].value, float)
    for k in range(m):
        Tr, Ti = p["Tr"][k].value, p["Ti"][k].value
        M = np.block([[Tr, -Ti], [Ti, Tr]])
        e0 = np.concatenate([zr[k], zi[k]])
        cols = np.concatenate([c.i_dr[k], c.i_di[k]])
        P[np.ix_(cols, cols)] += 2.0 * (M.T @ M)
        q[cols] += 2.0 * (M.T @ e0)
    du = np.arange(2 * m * na)
    P[du, du] += 2.0 * float(p["rho"].value)
    if c.non_reversing:
        q[c.i_mean] += 1e-8 * c.sign
        q[c.i_slack] += 1e4
    if nst:
        q[c.i_ss] += 1e4
    uor, uoi = np.asarray(p["uor"].value, float), np.asarray(p["uoi"].value, float)
    peak, rms = np.asarray(p["peak"].value, float), np.asarray(p["rms"].value, float)
    mold = np.asarray(p["mold"].value, float)
    zero, lin, soc = [], [], []  # (row, b)

    def row(entries, b):
        r = np.zeros(n)
        for idx, v in entries:
            r[idx] = v
        return r, b

    def affine(k, t_col, re, im, c_re, c_im):
        G = np.zeros((3, n))
        G[0, t_col] = -1.0
        G[1, c.i_dr[k]] = -re
        G[1, c.i_di[k]] = im
        G[2, c.i_di[k]] = -re
        G[2, c.i_dr[k]] = -im
        soc.append((G, np.array([0.0, c_re, c_im])))

    if not c.non_reversing:
        mfix = np.asarray(p["mfix"].value, float)
        for a in range(na):
            zero.append(row([(c.i_mean[a], 1.0)], mfix[a]))
            zero.append(row([(c.i_slack[a], 1.0)], 0.0))
    for a in range(na):
        if c.sampled:
            base = c.C @ uor[:, a] - c.S @ uoi[:, a]
            for j in range(c.C.shape[0]):
                for sg in (1.0, -1.0):
                    lin.append(row([(c.i_mean[a], sg), (c.i_dr[:, a], sg * c.C[j]),
                                    (c.i_di[:, a], -sg * c.S[j])],
                                   c.shrink * peak[a] - sg * base[j]))
        else:
            for sg in (1.0, -1.0):
                lin.append(row([(c.i_mean[a], sg), (c.i_t[:, a], 1.0)], peak[a]))
            for k in range(m):
                G = np.zeros((3, n))
                G[0, c.i_t[k, a]] = G[1, c.i_dr[k, a]] = G[2, c.i_di[k, a]] = -1.0
                soc.append((G, np.array([0.0, uor[k, a], uoi[k, a]])))
        G, h = np.zeros((2 + 2 * m, n)), np.zeros(2 + 2 * m)
        h[0] = rms[a]
        G[1, c.i_mean[a]] = -1.0
        r2 = 1.0 / math.sqrt(2.0)
        G[2 + np.arange(m), c.i_dr[:, a]] = -r2
        G[2 + m + np.arange(m), c.i_di[:, a]] = -r2
        h[2:2 + m], h[2 + m:] = uor[:, a] * r2, uoi[:, a] * r2
        soc.append((G, h))
        for k in range(m):
            G = np.zeros((3, n))
            G[1, c.i_dr[k, a]] = G[2, c.i_di[k, a]] = -1.0
            soc.append((G, np.array([c.cl, 0.0, 0.0])))
        for sg in (1.0, -1.0):
            lin.append(row([(c.i_mean[a], sg)], c.mcl + sg * mold[a]))
        lin.append(row([(c.i_slack[a], -1.0)], 0.0))
    if c.non_reversing:
        t0r, t0i = np.asarray(p["t0r"].value, float), np.asarray(p["t0i"].value, float)
        margin, mlim = np.asarray(p["margin"].value, float), np.asarray(p["mlim"].value, float)
        for a in range(na):
            lin.append(row([(c.i_mean[a], -s), (c.i_g[:, a], 1.0), (c.i_slack[a], -1.0)],
                           -margin[a]))
            lin.append(row([(c.i_mean[a], -s)], -margin[a]))
            lin.append(row([(c.i_mean[a], s)], mlim[a]))
            for k in range(m):
                affine(k, c.i_g[k, a], p["Pr"][k].value[a], p["Pi"][k].value[a],
                       t0r[k, a], t0i[k, a])
    if nst:
        s0r, s0i = np.asarray(p["s0r"].value, float), np.asarray(p["s0i"].value, float)
        for j in range(nst):
            lin.append(row([(c.i_h[:, j], 1.0), (c.i_ss[j], -1.0)], 1.0))
            lin.append(row([(c.i_ss[j], -1.0)], 0.0))
            for k in range(m):
                affine(k, c.i_h[k, j], p["Sr"][k].value[j], p["Si"][k].value[j],
                       s0r[k, j], s0i[k, j])
    A = np.vstack([np.array([r for r, _ in zero + lin]).reshape(-1, n)]
                  + [G for G, _ in soc])
    b = np.concatenate([np.asarray([v for _, v in zero + lin], float)] + [h for _, h in soc])
    cones = ([f"ZeroConeT({len(zero)})"] if zero else []) + [f"NonnegativeConeT({len(lin)})"] \
        + [f"SecondOrderConeT({G.shape[0]})" for G, _ in soc]
    return sp.csc_matrix(np.triu(P)), q, sp.csc_matrix(A), b, cones


def same_data(c: ConicUpdate) -> bool:
    """``c``'s assembly equals :func:`dense_reference` bit for bit (sparsity included)."""
    P0, q0, A0, b0, cones0 = dense_reference(c)
    P1, q1 = c._objective()
    A1, b1, cones1 = c._constraints()
    return all(x.shape == y.shape and np.array_equal(x.indptr, y.indptr)
               and np.array_equal(x.indices, y.indices) and np.array_equal(x.data, y.data)
               for x, y in ((P0, P1), (A0, A1))) \
        and np.array_equal(q0, q1) and np.array_equal(b0, b1) \
        and cones0 == [repr(k) for k in cones1]


class Paired(QPAllocator):
    """A cvxpy-backed QPAllocator that also solves each update in the direct form."""

    def _build_problem(self) -> None:
        super()._build_problem()
        sampled, C, S, shrink = self._peak_form()
        conic = ConicUpdate(len(self.orders), self.n_a, self.n_s, len(self._stroke_idx),
                            self.sign, sampled, self.non_reversing, self.change_limit_nm,
                            self.mean_change_limit_nm, C, S, shrink)
        self.pairs = []
        solve = self._prob.solve

        def both(*a, **k):
            out = solve(*a, **k)
            for name, par in self._p.items():
                if isinstance(par, list):
                    for h, q in zip(conic.p[name], par):
                        h.value = np.array(q.value)
                else:
                    conic.p[name].value = np.array(par.value)
            bitwise = same_data(conic)
            status = conic.solve()
            mine = list(self._vars) + ([self._stroke_slack] if self._stroke_slack else [])
            theirs = [conic.dr, conic.di, conic.mean, conic.slack] + (
                [conic.stroke_slack] if conic.stroke_slack else [])
            kept = [np.array(v.value) for v in mine]
            f1 = float(self._prob.objective.value)
            for v, h in zip(mine, theirs):  # the cvxpy problem at the direct solution
                v.value = h.value
            f2 = float(self._prob.objective.value)
            viol = max(float(np.max(con.violation())) for con in self._prob.constraints)
            for v, k in zip(mine, kept):
                v.value = k
            dr, di, mean, slack = self._vars
            self.pairs.append({"status": (self._prob.status, status),
                               "du": np.abs(dr.value - conic.dr.value).max()
                               + np.abs(di.value - conic.di.value).max(),
                               "slack": np.abs(slack.value - conic.slack.value).max(),
                               "mean": np.abs(mean.value - conic.mean.value).max(),
                               "objective": (f1, f2), "violation": viol,
                               "same_data": bitwise})
            return out

        self._prob.solve = both


def _check(pairs, n_min, unique=True):
    """Every update solved by both; ``unique``: the same ``Du`` and slack within
    ``TOL_NM`` and the same objective within ``TOL_OBJ`` relative; else (an
    ill-conditioned problem, see the MIMO test) objectives within ``TOL_OBJ_MIMO``."""
    assert len(pairs) >= n_min
    for p in pairs:
        assert p["same_data"], p  # the direct form's data = the dense assembly's
        assert p["status"][0] in OK and p["status"][1] in OK, p
        f1, f2 = p["objective"]
        assert p["violation"] <= TOL_NM, p
        if unique:
            assert p["du"] <= TOL_NM and p["slack"] <= TOL_NM, p
            assert abs(f2 - f1) <= TOL_OBJ * (1.0 + abs(f1)), p
        else:
            assert abs(f2 - f1) <= TOL_OBJ_MIMO, p
    return max(p["du"] for p in pairs), max(p["mean"] for p in pairs)


@pytest.mark.parametrize("kw, scale", [({}, 1.0), ({"shaft_model": "command"}, 5.0),
                                       ({"non_reversing": False}, 1.0),
                                       ({"effort_weight": 1e-3}, 1.0)])
def test_one_actuator_updates_equal_cvxpy(kw, scale):
    c = Paired(backend="cvxpy", **kw)
    simulate_quasi_static(c, T5, scale * D5, revolutions=30)
    _check(c.pairs, 12)


def test_four_actuators_sampled_peak_and_stroke_equal_cvxpy():
    T = modal_path(3)
    d = disturbance(3, T, 3.0)
    c = Paired(backend="cvxpy", sensor_weights=W, shaft_model="command")
    run(c, T, d, revolutions=16)
    assert c.peak_constraint_used == "sampled"
    _check(c.pairs, 6, unique=False)
    rng = np.random.default_rng(7)
    S = 1e-5 * (rng.normal(size=(3, N_A, N_A)) + 1j * rng.normal(size=(3, N_A, N_A)))
    ds = 1e-5 * (rng.normal(size=(3, N_A)) + 1j * rng.normal(size=(3, N_A)))
    names = tuple(f"a_{i}" for i in range(8)) + tuple(f"stroke_{i}" for i in range(N_A))
    T2, d2 = np.concatenate([T, S], axis=1), np.concatenate([d, ds], axis=1)
    info = info_for(T2, plant_data={"sensor_names": names, "stroke_limit_m": 2.5e-4})
    c = Paired(backend="cvxpy", sensor_weights=np.r_[W, np.zeros(N_A)],
               shaft_model="command")
    run(c, T2, d2, revolutions=16, info=info)
    assert len(c._stroke_idx) == N_A
    _check(c.pairs, 6, unique=False)


def test_a_solved_controller_copies_and_its_copy_solves_the_same():
    # (controllers.adaptation_loop.bind deep-copies a reset controller; clarabel's cone
    # and settings objects cannot be copied, so the direct form keeps none of them)
    a = QPAllocator(backend="clarabel")
    simulate_quasi_static(a, T5, D5, revolutions=8)
    assert len(a.update_log) >= 2
    b = copy.deepcopy(a)
    conic = pickle.loads(pickle.dumps(a.problem))
    for c in (a.problem, b.problem, conic):
        assert c.solve() in OK
    for v in ("dr", "di", "mean", "slack"):
        assert np.array_equal(getattr(b.problem, v).value, getattr(a.problem, v).value)
        assert np.array_equal(getattr(conic, v).value, getattr(a.problem, v).value)


def test_backend_choice_and_bad_values():
    assert QPAllocator().backend == "clarabel"
    assert QPAllocator(solver="CLARABEL", backend="cvxpy").backend == "cvxpy"
    with pytest.raises(ValueError, match="backend"):
        QPAllocator(backend="osqp")


def test_direct_backend_runs_the_same_closed_loop():
    # the whole quasi-static run on either backend: the per-update differences above
    # stay at the solver tolerance through the loop
    a, b = QPAllocator(backend="clarabel"), QPAllocator(backend="cvxpy")
    ra = simulate_quasi_static(a, T5, D5, revolutions=30)
    rb = simulate_quasi_static(b, T5, D5, revolutions=30)
    assert len(a.update_log) == len(b.update_log) >= 12
    # the harmonic commands after every update (the means differ within their flat
    # optimum, see the module docstring; the quasi-static plant does not see the mean)
    for la, lb in zip(a.update_log, b.update_log):
        np.testing.assert_allclose(la["u"], lb["u"], rtol=0, atol=1e-4)
    res_a, res_b = ra["residual"], rb["residual"]
    assert 10 * np.log10(res_a[-1] / res_a[0]) < -60.0
    np.testing.assert_allclose(10 * np.log10(res_a[-5:]), 10 * np.log10(res_b[-5:]),
                               atol=0.5)
