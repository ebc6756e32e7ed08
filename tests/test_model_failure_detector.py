"""The time-domain lost-actuator test (controllers._mimo.ModelFailureDetector) on a small
linear plant that matches its model: the block entry and the per-sample calls give the
same state bit for bit, the kept Phi^k tables equal a fresh computation, and a lost
actuator is found and isolated."""

from __future__ import annotations

import math

import control
import numpy as np
import pytest

from controllers import CommandResponseModel, ModelFailureDetector

FS = 1000.0
SAMPLES_PER_REV = 50  # 20 Hz rotor at 1 kHz
ORDERS = np.array([1.0, 2.0, 3.0])


def _system(seed: int = 3) -> control.StateSpace:
    """A stable, lightly damped 3-mode structure, 2 torque inputs, 3 sensors (seeded)."""
    rng = np.random.default_rng(seed)
    wn = 2 * math.pi * np.array([14.0, 37.0, 61.0])
    zeta = np.array([0.03, 0.05, 0.04])
    A = np.zeros((6, 6))
    for i, (w, z) in enumerate(zip(wn, zeta)):
        A[2 * i, 2 * i + 1] = 1.0
        A[2 * i + 1, 2 * i] = -w * w
        A[2 * i + 1, 2 * i + 1] = -2 * z * w
    B = np.zeros((6, 2))
    B[1::2] = rng.normal(size=(3, 2)) * 50.0
    C = rng.normal(size=(3, 6))
    D = np.zeros((3, 2))
    return control.ss(A, B, C, D, inputs=["T_1", "T_2"], outputs=["a_1", "a_2", "a_3"])


def _model() -> CommandResponseModel:
    return CommandResponseModel(_system(), ["T_1", "T_2"], ["a_1", "a_2", "a_3"], FS)


def _run(per_sample: bool, n_rev: int = 14, lose: tuple[int, int] | None = (1, 450),
         chunks: tuple[int, ...] = (7, 50, 13, 1, 29)):
    """The plant (the model itself, with actuator ``lose[0]`` giving no torque from
    sample ``lose[1]`` on) under commands with a mean and orders 1-2, a periodic
    disturbance; the detector fed per sample or in blocks of ``chunks`` sizes; the test
    and a revolution at every revolution start. Returns the detector and the tests'
    answers."""
    rng = np.random.default_rng(11)
    plant, model = _model(), _model()
    det = ModelFailureDetector(model, np.ones(3), ORDERS)
    n = n_rev * SAMPLES_PER_REV
    k = np.arange(n)
    phase = 2 * math.pi * k / SAMPLES_PER_REV
    amp = rng.normal(size=(2, 2))
    cmds = np.column_stack([-0.5 + amp[a, 0] * np.cos(phase) + amp[a, 1] * np.sin(2 * phase)
                            for a in range(2)])
    dist = np.column_stack([np.cos(phase + s) + 0.3 * np.sin(3 * phase) for s in range(3)])
    meas = np.empty((n, 3))
    for i in range(n):
        meas[i] = plant.output() + dist[i]
        u = cmds[i].copy()
        if lose is not None and i >= lose[1]:
            u[lose[0]] = 0.0
        plant.hold(u)
    answers = []
    i = 0
    ci = 0
    while i < n:
        if i % SAMPLES_PER_REV == 0 and i > 0:
            answers.append(det.test())
            det.revolution(i / FS)
        nxt = min(n, (i // SAMPLES_PER_REV + 1) * SAMPLES_PER_REV,
                  i + (1 if per_sample else chunks[ci % len(chunks)]))
        ci += 1
        obs, snaps = model.residuals(meas[i:nxt], cmds[i:nxt])
        assert len(snaps) == nxt - i + 1
        if per_sample:
            for j in range(nxt - i):
                det.sample(phase[i + j] % (2 * math.pi), obs[j])
                det.hold(cmds[i + j])
        else:
            det.samples(phase[i:nxt] % (2 * math.pi), obs, cmds[i:nxt])
        i = nxt
    return det, answers


def test_block_entry_equals_the_per_sample_calls_and_finds_the_loss():
    a, ans_a = _run(per_sample=True)
    b, ans_b = _run(per_sample=False)
    assert ans_a == ans_b
    # the loss at sample 450 (revolution 9) found and isolated: actuator 1
    found = [x for x in ans_a if x is not None]
    assert found == [1]
    assert not a.alive[1] and a.alive[0]
    assert a.failure_time_s[1] == pytest.approx(9 * SAMPLES_PER_REV / FS, abs=1e-12)
    assert a.last == b.last
    assert np.array_equal(a._X, b._X)
    assert np.array_equal(a.model.x, b.model.x)
    assert np.array_equal(a._eb[:a._ne], b._eb[:b._ne])


def test_no_loss_no_detection():
    det, answers = _run(per_sample=False, lose=None)
    assert all(x is None for x in answers)
    assert det.alive.all()
    # the residual is the periodic disturbance alone: nothing left to explain
    assert det.last["significance"] < 1e-6


def _flushed(a: np.ndarray) -> np.ndarray:
    a = a.copy()
    a[np.abs(a) < 1e-150] = 0.0
    return a


def test_kept_tables_equal_the_recursion_and_are_read_only():
    """The second detector of the same model takes the first's tables (the memo); both
    equal the recursion Phi^k = Phi Phi^(k-1) (entries below 1e-150 flushed) computed
    here."""
    d1 = ModelFailureDetector(_model(), np.ones(3), ORDERS)
    d1._tables(60)
    d2 = ModelFailureDetector(_model(), np.ones(3), ORDERS)
    d2._tables(60)
    phi, gam, csw = d1.model.Phi, d1.model.Gamma, d1._Csw
    pows = [np.eye(phi.shape[0])]
    cpows = [csw]
    while len(pows) < 77:  # grown to the request + 16
        pows.append(_flushed(phi @ pows[-1]))
        cpows.append(_flushed(csw @ pows[-1]))
    cp = np.asarray(cpows)
    pgt = _flushed(np.asarray([p @ gam for p in pows[:-1]]).transpose(2, 1, 0))
    cg = _flushed(np.asarray([c @ gam for c in cpows[:-1]]))
    for d in (d1, d2):
        assert len(d._pow) == 77
        assert np.array_equal(d._cp, cp)
        assert np.array_equal(d._pgt, pgt)
        assert np.array_equal(d._cg, cg)
        assert all(np.array_equal(p, q) for p, q in zip(d._pow, pows))
    assert d2._cp is d1._cp  # shared, hence read-only
    with pytest.raises(ValueError):
        d2._cp[0, 0, 0] = 1.0


def test_block_residual_snapshots_are_the_per_sample_states():
    rng = np.random.default_rng(5)
    m1, m2 = _model(), _model()
    meas = rng.normal(size=(40, 3))
    cmds = rng.normal(size=(40, 2))
    obs, snaps = m2.residuals(meas, cmds)
    for k in range(40):
        assert np.array_equal(snaps[k][0], m1.x) and np.array_equal(snaps[k][1], m1.u_prev)
        assert np.array_equal(obs[k], meas[k] - m1.output())
        m1.hold(cmds[k])
    assert np.array_equal(snaps[40][0], m1.x) and np.array_equal(snaps[-1][0], m1.x)
    with pytest.raises(IndexError):
        snaps[41]
