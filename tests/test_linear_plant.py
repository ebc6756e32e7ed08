"""plants.LinearPlant: exact sampled-data integration of the linear models (eq 4.4, 4.8, 4.10)."""

import math

import control as ct
import numpy as np
import pytest
from numpy.testing import assert_allclose

from acsr.protocols import Drive, Plant
from plants import LinearPlant, SingleDOF, ZeroDOF

FS = 2000.0
DT = 1.0 / FS


def _run(plant, n, f_hz, amps, orders=(1.0,), phases=None, torque=None):
    w = 2 * np.pi * f_hz
    orders = np.asarray(orders, float)
    amps = np.asarray(amps, float)
    phases = np.zeros_like(orders) if phases is None else np.asarray(phases, float)
    cmds = np.zeros((n, 1)) if torque is None else np.asarray(torque, float).reshape(n, 1)
    state, out = plant.advance_many(plant.reset(None), 0.0, DT, cmds, w * DT * np.arange(n),
                                    np.full(n, w), orders, amps, phases)
    return (np.arange(n) + 1) * DT, out


def _fit(t, y, w):
    """Least-squares complex amplitude c with y ~ Im(c e^{j w t})."""
    a = np.c_[np.sin(w * t), np.cos(w * t)]
    s, c = np.linalg.lstsq(a, y, rcond=None)[0]
    return complex(s, c)  # a sin(wt + p) = a cos p sin + a sin p cos


def test_satisfies_plant_protocol():
    p = LinearPlant(SingleDOF.table_4_1())
    assert isinstance(p, Plant)
    assert p.sensor_names == ("F_net",) and p.input_names == ("T",)
    for name in ("F_net", "theta_m", "omega_m", "x", "torque"):
        assert name in p.output_names
    assert_allclose(p.reset(object()), [0.0, 0.0])


def test_steady_state_passive_force_matches_frequency_response():
    # steady-state F_net at 20 Hz equals |passive_force(j w)| x amplitude (eq 4.13)
    m = SingleDOF.table_4_1()
    p = LinearPlant(m)
    a, f = 0.18e-3, 20.0
    t, out = _run(p, int(4 * FS), f, [a])
    sel = t > 3.0  # rotor mode decays as exp(-c2 t / 2I) = exp(-25 t)
    c = _fit(t[sel], out[sel, p.output_names.index("F_net")], 2 * np.pi * f)
    expected = m.passive_force_response(f) * a
    assert abs(c) == pytest.approx(abs(expected), rel=1e-6)
    assert np.angle(c) == pytest.approx(np.angle(expected), abs=1e-6)


def test_matches_python_control_forced_response_with_torque_step():
    m = SingleDOF.table_6_1()
    p = LinearPlant(m)
    f, a, n = 18.0, 0.2e-3, 400
    torque = np.where(np.arange(n) >= 100, 0.5, 0.0)  # held command (ZOH)
    t, out = _run(p, n, f, [a, 0.1 * a], orders=(1.0, 2.0), phases=(0.0, 0.3), torque=torque)
    # reference: python-control on a fine grid, inputs (x, x_dot, T)
    sub = 200
    tf_ = np.arange(n * sub + 1) * DT / sub
    w = 2 * np.pi * f
    x = a * np.sin(w * tf_) + 0.1 * a * np.sin(2 * w * tf_ + 0.3)
    xd = a * w * np.cos(w * tf_) + 0.2 * a * w * np.cos(2 * w * tf_ + 0.3)
    tq = np.where(tf_ >= 100 * DT, 0.5, 0.0)
    tq[np.isclose(tf_, 100 * DT)] = 0.5
    resp = ct.forced_response(m.state_space(), tf_, np.vstack([x, xd, tq]))
    ref = resp.outputs[0][sub::sub]
    err = np.max(np.abs(out[:, 0] - ref)) / np.max(np.abs(ref))
    assert err < 1e-4  # reference's linear input interpolation limits the agreement
    assert_allclose(out[:, p.output_names.index("torque")], torque)


def test_null_torque_cancels_force():
    # T = torque_to_null_force(j w) X (eq 4.12), sampled at mid-interval: residual tiny
    m = SingleDOF.table_4_1()
    p = LinearPlant(m)
    fs, f, a = 20000.0, 20.0, 0.35e-3
    dt = 1.0 / fs
    n = int(3 * fs)
    w = 2 * np.pi * f
    tn = m.torque_response(f)
    tmid = (np.arange(n) + 0.5) * dt
    cmd = a * np.abs(tn) * np.sin(w * tmid + np.angle(tn))
    _, out = p.advance_many(p.reset(None), 0.0, dt, cmd[:, None], w * dt * np.arange(n),
                            np.full(n, w), np.array([1.0]), np.array([a]), np.array([0.0]))
    t = (np.arange(n) + 1) * dt
    sel = t > 2.0
    residual = abs(_fit(t[sel], out[sel, 0], w))
    passive = abs(m.passive_force_response(f)) * a
    assert residual < 1e-4 * passive  # ZOH at mid-interval: O((w dt)^2)


def test_zero_dof_plant_is_eq_4_4():
    m = ZeroDOF.table_4_1()
    p = LinearPlant(m)
    f, a = 25.0, 0.35e-3
    torque = np.full(50, 0.7)
    t, out = _run(p, 50, f, [a], torque=torque)
    w = 2 * np.pi * f
    x = a * np.sin(w * t)
    f_expected = (m.equivalent_mass * (-w * w * x) + m.damping * a * w * np.cos(w * t)
                  + m.strut_stiffness * x + m.gear_ratio * 0.7)  # eq 4.4
    assert_allclose(out[:, 0], f_expected, rtol=1e-9, atol=1e-9 * np.max(np.abs(f_expected)))
    assert_allclose(out[:, 1], m.gear_ratio * x, rtol=1e-12, atol=1e-15)  # eq 4.1


def test_advance_equals_advance_many_and_is_repeatable():
    # state, outputs of advance_many (vectorised) equal the per-sample advance loop
    p = LinearPlant(SingleDOF.table_4_1())
    w = 2 * np.pi * 20.0
    rng = np.random.default_rng(3)
    cmds = rng.normal(0, 0.5, size=(200, 1))
    s_many, out_many = p.advance_many(p.reset(None), 0.0, DT, cmds, w * DT * np.arange(200),
                                      np.full(200, w), np.array([1.0, 2.0]),
                                      np.array([1e-4, 1e-5]), np.array([0.0, 1.0]))
    s = p.reset(None)
    rows = []
    for i in range(200):
        s, o = p.advance(s, i * DT, DT, cmds[i], Drive(w * DT * i, w, np.array([1.0, 2.0]),
                                                         np.array([1e-4, 1e-5]),
                                                         np.array([0.0, 1.0])))
        rows.append(o)
    rows = np.array(rows)
    # modal (lfilter) recurrence vs per-sample matrix products: round-off only
    scale = np.max(np.abs(rows), axis=0)
    assert np.all(np.abs(rows - out_many) <= 1e-9 * scale)
    assert_allclose(s, s_many, rtol=1e-9, atol=1e-12)
    again = p.advance_many(p.reset(None), 0.0, DT, cmds, w * DT * np.arange(200),
                           np.full(200, w), np.array([1.0, 2.0]), np.array([1e-4, 1e-5]),
                           np.array([0.0, 1.0]))[1]
    assert_allclose(again, out_many, rtol=0, atol=0)  # same input -> same result


def test_controller_info_secondary_path():
    m = SingleDOF.table_4_1()
    info = LinearPlant(m).controller_info_data()
    f = np.array([20.0, 40.0, 60.0])
    g = info["secondary_path"](f)
    assert g.shape == (3, 1, 1)
    assert_allclose(g[:, 0, 0], m.force_per_torque()(2j * np.pi * f), rtol=1e-12)
    assert info["motor_inertia"] == m.inertia
    assert info["gear_ratio"] == pytest.approx(m.gear_ratio)
    zero = LinearPlant(ZeroDOF.table_4_1()).controller_info_data()
    assert math.isinf(zero["hydraulic_stiffness"])


def _drive(**kw):
    base = dict(phase0=0.0, omega=125.0, orders=np.array([1.0]), amplitudes=np.array([1e-4]),
                phases=np.array([0.0]))
    base.update(kw)
    return Drive(**base)


@pytest.mark.parametrize("kwargs,match", [
    (dict(dt=0.0), "dt"),
    (dict(dt=math.nan), "dt"),
    (dict(command=np.array([math.nan])), "command"),
    (dict(command=np.array([1.0, 2.0])), "command"),
    (dict(state=np.array([0.0])), "state"),
    (dict(state=np.array([math.inf, 0.0])), "state"),
    (dict(drive=_drive(amplitudes=np.array([1e-4, 2e-4]))), "same shape"),
    (dict(drive=_drive(amplitudes=np.array([math.nan]))), "amplitudes"),
    (dict(drive=_drive(omega=-1.0)), "omega"),
    (dict(drive=_drive(orders=np.array([0.0]))), "orders"),
    (dict(drive=_drive(force_amplitudes=np.array([100.0]))), "displacement-driven"),
])
def test_bad_input_raises(kwargs, match):
    p = LinearPlant(SingleDOF.table_4_1())
    args = dict(state=np.zeros(2), t0=0.0, dt=DT, command=np.array([0.0]), drive=_drive())
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        p.advance(**args)


def test_bad_model():
    with pytest.raises(ValueError, match="model"):
        LinearPlant("not a model")


def test_non_finite_result_raises_simulation_error_naming_time_and_state():
    from acsr.loop import SimulationError

    p = LinearPlant(SingleDOF.table_4_1())
    with np.errstate(over="ignore", invalid="ignore"):
        with pytest.raises(SimulationError, match=r"t = 0\.0005 s.*theta") as exc:
            p.advance(np.zeros(2), 0.0, DT, np.array([0.0]), _drive(amplitudes=np.array([1e305])))
    assert exc.value.time == pytest.approx(DT)
    assert "theta" in exc.value.signals


def test_runs_in_the_closed_loop_passively():
    # acsr.simulate with no controller (offset torque only): each harmonic of F_net equals
    # |F/X(j n w)| x its displacement amplitude (eq 4.13); the mean is (A/D) x offset torque
    from acsr import Scenario, simulate

    m = SingleDOF.table_6_1()
    sc = Scenario()
    result = simulate(LinearPlant(m), None, sc)
    n = int(np.max(sc.orders))
    amp = result.harmonics("F_net", n).amplitude
    for order, a in zip(sc.orders, sc.amplitudes):
        expected = abs(m.passive_force_response(sc.frequency_hz * order)) * a
        assert amp[int(order) - 1] == pytest.approx(expected, rel=1e-5)
    offset = result.metadata["scenario"]["offset_torque_nm"]
    assert result.mean("F_net") == pytest.approx(m.gear_ratio * offset, rel=1e-5)
    desc = LinearPlant(m).describe()
    assert desc["model"] == "SingleDOF" and desc["params"]["bulk_modulus"] == 700e6


@pytest.mark.parametrize("kwargs,match", [
    (dict(commands=np.zeros((3, 1)), phase0=np.zeros(2)), "same length"),
    (dict(commands=np.array([[math.nan], [0.0], [0.0]])), "finite"),
    (dict(omega=np.array([1.0, -1.0, 1.0])), "omega"),
    (dict(dt=-1e-3), "dt"),
    (dict(amplitudes=np.array([1e-4, 1e-4])), "same shape"),
])
def test_advance_many_bad_input_raises(kwargs, match):
    p = LinearPlant(SingleDOF.table_4_1())
    args = dict(state=np.zeros(2), t0=0.0, dt=DT, commands=np.zeros((3, 1)),
                phase0=np.zeros(3), omega=np.full(3, 125.0), orders=np.array([1.0]),
                amplitudes=np.array([1e-4]), phases=np.array([0.0]))
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        p.advance_many(**args)


def test_advance_many_with_varying_speed_matches_advance():
    # a speed ramp: one transition matrix per distinct omega, same result as stepping
    p = LinearPlant(SingleDOF.table_6_1())
    n = 300
    om = 2 * np.pi * np.linspace(18.0, 22.0, n)
    ph0 = np.concatenate([[0.0], np.cumsum(om[:-1] * DT)])
    orders, amps, phs = np.array([1.0, 2.0]), np.array([1.8e-4, 7e-6]), np.array([0.0, 0.5])
    cmds = 0.3 * np.sin(ph0)[:, None]
    _, many = p.advance_many(p.reset(None), 0.0, DT, cmds, ph0, om, orders, amps, phs)
    s = p.reset(None)
    for i in range(n):
        s, o = p.advance(s, i * DT, DT, cmds[i], Drive(ph0[i], om[i], orders, amps, phs))
        assert np.all(np.abs(o - many[i]) <= 1e-9 * np.max(np.abs(many), axis=0))
