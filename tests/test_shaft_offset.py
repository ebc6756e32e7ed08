"""The shaft-torque offset rule of FxLMS/HHC (``offset="shaft"``, the default): the smallest
mean torque that keeps the predicted pump-shaft torque from reversing, within the limits."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from acsr.protocols import ControllerInfo
from controllers import HHC, FxLMS, SecondaryPath, Supervisor

T5 = np.array([3000 - 300j, 1800 - 17000j, -1800 - 300j, -800 - 70j, -450 - 30j])


def _bound(c_tau, P, mode="shaft", least_unloaded="after_fallback"):
    """An FxLMS bound to the proof-of-concept limits (6 N m peak, 2.1 N m RMS, -1 N m
    offset) with the shaft prediction ``tau_k = c_k + P_k u_k`` [N m] set directly
    (``least_unloaded``: :attr:`Supervisor.least_unloaded`; before any fallback the
    default is the command rule)."""
    ctl = FxLMS(offset=mode, secondary_path=SecondaryPath(T5))
    ctl.supervisor = Supervisor(least_unloaded=least_unloaded)
    ctl.reset(ControllerInfo(sample_rate_hz=2000.0,
                             plant_data={"shaft_torque_model": lambda f: (0 * f, 1 + 0 * f)}))
    if mode == "shaft":
        ctl._shaft_c = np.asarray(c_tau, complex).reshape(-1, 1)
        ctl._shaft_P = np.asarray(P, complex).reshape(-1, 1)
    return ctl


def _cplx(mags, phases):
    return np.array(mags) * np.exp(1j * np.array(phases))


def _shaft_cases(test):
    """Hypothesis over the shaft rule's cases: random weights ``u0`` (magnitudes,
    phases) and shaft predictions ``c + P u`` (c's magnitudes and phases, P's magnitude
    and phase)."""
    return settings(max_examples=60, deadline=None)(given(
        st.lists(st.floats(0.0, 5.0), min_size=5, max_size=5),
        st.lists(st.floats(-3.2, 3.2), min_size=5, max_size=5),
        st.lists(st.floats(0.0, 3.0), min_size=5, max_size=5),
        st.lists(st.floats(-3.2, 3.2), min_size=5, max_size=5),
        st.floats(0.2, 1.5), st.floats(-3.2, 3.2))(test))


def _limited_case(mags, phases, cm, cp, pm, pp, **kw):
    """One property-test case through ``_limit``: ``(c, P, u0, ctl, u, m)`` with the
    weights and mean it left, after checking the peak (6 N m) and RMS (2.1 N m) limits
    hold whatever the case."""
    c, P = _cplx(cm, cp), np.full(5, pm * np.exp(1j * pp))
    ctl = _bound(c, P, **kw)
    u0 = _cplx(mags, phases)
    ctl.u = u0[:, None].copy()
    ctl._limit()
    u, m = ctl.u[:, 0], ctl.offset[0]
    mag = np.abs(u)
    assert abs(m) + mag.sum() <= 6.0 + 1e-9
    assert np.sqrt(m ** 2 + 0.5 * np.sum(mag ** 2)) <= 2.1 + 1e-9
    return c, P, u0, ctl, u, m


def test_command_cancelling_the_inertial_torque_keeps_its_harmonics():
    # the rotor's inertial torque (2 N m at order 1) cancelled by a 2 N m command: the
    # shaft carries no harmonic, so a mean of the margin (0.3 N m) keeps it loaded; the
    # command rule would need |mean| >= 2.3 N m, RMS sqrt(2.3^2 + 2) = 2.7 > 2.1 N m, and
    # would have to shrink the harmonic
    c = np.array([2.0, 0, 0, 0, 0], complex)
    P = np.ones(5, complex)
    ctl = _bound(c, P)
    ctl.u = np.array([-2.0, 0, 0, 0, 0], complex)[:, None]
    ctl._limit()
    assert ctl._shaft_ok
    np.testing.assert_allclose(ctl.u[:, 0], [-2.0, 0, 0, 0, 0])  # not scaled
    assert ctl.offset[0] == pytest.approx(-0.3, abs=1e-12)  # sign of the -1 N m drive
    man = _bound(c, P, mode="managed")
    man.u = np.array([-2.0, 0, 0, 0, 0], complex)[:, None]
    man._limit()
    # the command rule: (0.3 + 2 s)^2 + 2 s^2 = 2.1^2 -> s = 0.754, |u| = 1.51, mean 1.81
    assert abs(man.u[0, 0]) == pytest.approx(1.508, abs=2e-3)
    assert man.offset[0] == pytest.approx(-1.808, abs=2e-3)


def test_no_scale_loads_the_shaft_within_the_limits_falls_back_to_the_command_rule():
    # 5 N m of inertial torque with no command: a loading mean (5.3 N m) is beyond the
    # 2.1 N m RMS limit for every scale of the harmonics -> the command rule
    ctl = _bound([5.0, 0, 0, 0, 0], np.ones(5))
    ctl.u = np.array([0.5, 0, 0, 0, 0], complex)[:, None]
    ctl._limit()
    assert not ctl._shaft_ok
    assert abs(ctl.offset[0]) == pytest.approx(1.0)  # max(|-1|, 0.3 + 0.5)
    np.testing.assert_allclose(ctl.u[:, 0], [0.5, 0, 0, 0, 0])


def _violation(c, P, u, margin=0.3, peak=6.0, rms=2.1):
    """Predicted shaft unloading [N m]: what the shaft needs minus the largest mean the
    limits leave beside the harmonics ``u`` (what the least-unloaded rule minimises),
    and that mean."""
    need = margin + np.abs(c + P * u).sum()
    mag = np.abs(u)
    room = max(min(peak - mag.sum(), np.sqrt(max(rms ** 2 - 0.5 * np.sum(mag ** 2), 0.0))),
               0.0)
    return need - room, room


def test_least_unloaded_removes_harmonics_that_add_to_the_shaft_torque():
    # 5 N m of inertial torque with a 0.5 N m command in phase with it: every scale of
    # the command adds to the shaft torque, so the least unloaded shaft is with none and
    # the mean at the whole RMS limit
    ctl = _bound([5.0, 0, 0, 0, 0], np.ones(5), least_unloaded="always")
    ctl.u = np.array([0.5, 0, 0, 0, 0], complex)[:, None]
    ctl._limit()
    assert not ctl._shaft_ok and ctl.limit_active
    np.testing.assert_allclose(ctl.u[:, 0], 0.0, atol=1e-8)
    assert ctl.offset[0] == pytest.approx(-2.1, abs=1e-8)


def test_least_unloaded_keeps_harmonics_that_cancel_the_shaft_torque():
    # the same inertial torque with a 2 N m command against it: each N m of command
    # removes one of shaft torque, more than it costs in room, so the harmonics are kept
    # and the mean is the RMS room beside them, sqrt(2.1^2 - 2^2 / 2) = 1.5524 N m; the
    # command rule demands 0.3 + sum_k |u_k| and scales the command by 0.754
    # ((0.3 + 2 s)^2 + 2 s^2 = 2.1^2)
    c = np.array([5.0, 0, 0, 0, 0], complex)
    for mode, mag, mean in (("always", 2.0, np.sqrt(2.1 ** 2 - 2.0)),
                            ("never", 1.5088, 0.3 + 1.5088)):
        ctl = _bound(c, np.ones(5), least_unloaded=mode)
        ctl.u = np.array([-2.0, 0, 0, 0, 0], complex)[:, None]
        ctl._limit()
        assert not ctl._shaft_ok
        assert abs(ctl.u[0, 0]) == pytest.approx(mag, abs=1e-3), mode
        assert ctl.offset[0] == pytest.approx(-mean, abs=1e-3), mode


def test_least_unloaded_scale_between():
    # 3 N m against 5 N m: full scale leaves no RMS room (sqrt(2.1^2 - 4.5) < 0); the
    # unloading 5.3 - 3 s - sqrt(2.1^2 - 4.5 s^2) is least at s = sqrt(39.69 / 60.75) =
    # 0.8083, with the mean sqrt(2.1^2 - 4.5 s^2) = 1.2124 N m
    ctl = _bound([5.0, 0, 0, 0, 0], np.ones(5), least_unloaded="always")
    ctl.u = np.array([-3.0, 0, 0, 0, 0], complex)[:, None]
    ctl._limit()
    s = np.sqrt(39.69 / 60.75)
    assert not ctl._shaft_ok and ctl.limit_active
    assert ctl.u[0, 0].real == pytest.approx(-3.0 * s, abs=1e-6)
    assert ctl.offset[0] == pytest.approx(-np.sqrt(2.1 ** 2 - 4.5 * s * s), abs=1e-6)


def test_least_unloaded_from_the_first_reengagement():
    # Supervisor.least_unloaded="after_fallback" (default): the command rule until the
    # supervisor re-engages after a fallback, the least-unloaded rule from then on
    ctl = _bound([5.0, 0, 0, 0, 0], np.ones(5))
    assert not ctl._least_unloaded
    ctl._enter_fallback("test")
    assert not ctl._least_unloaded
    ctl._reengage(0.0)
    assert ctl._least_unloaded
    assert not _bound([5.0, 0, 0, 0, 0], np.ones(5), least_unloaded="never")._least_unloaded
    with pytest.raises(ValueError, match="least_unloaded"):
        Supervisor(least_unloaded="sometimes")
    # "auto" (the default): from the start for the per-sample FxLMS, after a fallback for
    # the block-rate HHC (Supervisor docstring)
    info = ControllerInfo(sample_rate_hz=2000.0)
    for cls, mode in ((FxLMS, "always"), (HHC, "after_fallback")):
        c = cls(secondary_path=SecondaryPath(T5))
        c.reset(info)
        assert c.supervisor.least_unloaded == "auto"
        assert c.least_unloaded_mode == mode and c._least_unloaded == (mode == "always")


@_shaft_cases
def test_shaft_rule_within_limits_and_shaft_loaded(mags, phases, cm, cp, pm, pp):
    # whatever the weights and the prediction: the peak and RMS limits hold; where the
    # rule applies, the harmonics are only scaled (uniformly, by s <= 1) and the mean is
    # exactly the smallest that keeps the predicted shaft torque from reversing
    c, P, u0, ctl, u, m = _limited_case(mags, phases, cm, cp, pm, pp)
    mag = np.abs(u)
    if ctl._shaft_ok:
        s = np.linalg.norm(u) / max(np.linalg.norm(u0), 1e-300)
        assert s <= 1.0 + 1e-12
        np.testing.assert_allclose(u, s * u0, atol=1e-12)
        tau = np.abs(c + P * u).sum()
        assert m < 0 and -m == pytest.approx(ctl.offset_margin_nm + tau, abs=1e-9)
    else:  # the command rule: the command does not reverse
        assert abs(m) >= mag.sum() + ctl.offset_margin_nm - 1e-9


@_shaft_cases
def test_least_unloaded_within_limits(mags, phases, cm, cp, pm, pp):
    # least_unloaded="always": the limits hold; where no scale loads the shaft the
    # harmonics are scaled by the s that leaves it least unloaded among those whose room
    # is at least the scenario's 1 N m (checked against a 201-point grid), the mean
    # that room
    c, P, u0, ctl, u, m = _limited_case(mags, phases, cm, cp, pm, pp,
                                        least_unloaded="always")
    s = np.linalg.norm(u) / max(np.linalg.norm(u0), 1e-300)
    assert s <= 1.0 + 1e-12
    np.testing.assert_allclose(u, s * u0, atol=1e-9)
    if ctl._shaft_ok:
        return
    assert m < 0 and -m >= 1.0 - 1e-12
    v, room = _violation(c, P, u, ctl.offset_margin_nm)
    if -m > 1.0 + 1e-9:  # not at the 1 N m floor: the mean is the room, v the least
        assert -m == pytest.approx(room, abs=1e-9)
        # over the scales whose room is at least the 1 N m offset (the search interval)
        S0, Q0 = np.abs(u0).sum(), np.sum(np.abs(u0) ** 2)
        top = min(1.0, 5.0 / S0 if S0 else 1.0,
                  np.sqrt(2 * (2.1 ** 2 - 1.0) / Q0) if Q0 else 1.0)
        grid = [_violation(c, P, g * u0, ctl.offset_margin_nm)[0]
                for g in np.linspace(0.0, top, 201)]
        assert v <= min(grid) + 1e-6


@pytest.mark.slow
@pytest.mark.parametrize("cls", [FxLMS, HHC])
def test_eha_25hz_exact_path_converges_with_the_shaft_loaded(cls):
    # proof-of-concept EHA at 25 Hz, exact path: the command rule's mean (2.02 N m) uses
    # most of the 2.1 N m RMS budget and the harmonics stall near 19 dB; the shaft rule
    # needs ~1.6 N m (the rotor's inertia carries part of the command), so the loop
    # converges (measured 50 dB FxLMS, > 100 dB HHC) with the simulated pump-shaft torque
    # non-reversing (measured max -0.23 N m against the -1 N m drive)
    from acsr import Scenario, simulate
    from acsr import metrics as M
    from acsr.loop import run_open_loop
    from plants import default_plant

    plant = default_plant(25.0)
    sc = Scenario(frequency_hz=25.0, duration_s=3.0, seed=0)
    passive = M.fundamental_per_revolution(run_open_loop(plant, sc))
    out = {}
    for mode in ("shaft", "managed"):
        ctl = cls(offset=mode)
        res = simulate(plant, ctl, sc)
        f = M.fundamental_per_revolution(res)
        n = int(round(10 * res.sample_rate_hz / 25.0))  # last 10 revolutions
        tq, st_ = res.signals["torque"][-n:], res.signals["shaft_torque"][-n:]
        out[mode] = {"db": 20 * np.log10(np.mean(passive[-10:]) / np.mean(f[-10:])),
                     "mean": float(np.mean(tq)), "shaft_max": float(np.max(st_)),
                     "rms": float(np.sqrt(np.mean(tq ** 2))),
                     "peak": float(np.max(np.abs(res.signals["torque"])))}
        assert not ctl.fallback
        assert out[mode]["peak"] <= 6.0 + 1e-9 and out[mode]["rms"] <= 2.1 + 0.01
    s, m = out["shaft"], out["managed"]
    assert s["db"] >= 30.0 and m["db"] < 25.0, out
    assert -s["mean"] < -m["mean"] - 0.25, out  # a smaller mean torque
    assert s["shaft_max"] < 0.0, out  # the pump shaft stays loaded (negative drive)
