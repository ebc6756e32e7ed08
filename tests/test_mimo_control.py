"""Four actuators x M sensors: weighted objective, per-actuator limits, power bound,
stroke constraint, saturation (QP vs clipped / scaled HHC) and a lost actuator, on the
quasi-static harmonic plant ``z_k = d_k + T_k g u_k`` (no dynamics: the adaptation laws
alone). The T-matrix is a random stable modal system (seeded), not an airframe."""

import math

import numpy as np
import pytest

from acsr.protocols import ControllerInfo
from controllers import (
    HHC,
    ActuatorFailureDetector,
    FxLMS,
    QPAllocator,
    clipped_phasors,
    power_limited_rms_torque,
    uniform_scale,
    zoh_factor,
)

TWO_PI = 2.0 * np.pi

M_ACC, N_A, ORDERS, F0, FS = 8, 4, (1, 2, 3), 18.0, 1000.0
TOL = 1e-6


def modal_path(seed: int, n_sensors: int = M_ACC, n_modes: int = 6) -> np.ndarray:
    """T[k] (n_s, n_a) of a modal system at orders 1..3 of 18 Hz: modes 10-80 Hz, 3 %
    damping, random shapes (seeded) [sensor units per N m]."""
    rng = np.random.default_rng(seed)
    fn = rng.uniform(10.0, 80.0, n_modes)
    phi_s = rng.normal(size=(n_sensors, n_modes))
    phi_a = rng.normal(size=(N_A, n_modes))
    T = np.empty((len(ORDERS), n_sensors, N_A), complex)
    for j, k in enumerate(ORDERS):
        w = 2 * math.pi * k * F0
        wn = 2 * math.pi * fn
        h = -w ** 2 / (wn ** 2 - w ** 2 + 2j * 0.03 * wn * w)  # acceleration per force
        T[j] = 0.05 * (phi_s * h) @ phi_a.T
    return T


def disturbance(seed: int, T: np.ndarray, scale: float) -> np.ndarray:
    """d = -T u0 + n: cancellable by a command of ~``scale`` N m per harmonic, plus a
    part outside the actuators' range (other-path vibration)."""
    rng = np.random.default_rng(seed + 100)
    u0 = scale * (rng.normal(size=(len(ORDERS), N_A)) + 1j * rng.normal(size=(len(ORDERS), N_A)))
    d = -np.einsum("ksa,ka->ks", T, u0)
    n = rng.normal(size=d.shape) + 1j * rng.normal(size=d.shape)
    return d + 0.02 * np.abs(d).mean() * n


def info_for(T: np.ndarray, **kw) -> ControllerInfo:
    base = dict(sample_rate_hz=FS, harmonics=ORDERS, n_actuators=N_A, n_sensors=T.shape[1],
                torque_limit_nm=60.0, rms_torque_limit_nm=30.0, offset_torque_nm=-10.0,
                nominal_frequency_hz=F0,
                secondary_path=lambda f, _T=T: _T, seed=0)
    base.update(kw)
    return ControllerInfo(**base)


def run(controller, T, d, revolutions=40, info=None, gain=None, fail_at_rev=None,
        fail_actuator=1):
    """Quasi-static loop with the command held over each sample (ZOH in the path);
    actuator ``fail_actuator`` delivers no torque from ``fail_at_rev`` on."""
    info = info_for(T) if info is None else info
    controller.reset(info)
    orders = np.asarray(ORDERS, float)
    Ts = T * zoh_factor(orders * F0, FS)[:, None, None]
    n = int(round(revolutions * FS / F0))
    w = TWO_PI * F0
    per_rev = int(round(FS / F0))
    u = np.zeros((len(ORDERS), N_A), complex)
    cmd = np.empty((n, N_A))
    zs = []
    for i in range(n):
        t = i / FS
        phi = w * t
        g = np.ones(N_A) if gain is None else gain
        if fail_at_rev is not None and t * F0 >= fail_at_rev:
            g = g.copy()
            g[fail_actuator] = 0.0
        z = d + np.einsum("ksa,ka->ks", Ts, u * g[None, :])
        y = (z * np.exp(1j * orders * phi)[:, None]).real.sum(axis=0)
        cmd[i] = controller.step(t, phi % TWO_PI, w, y)
        u = _applied(controller, orders, info.torque_limit_nm)
        if i % per_rev == 0:
            zs.append(z)
    return np.asarray(zs), cmd


def _applied(controller, orders, limit):
    """Harmonic content of what the controller commands (clipped if it clips)."""
    if getattr(controller, "saturation", "project") == "clip":
        return clipped_phasors(controller.offset, controller.u, orders, limit)
    return np.array(controller.u, copy=True)


def weighted_cost(z, w):
    return float(np.sum(np.abs(z) ** 2 * w[None, :]))


def ls_floor(T, d, w):
    """Smallest weighted cost any command reaches (unconstrained least squares)."""
    sw = np.sqrt(w)
    out = 0.0
    for k in range(T.shape[0]):
        A, b = sw[:, None] * T[k], sw * d[k]
        x, *_ = np.linalg.lstsq(A, -b, rcond=None)
        out += float(np.linalg.norm(A @ x + b) ** 2)
    return out


W = np.r_[np.ones(4), 0.5 * np.ones(4)]  # accelerometer weights [-]


@pytest.fixture(scope="module")
def plant():
    T = modal_path(3)
    return T, disturbance(3, T, 3.0)


def test_weighted_objective_converges_to_the_least_squares_floor(plant):
    T, d = plant
    floor = ls_floor(T * zoh_factor(np.asarray(ORDERS) * F0, FS)[:, None, None], d, W)
    passive = weighted_cost(d, W)
    for c in (HHC(sensor_weights=W), QPAllocator(sensor_weights=W, shaft_model="command")):
        zs, cmd = run(c, T, d, revolutions=40)
        final = weighted_cost(zs[-1], W)
        # within 5 %: the QP's interior-point tolerance at a cost 1e-4 of the passive one
        assert final <= floor * 1.05, (type(c).__name__, final, floor)
        assert 10 * math.log10(passive / final) > 20.0
        assert np.max(np.abs(cmd)) <= 60.0 + TOL
    # FxLMS: gradient descent, slowed by the eigenvalue spread of T^H W T (singular
    # values 0.04..4.6 here); 20 dB within 40 revolutions, still descending
    fx = FxLMS(sensor_weights=W, leakage=0.0)
    zs, _ = run(fx, T, d, revolutions=40)
    c = [weighted_cost(z, W) for z in zs]
    assert 10 * math.log10(passive / c[-1]) > 20.0 and c[-1] < c[-10]


def test_qp_problem_size_dpp_and_non_reversing_commands(plant):
    T, d = plant
    c = QPAllocator(sensor_weights=W, shaft_model="command", backend="cvxpy")
    zs, cmd = run(c, T, d, revolutions=30)
    assert c._prob.is_dpp()
    n_var = sum(v.size for v in c._prob.variables())
    assert n_var == 2 * len(ORDERS) * N_A + 2 * N_A  # Du re/im, mean, slack
    assert all(log["status"] in ("optimal", "optimal_inaccurate") for log in c.update_log)
    # the command never reverses after the first update (shaft model "command")
    first = int(round(c.update_log[0]["t"] * FS)) + 1
    assert np.all(cmd[first:] < 0.0)
    # the default per-update limits scale with the motor: 60 N m / 12
    assert c.change_limit_nm == pytest.approx(5.0)


def test_power_bound_is_the_root_of_the_power_balance():
    R, kt, om, p = 0.05, 1.2, 40.0, 750.0
    tau = power_limited_rms_torque(p, R, kt, om)
    assert R / kt ** 2 * tau ** 2 + om * tau == pytest.approx(p, rel=1e-12)
    assert power_limited_rms_torque(p, R, kt, 0.0) == pytest.approx(kt * math.sqrt(p / R))


def test_power_limit_lowers_the_rms_limit_and_holds(plant):
    T, d = plant
    pd = {"winding_resistance": 0.5, "torque_constant": 1.0, "power_limit_w": 200.0,
          "motor_speed_rms_bound": 5.0}
    info = info_for(T, plant_data=pd)
    c = QPAllocator(sensor_weights=W, shaft_model="command")
    zs, cmd = run(c, T, 3 * d, revolutions=30, info=info)
    tau_p = power_limited_rms_torque(200.0, 0.5, 1.0, 5.0)
    assert tau_p < 30.0 and c.power_rms_limit_nm == pytest.approx(tau_p)
    last = c.update_log[-1]
    assert np.all(last["rms_nm"] <= tau_p + 1e-5)
    # the power that RMS implies, with the speed bound, is within 200 W
    p = 0.5 * last["rms_nm"] ** 2 + 5.0 * last["rms_nm"]
    assert np.all(p <= 200.0 + 1e-3)


def test_stroke_constraint_holds_at_every_update(plant):
    T, d = plant
    rng = np.random.default_rng(7)
    S = 1e-5 * (rng.normal(size=(3, N_A, N_A)) + 1j * rng.normal(size=(3, N_A, N_A)))
    ds = 1e-5 * (rng.normal(size=(3, N_A)) + 1j * rng.normal(size=(3, N_A)))
    T2 = np.concatenate([T, S], axis=1)
    d2 = np.concatenate([d, ds], axis=1)
    w2 = np.r_[W, np.zeros(N_A)]
    lim = 2.5e-4
    names = tuple(f"a_{i}" for i in range(M_ACC)) + tuple(f"stroke_{i}" for i in range(N_A))
    info = info_for(T2, plant_data={"sensor_names": names, "stroke_limit_m": lim})
    free = QPAllocator(sensor_weights=w2, shaft_model="command", stroke_sensors=None)
    zf, _ = run(free, T2, d2, revolutions=30, info=info)
    peak_free = np.abs(zf[-1][:, M_ACC:]).sum(axis=0)
    assert peak_free.max() > 1.2 * lim  # the unconstrained optimum would overrun
    c = QPAllocator(sensor_weights=w2, shaft_model="command")
    zc, _ = run(c, T2, d2, revolutions=30, info=info)
    assert list(c._stroke_idx) == [8, 9, 10, 11]
    peak = np.abs(zc[-1][:, M_ACC:]).sum(axis=0)
    assert peak.max() <= lim * 1.01
    assert weighted_cost(zc[-1], w2) > weighted_cost(zf[-1], w2)  # it costs something


def test_saturation_qp_beats_clipped_and_scaled_hhc(plant):
    # the comparison of Padthe, Friedmann & Bernstein: one amplitude (peak) limit for all
    # three (clipping enforces nothing else), the same fixed offset, no shaft constraint
    T, d = plant
    big = 8.0 * d  # needs several times the torque that fits
    info = info_for(T, rms_torque_limit_nm=60.0)
    costs = {}
    for name, c in (("qp", QPAllocator(sensor_weights=W, non_reversing=False)),
                    ("hhc_clipped", HHC(sensor_weights=W, saturation="clip", offset="fixed")),
                    ("hhc_scaled", HHC(sensor_weights=W, saturation="scale", offset="fixed"))):
        zs, cmd = run(c, T, big, revolutions=60, info=info)
        assert np.max(np.abs(cmd)) <= 60.0 + TOL
        costs[name] = weighted_cost(zs[-1], W)
    assert costs["qp"] < costs["hhc_clipped"]
    assert costs["qp"] < costs["hhc_scaled"]
    assert costs["qp"] < weighted_cost(big, W)


def test_lost_actuator_detected_and_reallocated(plant):
    T, d = plant
    passive = weighted_cost(d, W)
    for c in (QPAllocator(sensor_weights=W, shaft_model="command"), HHC(sensor_weights=W)):
        zs, cmd = run(c, T, d, revolutions=56, fail_at_rev=30, fail_actuator=2)
        assert list(c.alive) == [True, True, False, True], type(c).__name__
        t_fail = c.failure_time_s[2]
        assert 30 / F0 <= t_fail <= 30 / F0 + 8 / F0
        # three actuators: the least-squares floor over the remaining columns
        Ts = T * zoh_factor(np.asarray(ORDERS) * F0, FS)[:, None, None]
        floor3 = ls_floor(Ts[:, :, [0, 1, 3]], d, W)
        assert weighted_cost(zs[-1], W) <= floor3 * 1.05
        assert 10 * math.log10(passive / weighted_cost(zs[-1], W)) > 10.0
        # the lost actuator is commanded nothing after detection
        k = int(math.ceil(t_fail * FS)) + int(FS / F0 * 4)
        assert np.all(cmd[k:, 2] == 0.0)
        d_ = c.diagnostics()
        assert d_["actuator_alive_a2"] is False and d_["n_actuators_lost"] == 1


def test_no_false_detection_without_a_failure(plant):
    T, d = plant
    for c in (QPAllocator(sensor_weights=W, shaft_model="command"), HHC(sensor_weights=W)):
        run(c, T, d, revolutions=30)
        assert c.alive.all(), type(c).__name__
    # a disturbance change (new flight condition) is not a lost actuator
    c = HHC(sensor_weights=W)
    info = info_for(T)
    c.reset(info)
    det = c._detector
    rng = np.random.default_rng(1)
    u = rng.normal(size=(3, N_A)) + 0j
    for _ in range(8):
        z = rng.normal(size=(3, M_ACC)) + 1j * rng.normal(size=(3, M_ACC))
        assert det.observe(0.0, z, u, T, W) is None


def test_helpers_clip_and_scale():
    orders = np.array([1.0, 2.0, 3.0])
    u = np.array([[3 + 1j, -2j], [1.0, 0.5], [0.2j, 0.1]])
    off = np.array([-1.0, 0.5])
    # no clipping: the phasors come back
    np.testing.assert_allclose(clipped_phasors(off, u, orders, 100.0), u, atol=1e-12)
    c = clipped_phasors(off, u, orders, 2.0)
    assert np.all(np.abs(c[0]) < np.abs(u[0]))
    s = uniform_scale(off, u, np.array([4.0, 4.0]), np.array([10.0, 10.0]))
    peak = np.abs(off) + s * np.abs(u).sum(axis=0)
    assert peak.max() == pytest.approx(4.0, rel=1e-9)
    with pytest.raises(ValueError, match="innovation_ratio"):
        ActuatorFailureDetector(innovation_ratio=0.0)
    with pytest.raises(ValueError, match="saturation"):
        HHC(saturation="wrap")
    with pytest.raises(ValueError, match="stroke_sensors"):
        QPAllocator(stroke_sensors="stroke")


def test_sampled_peak_bound_of_trigonometric_polynomials():
    # the QP's "sampled" peak: a degree-3 trigonometric polynomial exceeds its largest
    # sample on N = 48 equispaced phases by at most sec(3 pi / 48)
    rng = np.random.default_rng(11)
    orders = np.array([1.0, 2.0, 3.0])
    n_ph = 48
    ph = 2 * math.pi * np.arange(n_ph) / n_ph
    fine = np.linspace(0.0, 2 * math.pi, 3001)
    c = rng.normal(size=(500, 3)) + 1j * rng.normal(size=(500, 3))
    m = rng.normal(size=(500, 1))
    at = lambda p: np.abs(m + np.real(c @ np.exp(1j * np.outer(orders, p))))  # noqa: E731
    worst = float(np.max(at(fine).max(axis=1) / at(ph).max(axis=1)))
    assert 1.0 < worst <= 1.0 / math.cos(math.pi * 3 / n_ph)


def test_qp_sampled_peak_uses_the_torque_the_worst_case_form_wastes(plant):
    T, d = plant
    info = info_for(T, rms_torque_limit_nm=60.0)
    out = {}
    for mode in ("worst_case", "sampled"):
        c = QPAllocator(sensor_weights=W, non_reversing=False, peak_constraint=mode)
        zs, cmd = run(c, T, 8.0 * d, revolutions=40, info=info)
        assert np.max(np.abs(cmd)) <= 60.0 + TOL
        out[mode] = (weighted_cost(zs[-1], W), np.max(np.abs(cmd)))
    # the worst-case form bounds |m| + sum_k |u_k|, the harmonics' peaks aligned: the
    # sampled form allows commands whose true peak fits and reaches a lower cost
    assert out["sampled"][0] < out["worst_case"][0]


def test_command_response_model_is_exact_on_the_linear_airframe():
    from acsr.loop import run_open_loop
    from controllers import CommandResponseModel
    from experiments.airframe_control import airframe_scenario
    from plants import GearboxAirframe

    af = GearboxAirframe.aw101_scale("linear")
    sc = airframe_scenario(af, 1.0, 4.0)
    fs = 1000.0
    n = sc.n_samples(fs)
    u = np.random.default_rng(0).normal(0.0, 1.0, (n, 4))
    acc = [f"a_{i + 1}" for i in range(af.n_sensors)]
    r1 = run_open_loop(af, sc, u, fs)
    r0 = run_open_loop(af, sc, np.zeros((n, 4)), fs)
    diff = np.column_stack([r1[a] - r0[a] for a in acc])
    model = CommandResponseModel(af.linear_model(), af.input_names, acc, fs)
    yc = np.empty_like(diff)
    for k in range(n):  # row k: the output at the end of interval k
        model.hold(u[k])
        yc[k] = model.output()
    np.testing.assert_allclose(yc, diff, rtol=0, atol=1e-9 * np.abs(diff).max())


def test_screen_follows_a_sensor_the_control_raises(plant):
    """With several actuators the weighted optimum can raise a sensor far above its
    passive level (an unweighted motor-speed or stroke channel, an accelerometer near a
    node). The measurement screen's plausible excursion follows the sensor's harmonic
    level at each update, so those samples are not rejected as implausible (with the
    passive-start reference alone they were: updates stalled, a lost actuator went
    unseen); a sensor the control lowers keeps the passive reference."""
    T, d = plant
    rng = np.random.default_rng(7)
    extra_T = 5.0 * rng.normal(size=(len(ORDERS), 1, N_A)) * np.abs(T).mean()
    T9 = np.concatenate([T, extra_T], axis=1)
    d9 = np.concatenate([d, 0.01 * np.abs(d).mean() * np.ones((len(ORDERS), 1))], axis=1)
    w9 = np.r_[W, 0.0]  # constraint-only channel
    passive_level = np.abs(d9[:, -1]).sum()
    for c in (HHC(sensor_weights=w9), QPAllocator(sensor_weights=w9, shaft_model="command")):
        zs, _ = run(c, T9, d9, revolutions=30, info=info_for(T9))
        assert np.abs(zs[-1][:, -1]).sum() > 20 * passive_level  # the control raised it
        assert c.bad_samples == 0, (type(c).__name__, c.bad_samples)
        floor = ls_floor(T9 * zoh_factor(np.asarray(ORDERS) * F0, FS)[:, None, None], d9, w9)
        assert weighted_cost(zs[-1], w9) <= floor * 1.05
        # the weighted sensors the control lowered keep their passive-start reference
        assert np.all(c._y_ref[:M_ACC] == c._y_ref_floor[:M_ACC])
