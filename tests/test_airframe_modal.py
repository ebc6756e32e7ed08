"""The nonlinear airframe's structure in its undamped modes (plants.GearboxAirframe
``_structure_modes``, plants._airframe_kernel ``_rhs``): the modal matrices are the
physical ones in other coordinates, and the state maps to and from them."""

from __future__ import annotations

import numpy as np
from numpy.testing import assert_allclose

from plants import GearboxAirframe, hub_load_scenario


def _physical(plant):
    """M, K, C of the structure the kernel integrates (restraint and non-EHA struts)."""
    kn = plant._kern
    phi, pinv = kn["phi"], kn["phi_inv"]
    # q = phi eta, eta = pinv q: pinv = phi^T M, so M = pinv^T pinv (phi^T M phi = I)
    M = pinv.T @ pinv
    K = pinv.T @ np.diag(kn["om2"]) @ pinv
    cm = np.diag(kn["cdg"]) + kn["cu"].T @ np.diag(kn["cw"]) @ kn["cu"]
    C = pinv.T @ cm @ pinv
    return phi, pinv, M, K, C


def test_modal_structure_reproduces_the_physical_matrices():
    """Phi^T M Phi = I, and M, K, C rebuilt from the modal stiffness and the diagonal
    plus rank-4 damping equal the assembled matrices to 1e-12 of their largest entry."""
    nl = GearboxAirframe.aw101_scale("nonlinear")
    phi, pinv, M, K, C = _physical(nl)
    assert_allclose(pinv @ phi, np.eye(phi.shape[0]), rtol=0, atol=1e-12)
    # the linear model's structure rows are -M^-1 K and -M^-1 C of the same matrices
    # plus the linearised EHA struts; rebuild the kernel's part (the restraint only:
    # all four struts are EHAs) from the stored full matrices
    Minv = np.linalg.inv(M)
    lin = GearboxAirframe.aw101_scale("rigid")  # same structure, rigid struts
    nq = nl._nq
    A = lin._A
    K_rigid = -np.linalg.inv(lin._Minv) @ A[nq:2 * nq, :nq]
    C_rigid = -np.linalg.inv(lin._Minv) @ A[nq:2 * nq, nq:2 * nq]
    k_ref = K_rigid - sum(el["k"] * np.outer(b, b) for el, b in zip(lin._els, lin._b))
    c_ref = C_rigid - sum(el["c"] * np.outer(b, b) for el, b in zip(lin._els, lin._b))
    assert_allclose(K, k_ref, rtol=0, atol=1e-12 * np.max(np.abs(k_ref)))
    assert_allclose(C, c_ref, rtol=0, atol=1e-12 * np.max(np.abs(c_ref)))
    assert_allclose(Minv, lin._Minv, rtol=0, atol=1e-12 * np.max(np.abs(lin._Minv)))
    nr = int(np.count_nonzero(nl._kern["cw"]))
    assert nr == 4 and nl._kern["cw"].shape[0] % 4 == 0


def test_nonlinear_state_is_modal_and_maps_back():
    """reset() puts the structure's steady state in modal coordinates: Phi eta gives the
    linear model's q and v back (1e-12)."""
    nl = GearboxAirframe.aw101_scale("nonlinear")
    hub = nl.hub_loads_aw101((1, 2, 3))
    sc = hub_load_scenario(hub, (1, 2, 3), duration_s=0.01)
    y = nl.reset(sc)
    nq = nl._nq
    w0 = float(sc.omega(0.0))
    P, _ = nl._particular(w0, nl._orders, nl._hub)
    x_lin = (np.exp(1j * nl._orders * float(sc.phase(0.0))) @ P).imag
    phi = nl.structure_modes
    for part in (slice(0, nq), slice(nq, 2 * nq)):
        ref = x_lin[part]
        got = phi @ y[part]
        assert_allclose(got, ref, rtol=0, atol=1e-12 * np.max(np.abs(ref)))
    assert nl.state_names[0] == "eta_0" and nl.state_names[nq] == "eta_dot_0"


def test_airframe_work_counts_replays_the_kernel():
    """plants.instrumentation.airframe_work_counts runs the production step sequence: its
    outputs equal run_open_loop's bit for bit, and its counts are consistent (one start
    evaluation per sample plus six per trial, error-tested or abandoned at a kink; every
    cut is a classified kink crossing)."""
    from acsr.loop import run_open_loop
    from plants.instrumentation import airframe_work_counts

    nl = GearboxAirframe.aw101_scale("nonlinear")
    hub = nl.hub_loads_aw101((1, 2, 3))
    sc = hub_load_scenario(hub, (1, 2, 3), duration_s=0.03, offset_torque_nm=-1.0)
    n = 60
    cmds = -1.0 + 0.5 * np.sin(np.arange(n)[:, None] * 0.06 + np.arange(4)[None, :])
    ref = run_open_loop(nl, sc, commands=cmds, sample_rate_hz=2000.0)
    d = airframe_work_counts(nl, sc, cmds, 2000.0)
    for j, name in enumerate(nl.output_names):
        assert np.array_equal(d["outputs"][:, j], ref.signals[name]), name
    per = d["per_sample"]
    assert np.all(per[:, 0] >= 1)
    assert np.array_equal(per[:, 1], 1 + 6 * (per[:, 0] + per[:, 2]))
    assert d["kinks_by_edge"].sum() * n >= per[:, 2].sum() - 1e-9
    assert abs(sum(f for _, f in d["error_limited_by"]) - 1.0) < 1e-12
