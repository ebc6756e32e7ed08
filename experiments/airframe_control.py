"""AW101-scale airframe, four Resonant EHAs: FxLMS, HHC and QP on the weighted accelerations.

Issue 13: orders 1-3 at 18 Hz, -10 % / -20 % rotor speed, other path on; strut-force
nulling against acceleration minimisation; QP against clipped / scaled HHC in saturation.
"""

from __future__ import annotations

import math
import time
from typing import Any, Sequence

import numpy as np

from acsr import simulate
from acsr.params import EHAParams
from acsr.results import phase_fourier
from acsr.scenarios import ConstantSpeed, Fault
from controllers import HHC, FxLMS, QPAllocator
from experiments._common import ExperimentConfig, make_main, pyplot, save_figure

__all__ = ["SensedAirframe", "airframe_scenario", "measure", "run", "main",
           "PLANT_MODEL", "make_airframe", "constrained_optimum", "rms_torque_for_floor",
           "t_matrix_used", "t_identification_comparison", "IDENTIFIED"]

#: Actuator model of the full runs (``--quick``: "linear", the single-DOF EHAs, seconds).
PLANT_MODEL = "nonlinear"
G = 9.80665  # [m/s^2]
ORDERS = (1, 2, 3)


class SensedAirframe:
    """A :class:`plants.GearboxAirframe` whose measurement adds the strut forces, EHA
    strokes and motor speeds to the accelerometers (the EHA's LVDT and the BLDC's
    commutation sensor measure the last two on a real strut).

    The controllers' objective keeps the plant's accelerometer weights; the added channels
    get weight 0 (``sensor_weights``), so they enter only the constraints (stroke, power)
    or a strut-force-nulling objective (``weights="strut_force"``). Their rows of the
    T-matrix come from the plant's ``frequency_response`` (the same linear model as the
    accelerometers'). Everything else is the plant's own.

    Parameters
    ----------
    plant : GearboxAirframe
        The airframe.
    weights : {"acceleration", "strut_force"}
        Objective: the accelerometers (ACSR) or the four strut forces (the isolator's
        strut-force nulling, what a single-strut controller does).
    model : GearboxAirframe or None
        The airframe whose linear model the controllers get (T-matrix, ``linear_model``);
        None: ``plant`` itself. For nonlinear EHAs: the same airframe with
        ``"linearised"`` EHAs (the nonlinear device's linearisation with describing-
        function friction).
    """

    _EXTRA = ("F_strut", "stroke", "omega_m")

    def __init__(self, plant: Any, weights: str = "acceleration", model: Any = None) -> None:
        if weights not in ("acceleration", "strut_force"):
            raise ValueError(f"SensedAirframe.weights = {weights!r}: 'acceleration' or "
                             "'strut_force'")
        self.plant = plant
        self.model = plant if model is None else model
        self.weights = weights
        base = tuple(plant.sensor_names)
        extra = tuple(n for n in plant.output_names
                      if any(n.startswith(p + "_") for p in self._EXTRA))
        self.sensor_names = base + extra
        self.input_names = tuple(plant.input_names)
        self.output_names = tuple(plant.output_names)
        self.output_units = dict(getattr(plant, "output_units", {}))
        self.state_names = tuple(getattr(plant, "state_names", ()))
        self.n_accelerometers = len(base)

    def __getattr__(self, name: str) -> Any:
        return getattr(self.__dict__["plant"], name)

    def reset(self, scenario: Any = None) -> np.ndarray:
        return self.plant.reset(scenario)

    def advance(self, state, t0, dt, command, drive):
        return self.plant.advance(state, t0, dt, command, drive)

    def outputs(self, state: np.ndarray) -> np.ndarray:
        return self.plant.outputs(state)

    def controller_info_data(self) -> dict[str, Any]:
        """The plant's data with the T-matrix and weights over the extended sensors."""
        d = dict(self.plant.controller_info_data())
        lin = list(self.output_names[:len(self.output_names) - 4])  # no power rows
        idx = np.array([lin.index(n) for n in self.sensor_names])
        fr = self.model.frequency_response

        def secondary_path(f: np.ndarray) -> np.ndarray:
            return fr(f)[:, idx, 7:]

        w = np.zeros(len(self.sensor_names))
        if self.weights == "acceleration":
            w[:self.n_accelerometers] = np.asarray(d.get("sensor_weights",
                                                         np.ones(self.n_accelerometers)))
        else:
            w[[self.sensor_names.index(f"F_strut_{i + 1}") for i in range(4)]] = 1.0
        d["secondary_path"] = secondary_path
        d["sensor_weights"] = tuple(float(v) for v in w)
        d["sensor_names"] = self.sensor_names
        d["linear_model"] = self.model.linear_model

        def lost_actuator_model(lost: Sequence[int]) -> dict[str, Any]:
            # the model airframe with the lost struts unpowered (an EHA with free play
            # runs free: plants.GearboxAirframe.with_lost_actuators)
            m = self.model.with_lost_actuators(lost)
            if m is self.model:  # no free play to open: the model holds as it is
                return {}
            return {"secondary_path": lambda f: m.frequency_response(f)[:, idx, 7:],
                    "linear_model": m.linear_model}

        d["lost_actuator_model"] = lost_actuator_model
        return d


def make_airframe(plant_model: str, weights: str = "acceleration", eha: Any = None
                  ) -> tuple[Any, Any]:
    """``(af, plant)``: ``aw101_scale(plant_model, eha=eha)`` with the other path on, and
    the :class:`SensedAirframe` the controllers see (for nonlinear EHAs their model is the
    ``"linearised"`` airframe). ``eha``: an :class:`acsr.params.EHAParams` for the struts
    (an experiment's ``--params``), None for Appendix C Heavy."""
    from plants import GearboxAirframe

    af = GearboxAirframe.aw101_scale(plant_model, other_path=True, eha=eha)
    model = (GearboxAirframe.aw101_scale("linearised", other_path=True, eha=eha)
             if plant_model == "nonlinear" else None)
    return af, SensedAirframe(af, weights, model)


def airframe_scenario(plant: Any, speed_ratio: float = 1.0, revolutions: float = 60.0,
                      load_factor: float = 1.0, faults: Sequence[Fault] = (),
                      offset_nm: float | None = None, frequency_hz: float = 18.0,
                      seed: int = 0):
    """The hub-load scenario of ``aw101_scale()`` (orders 1-3, rigid-strut 0.12 g) times
    ``load_factor``, at ``speed_ratio`` of the nominal 18 Hz, for ``revolutions`` of the
    actual rotor speed; the offset torque is 1/6 of the motor's peak (the thesis's -1 N m
    of 6 N m) unless given."""
    from plants import hub_load_scenario

    H = plant.hub_loads_aw101(orders=ORDERS) * load_factor
    peak = float(plant.controller_info_data()["torque_limit_nm"])
    off = -peak / 6.0 if offset_nm is None else offset_nm
    dur = revolutions / (frequency_hz * speed_ratio)
    sc = hub_load_scenario(H, ORDERS, frequency_hz=frequency_hz, duration_s=dur,
                           rotor_speed=ConstantSpeed(speed_ratio), faults=tuple(faults),
                           seed=seed)
    from dataclasses import replace
    return replace(sc, offset_torque_nm=off)


def _limits(plant: Any) -> dict[str, float]:
    d = plant.controller_info_data()
    return {"torque_limit_nm": float(d["torque_limit_nm"]),
            "rms_torque_limit_nm": float(d["rms_torque_limit_nm"])}


def run_loop(plant: Any, controller: Any, scenario: Any, fs: float,
             limits: dict[str, float] | None = None):
    """``acsr.simulate`` with the plant's torque limits and orders 1-3."""
    lim = _limits(plant) if limits is None else limits
    return simulate(plant, controller, scenario, sample_rate_hz=fs, harmonics=ORDERS,
                    torque_limit_nm=lim["torque_limit_nm"],
                    rms_torque_limit_nm=lim["rms_torque_limit_nm"])


def _accelerations(result: Any, n_acc: int) -> np.ndarray:
    return np.column_stack([result[f"a_{i + 1}"] for i in range(n_acc)])


def weighted_harmonics(result: Any, weights: np.ndarray, start_rev: float | None = None,
                       end_rev: float | None = None, n_last: float = 10.0) -> np.ndarray:
    """Weighted sum of squared accelerometer amplitudes per order 1-3 [(m/s^2)^2] over
    whole revolutions ``[start_rev, end_rev)`` of the record (default the last
    ``n_last``)."""
    a = _accelerations(result, len(weights))
    ph = result["rotor_phase"] - result["rotor_phase"][0]
    total = ph[-1] / (2 * math.pi)
    end = math.floor(total + 1e-9) if end_rev is None else end_rev
    start = end - n_last if start_rev is None else start_rev
    edges = 2 * math.pi * np.array([start, end])
    c, _ = phase_fourier(a, ph, edges, 3)  # (1, 3, M)
    return (np.abs(c[0]) ** 2 * weights[None, :]).sum(axis=1)


def per_revolution_fundamental(result: Any, weights: np.ndarray) -> np.ndarray:
    """Weighted sum of squared accelerometer fundamentals of every whole revolution."""
    a = _accelerations(result, len(weights))
    ph = result["rotor_phase"] - result["rotor_phase"][0]
    n = int(math.floor(ph[-1] / (2 * math.pi) + 1e-9))
    edges = 2 * math.pi * np.arange(n + 1)
    c, _ = phase_fourier(a, ph, edges, 1)  # (n, 1, M)
    return (np.abs(c[:, 0]) ** 2 * weights[None, :]).sum(axis=1)


def shaft_torque(result: Any, inertia: float, fs: float) -> np.ndarray:
    """Pump-shaft torque per actuator [N m], (n, 4): ``tau = T + I theta''`` (the QP's
    convention, eq 5.5-5.6 with the rotor on the motor side), ``theta''`` from the
    recorded rotor speeds by central differences."""
    cmd = result["command"]
    om = np.column_stack([result[f"omega_m_{i + 1}"] for i in range(cmd.shape[1])])
    return cmd + inertia * np.gradient(om, 1.0 / fs, axis=0)


def _window_start(result: Any, n_last: float) -> int:
    """First sample of the last ``n_last`` revolutions of ``result``."""
    ph = result["rotor_phase"]
    return int(np.searchsorted(ph, ph[-1] - 2 * math.pi * n_last))


def _torque_and_stroke(result: Any, i0: int) -> tuple[float, float]:
    """From sample ``i0`` on: the largest per-actuator RMS command [N m] and the largest
    stroke excursion about its mean [m] (nan without stroke outputs)."""
    cmd = result["command"][i0:]
    names = [f"stroke_{i + 1}" for i in range(cmd.shape[1])]
    if not all(n in result.signals for n in names):
        return float(np.max(np.sqrt(np.mean(cmd ** 2, axis=0)))), math.nan
    strokes = np.column_stack([result[n] for n in names])[i0:]
    return (float(np.max(np.sqrt(np.mean(cmd ** 2, axis=0)))),
            float(np.max(np.abs(strokes - strokes.mean(axis=0)))))


def measure(result: Any, passive_h: np.ndarray, passive_rev: float, weights: np.ndarray,
            plant_data: dict[str, Any], fs: float, n_last: float = 10.0) -> dict[str, Any]:
    """The summary figures of one closed-loop run (see the module's ``run``)."""
    from acsr.metrics import torque_reversals

    h = weighted_harmonics(result, weights, n_last=n_last)
    red = 10 * np.log10(passive_h / h)
    per_rev = per_revolution_fundamental(result, weights)
    above = np.flatnonzero(10 * np.log10(passive_rev / per_rev) < 30.0)
    conv = (math.inf if above.size and above[-1] == per_rev.size - 1
            else float(above[-1] + 1 if above.size else 0))
    i0 = _window_start(result, n_last)
    a = _accelerations(result, len(weights))[i0:]
    cmd = result["command"]
    win = cmd[i0:]
    pw = np.column_stack([result[f"power_{i + 1}"] for i in range(cmd.shape[1])])[i0:]
    tau = shaft_torque(result, float(plant_data["motor_inertia"]), fs)[i0:]
    rms_torque, max_stroke = _torque_and_stroke(result, i0)
    return {
        "acceleration_reduction_db": float(red[0]),
        "harmonic_reduction_db": {f"h{k}": float(v) for k, v in zip(ORDERS, red)},
        "max_acceleration_g": float(np.max(np.abs(a - a.mean(axis=0))) / G),
        "peak_torque_nm": float(np.max(np.abs(cmd))),
        "rms_torque_nm": rms_torque,
        "max_power_w": float(np.max(pw.mean(axis=0))),
        "shaft_torque_reversals": int(sum(torque_reversals(tau[:, j]) for j in range(4))),
        "command_reversals": int(sum(torque_reversals(win[:, j]) for j in range(4))),
        "convergence_revolutions_30db": conv,
        "max_stroke_m": max_stroke,
        "weighted_cost_h1_m2_s4": float(h[0]),
    }


CONTROLLERS = {"fxlms": FxLMS, "hhc": HHC, "qp": QPAllocator}
#: controllers run with the online T-matrix refinement (controllers.tmatrix_id)
IDENTIFIED = ("hhc", "qp")


def t_matrix_used(c: Any) -> str:
    """Which T-matrix the controller's last update used: ``"identified"`` (the model
    refined online, :mod:`controllers.tmatrix_id`) or ``"model"`` (the plant's linear
    model at the current rotor speed)."""
    return str(getattr(c, "t_matrix_used", "model"))


def t_identification_comparison(c: Any, m_model: dict[str, Any], m_id: dict[str, Any]
                                ) -> dict[str, Any]:
    """The same controller with the model's T and with the identified T: reductions
    per order [dB], limits, and the identifier's weighted a-priori prediction error of
    the measured per-update increments relative to the model's (< 1: the identified T
    predicts the plant's response to the controller's own command changes better)."""
    tid = c.t_identification
    keys = ("acceleration_reduction_db", "harmonic_reduction_db", "peak_torque_nm",
            "rms_torque_nm", "max_power_w", "max_stroke_m", "shaft_torque_reversals")
    return {"model": {k: m_model[k] for k in keys},
            "identified": {k: m_id[k] for k in keys},
            "gain_db": m_id["acceleration_reduction_db"] - m_model["acceleration_reduction_db"],
            "prediction_error_ratio": [float(v) for v in tid.prediction_error_ratio],
            "rows_identified": [int(v) for v in tid.used.sum(axis=1)],
            "updates_per_order": [int(v) for v in tid.n_obs]}


def saturation_study(af: Any, plant: Any, fs: float, revolutions: float,
                     load_factor: float) -> dict[str, Any]:
    """QP against HHC clipped and HHC scaled when the hub loads need more than the peak
    torque: the comparison of Padthe, Friedmann & Bernstein (one amplitude limit for all
    three; the same fixed offset, no shaft constraint). The loop clips every command at
    the motor's peak torque; the RMS limit (the motor's continuous rating) is a constraint
    of the QP and of the scaled HHC only -- clipping enforces the peak alone, so the
    clipped HHC may run above the rating (``*_rms_torque_nm`` records each case's largest
    per-actuator RMS over the last 10 revolutions: the comparison favours the clipped HHC,
    not the QP). The stroke limit is left out of all three (``stroke_sensors=None``): this
    compares torque saturation; ``*_max_stroke_m`` records the largest stroke excursion
    about its mean against the actuator's 0.35 mm (both as ``measure`` reads them). Cost:
    weighted sum of squared accelerometer amplitudes over orders 1-3 in the last 10
    revolutions."""
    sc = airframe_scenario(af, 1.0, revolutions, load_factor)
    lim = _limits(af)
    # the loop refuses an RMS limit above the motor's continuous rating, so the RMS limit
    # stays the motor's (clipping enforces only the peak; the QP and scaled HHC meet both)
    lim = {"torque_limit_nm": lim["torque_limit_nm"],
           "rms_torque_limit_nm": lim["rms_torque_limit_nm"]}
    w = np.asarray(plant.controller_info_data()["sensor_weights"])[:plant.n_accelerometers]
    passive = run_loop(plant, None, sc, fs, lim)
    p_cost = float(weighted_harmonics(passive, w).sum())
    out: dict[str, Any] = {"passive": p_cost, "load_factor": load_factor,
                           "unit": "(m/s^2)^2, weighted sum over orders 1-3",
                           "limit": "peak torque (all three, by the loop's clip); RMS at "
                                    "the motor's continuous rating (QP and scaled HHC only); "
                                    "no stroke limit",
                           "rms_torque_rating_nm": lim["rms_torque_limit_nm"],
                           "stroke_limit_m": 0.35e-3}
    ctrls = {"qp": QPAllocator(non_reversing=False, power_limit_w=None, stroke_sensors=None),
             "hhc_clipped": HHC(saturation="clip", offset="fixed", power_limit_w=None),
             "hhc_scaled": HHC(saturation="scale", offset="fixed", power_limit_w=None)}
    for name, c in ctrls.items():
        r = run_loop(plant, c, sc, fs, lim)
        cost = float(weighted_harmonics(r, w).sum())
        out[name] = cost
        out[f"{name}_reduction_db"] = 10 * math.log10(p_cost / cost)
        out[f"{name}_peak_torque_nm"] = float(np.max(np.abs(r["command"])))
        out[f"{name}_rms_torque_nm"], out[f"{name}_max_stroke_m"] = _torque_and_stroke(
            r, _window_start(r, 10))
    out["qp_below_both"] = bool(out["qp"] < out["hhc_clipped"] and out["qp"] < out["hhc_scaled"])
    return out


def least_squares_floor_db(af: Any, plant_data: dict[str, Any], speed_ratio: float = 1.0
                           ) -> list[float]:
    """Reduction [dB] per order of the unconstrained weighted least-squares command (the
    best any controller can do with four actuators on M accelerometers, linear model)."""
    H = af.hub_loads_aw101(orders=ORDERS)
    f = np.asarray(ORDERS, float) * 18.0 * speed_ratio
    n = af.n_sensors
    d = af.disturbance_response(f, H)[:, :n]
    T = plant_data["secondary_path"](f)[:, :n]
    w = np.sqrt(np.asarray(plant_data["sensor_weights"], float)[:n])
    out = []
    for k in range(len(ORDERS)):
        A, b = w[:, None] * T[k], w * d[k]
        x, *_ = np.linalg.lstsq(A, -b, rcond=None)
        out.append(float(20 * math.log10(np.linalg.norm(b) / np.linalg.norm(A @ x + b))))
    return out


def constrained_optimum(plant: Any, scenario: Any, fs: float, *, rms_scale: float = 1.0,
                        shaft: bool = True, alive: Sequence[bool] | None = None
                        ) -> dict[str, Any]:
    """The steady state of the QP's own problem on the linear model: the best any
    controller can do within every actuator limit (issue 13's bound table).

    Over the command phasors ``u_k`` (orders 1-3, 4 actuators) and the mean torques
    ``m``, minimise the weighted sum of squared sensor phasors ``sum_k |W^(1/2) (d_k +
    T_k u_k)|^2`` (the :class:`controllers.QPAllocator` objective at convergence: no
    change limits, no relaxation) subject to the QP's constraints with its defaults:
    sampled peak ``|m + sum_k Re(u_k e^(i k phi))| <= cos(pi k_max / N) T_peak`` (N =
    16 k_max phases), RMS ``sqrt(m^2 + sum_k |u_k|^2 / 2) <= T_rms`` with ``T_rms`` the
    motor's continuous torque lowered to the 750 W bound of
    :func:`controllers.power_limited_rms_torque` at the solution's motor-speed RMS, the
    worst-case stroke ``sum_k |s_k| <= stroke_limit_m``, and the non-reversing pump shaft
    ``s m - sum_k |tau_k| >= margin``, ``margin <= s m <= mean limit`` with ``tau_k =
    zoh_k u_k + I i k w Omega_k`` (the QP's ``shaft_model="speed"``: ``Omega_k`` the
    motor-speed phasors). ``d_k`` is the linear response of the controllers' model
    (``plant.model`` of a :class:`SensedAirframe`, else the plant) to the scenario's hub
    loads (other path included; phasors ``x = Re(d e^(i k phi))`` as the controllers'),
    ``T_k`` the controllers' T-matrix
    (``controller_info_data()["secondary_path"]``) times the ZOH factor at ``fs``.

    ``rms_scale`` multiplies the continuous torque (the motor a larger Heavy size would
    need); ``shaft=False`` drops the shaft constraint (the mean then stays the
    scenario's offset); ``alive`` marks working actuators (a failed one gets no torque
    and runs free, as ``Fault("actuator_gain", value=0)``).

    Returns the reduction per order [dB] against the passive phasors at the
    accelerometers (``reduction_db``), the unconstrained least-squares floor per order
    (``floor_db``), the per-actuator mean, RMS, worst-case shaft sum, stroke and exact
    mean electrical power at the optimum, the limits, and ``binding``: the limits met
    with equality (within 0.1 %)."""
    import cvxpy as cp

    from acsr.loop import controller_info
    from controllers import power_limited_rms_torque, zoh_factor

    pdata = plant.controller_info_data()
    info = controller_info(plant, scenario, fs, harmonics=ORDERS,
                           torque_limit_nm=pdata["torque_limit_nm"],
                           rms_torque_limit_nm=pdata["rms_torque_limit_nm"])
    qp = QPAllocator()
    qp.reset(info)  # its defaults: shaft margin, mean limit, drive sign
    names = list(plant.sensor_names)
    lin = list(plant.output_names[:len(plant.output_names) - 4])  # no power rows
    idx = np.array([lin.index(n) for n in names])
    w0 = 2 * math.pi * float(scenario.frequency_hz) * float(scenario.rotor_speed.ratio(0.0))
    orders = np.asarray(ORDERS, float)
    f = orders * w0 / (2 * math.pi)
    zoh = zoh_factor(f, fs)
    # (the hub loads' sine-convention phasors, x = Im(X e^(i k phi)), as the controllers'
    # x = Re(Z e^(i k phi)): Z = -i X; only the sampled peak depends on it)
    model = getattr(plant, "model", plant)  # the controllers' linear model, as for T
    d = -1j * model.disturbance_response(f, scenario.hub_load_array)[:, idx]  # (m, n_s)
    T = pdata["secondary_path"](f) * zoh[:, None, None]  # (m, n_s, n_a), per command
    W = np.asarray(pdata["sensor_weights"], float)
    sw = np.sqrt(W)
    m, na = len(ORDERS), T.shape[2]
    n_acc = plant.n_accelerometers
    live = np.ones(na, bool) if alive is None else np.asarray(alive, bool)
    om_idx = [names.index(f"omega_m_{a + 1}") for a in range(na)]
    st_idx = [names.index(f"stroke_{a + 1}") for a in range(na)]
    inertia = float(pdata["motor_inertia"])
    peak = float(info.torque_limit_nm)
    rms_motor = float(info.rms_torque_limit_nm) * rms_scale
    stroke_lim = float(pdata["stroke_limit_m"])
    sgn, margin, mlim = qp.sign, qp.shaft_margin_nm, qp.mean_limit
    kmax = float(orders.max())
    n_ph = int(16 * kmax)
    ph = 2 * math.pi * np.arange(n_ph) / n_ph
    C, S = np.cos(np.outer(ph, orders)), np.sin(np.outer(ph, orders))
    shrink = math.cos(math.pi * kmax / n_ph)
    # shaft torque phasors tau_k = Ash_k u_k + c_k (affine)
    Ash = [np.diag(np.full(na, zoh[k])) + inertia * 1j * orders[k] * w0 * T[k][om_idx]
           for k in range(m)]
    csh = [inertia * 1j * orders[k] * w0 * d[k][om_idx] for k in range(m)]

    def solve(rms_lim: np.ndarray) -> tuple[np.ndarray, np.ndarray, str]:
        ur, ui, mean = cp.Variable((m, na)), cp.Variable((m, na)), cp.Variable(na)
        obj, cons, zr, zi, tr, ti = 0, [], [], [], [], []
        for k in range(m):
            er = d[k].real + T[k].real @ ur[k] - T[k].imag @ ui[k]
            ei = d[k].imag + T[k].real @ ui[k] + T[k].imag @ ur[k]
            obj = obj + cp.sum_squares(cp.multiply(sw, er)) + cp.sum_squares(
                cp.multiply(sw, ei))
            zr.append(er)
            zi.append(ei)
            tr.append(csh[k].real + Ash[k].real @ ur[k] - Ash[k].imag @ ui[k])
            ti.append(csh[k].imag + Ash[k].real @ ui[k] + Ash[k].imag @ ur[k])
        for a in range(na):
            if not live[a]:
                cons += [ur[:, a] == 0, ui[:, a] == 0, mean[a] == 0]
                continue
            cons.append(cp.abs(mean[a] + C @ ur[:, a] - S @ ui[:, a]) <= shrink * peak)
            cons.append(cp.norm(cp.hstack([mean[a], ur[:, a] / math.sqrt(2.0),
                                           ui[:, a] / math.sqrt(2.0)]), 2) <= rms_lim[a])
            smag = [cp.norm(cp.hstack([zr[k][st_idx[a]], zi[k][st_idx[a]]]), 2)
                    for k in range(m)]
            cons.append(sum(smag) <= stroke_lim)
            if shaft:
                tmag = [cp.norm(cp.hstack([tr[k][a], ti[k][a]]), 2) for k in range(m)]
                cons += [sgn * mean[a] - sum(tmag) >= margin, sgn * mean[a] >= margin,
                         sgn * mean[a] <= mlim]
            else:
                cons.append(mean[a] == scenario.offset_torque_nm)
        prob = cp.Problem(cp.Minimize(obj), cons)
        prob.solve(solver="CLARABEL")
        if ur.value is None:
            return np.zeros((m, na), complex), np.zeros(na), str(prob.status)
        return ur.value + 1j * ui.value, np.asarray(mean.value), str(prob.status)

    r, kt = float(pdata["resistance"]), float(pdata["torque_constant"])
    ke = float(pdata["back_emf_constant"])
    rms_lim = np.full(na, rms_motor)
    for _ in range(4):  # the power bound at the solution's motor-speed RMS (fixed point)
        u, mean, status = solve(rms_lim)
        z = d + np.einsum("ksa,ka->ks", T, u)
        om = z[:, om_idx]
        speed_rms = np.sqrt(0.5 * (np.abs(om) ** 2).sum(axis=0))
        new = np.minimum(rms_motor, [power_limited_rms_torque(750.0, r, kt, float(v), ke)
                                     for v in speed_rms])
        if np.allclose(new, rms_lim, rtol=1e-6):
            break
        rms_lim = new
    p_d = (np.abs(d[:, :n_acc]) ** 2 * W[None, :n_acc]).sum(axis=1)
    p_z = (np.abs(z[:, :n_acc]) ** 2 * W[None, :n_acc]).sum(axis=1)
    floor = []
    for k in range(m):
        A, b = sw[:n_acc, None] * T[k][:n_acc][:, live], sw[:n_acc] * d[k][:n_acc]
        x, *_ = np.linalg.lstsq(A, -b, rcond=None)
        floor.append(float(20 * math.log10(np.linalg.norm(b) / np.linalg.norm(A @ x + b))))
    rms = np.sqrt(mean ** 2 + 0.5 * (np.abs(u) ** 2).sum(axis=0))
    tau_sum = np.array([sum(abs(Ash[k][a] @ u[k] + csh[k][a]) for k in range(m))
                        for a in range(na)])
    strokes = np.abs(z[:, st_idx]).sum(axis=0)
    # exact mean power of the harmonics: R/Kt^2 T_rms^2 + Ke/Kt mean(omega T)
    power = r / kt ** 2 * rms ** 2 + ke / kt * 0.5 * (np.conj(om) * u).real.sum(axis=0)
    tol = 1e-3
    binding = []
    if np.any(rms[live] >= rms_lim[live] * (1 - tol)):
        binding.append("rms_torque" if np.all(rms_lim >= rms_motor * (1 - 1e-9))
                       else "power (as its RMS bound)")
    if shaft and np.any(sgn * mean[live] - tau_sum[live] <= margin * (1 + tol) + 1e-9):
        binding.append("non_reversing_shaft")
    if np.any(strokes[live] >= stroke_lim * (1 - tol)):
        binding.append("stroke")
    pk = np.abs(mean[None, :] + C @ u.real - S @ u.imag).max(axis=0)
    if np.any(pk[live] >= shrink * peak * (1 - tol)):
        binding.append("peak_torque")
    return {
        "status": status,
        "reduction_db": [float(10 * math.log10(a / b)) for a, b in zip(p_d, p_z)],
        "weighted_cost_m2_s4": p_z.tolist(),
        "passive_weighted_cost_m2_s4": p_d.tolist(),
        "floor_db": floor,
        "binding": binding,
        "mean_torque_nm": mean.tolist(),
        "rms_torque_nm": rms.tolist(),
        "shaft_harmonic_sum_nm": tau_sum.tolist(),
        "stroke_m": strokes.tolist(),
        "peak_torque_nm": pk.tolist(),
        "mean_power_w": power.tolist(),
        "limits": {"peak_nm": peak, "rms_nm": rms_motor, "rms_power_bound_nm": rms_lim.tolist(),
                   "stroke_m": stroke_lim, "shaft_margin_nm": margin, "mean_limit_nm": mlim,
                   "power_w": 750.0},
    }


def rms_torque_for_floor(plant: Any, scenario: Any, fs: float, within_db: float = 0.1
                         ) -> dict[str, Any]:
    """The smallest continuous (RMS) torque, as a multiple of the motor's, at which the
    constrained optimum's fundamental comes within ``within_db`` of the least-squares
    floor (bisection on ``rms_scale`` of :func:`constrained_optimum`, 1-4x, to 0.023), with the
    mean electrical power there."""
    lo, hi = 1.0, 4.0
    top = constrained_optimum(plant, scenario, fs, rms_scale=hi)
    if top["floor_db"][0] - top["reduction_db"][0] > within_db:
        return {"rms_scale": math.inf, "note": "not reached at 4x"}
    for _ in range(7):  # to 3/128 of the motor's rating
        mid = 0.5 * (lo + hi)
        r = constrained_optimum(plant, scenario, fs, rms_scale=mid)
        if r["floor_db"][0] - r["reduction_db"][0] <= within_db:
            hi, top = mid, r
        else:
            lo = mid
    return {"rms_scale": hi, "rms_torque_nm": top["limits"]["rms_nm"],
            "max_mean_power_w": float(max(top["mean_power_w"])),
            "max_peak_torque_nm": float(max(top["peak_torque_nm"])),
            "reduction_db": top["reduction_db"]}


def run(config: ExperimentConfig) -> dict[str, Any]:
    """Controllers on ``aw101_scale()`` (orders 1-3, nominal, -10 % and -20 % rotor speed,
    other-path disturbance on), strut-force nulling against acceleration minimisation, and
    the saturation study. ``--quick``: nominal speed only, fewer revolutions, linear
    EHAs. HHC and QP refine their T-matrix online (``t_identification="rls"``; key
    ``t_matrix`` per controller says which T the last update used); per speed case
    ``t_identification`` compares each with the same controller on the model's T alone.
    The saturation study and the strut-force-nulling QP keep the model's T."""
    t0 = time.perf_counter()
    plant_model = "linear" if config.quick else PLANT_MODEL
    af, plant = make_airframe(plant_model, eha=config.params)
    pdata = plant.controller_info_data()
    w = np.asarray(pdata["sensor_weights"])[:plant.n_accelerometers]
    fs = 1000.0
    revs = 16.0 if config.quick else 60.0
    speeds = {"nominal": 1.0} if config.quick else {"nominal": 1.0, "minus_10_percent": 0.9,
                                                    "minus_20_percent": 0.8}
    cases: dict[str, Any] = {}
    results = {}
    for case, ratio in speeds.items():
        sc = airframe_scenario(af, ratio, revs)
        passive = run_loop(plant, None, sc, fs)
        ph = weighted_harmonics(passive, w)
        prev = float(per_revolution_fundamental(passive, w).mean())
        cases[case] = {"speed_ratio": ratio,
                       "passive_weighted_cost_m2_s4": ph.tolist(),
                       "passive_max_acceleration_g": float(np.max(np.abs(
                           _accelerations(passive, len(w))[-int(10 * fs / 18):]))) / G,
                       "least_squares_floor_db": least_squares_floor_db(af, pdata, ratio),
                       "controllers": {}}
        tid_cmp: dict[str, Any] = {}
        for name, cls in CONTROLLERS.items():
            c = cls(t_identification="rls") if name in IDENTIFIED else cls()
            r = run_loop(plant, c, sc, fs)
            m = measure(r, ph, prev, w, pdata, fs)
            m["actuators_lost"] = int((~c.alive).sum()) if hasattr(c, "alive") else 0
            if hasattr(c, "solve_times_ms") and c.solve_times_ms:
                m["solve_time_ms_median"] = float(np.median(c.solve_times_ms))
            m["t_matrix"] = t_matrix_used(c)
            diag = r.diagnostics if hasattr(r, "diagnostics") else {}
            cases[case]["controllers"][name] = m
            results[(case, name)] = (r, diag)
            if name in IDENTIFIED:  # the same controller on the model's T alone
                m0 = measure(run_loop(plant, cls(), sc, fs), ph, prev, w, pdata, fs)
                tid_cmp[name] = t_identification_comparison(c, m0, m)
        cases[case]["t_identification"] = tid_cmp
    controllers = cases["nominal"]["controllers"]
    # strut-force nulling (what a single-strut controller would do) vs accelerations
    sc = airframe_scenario(af, 1.0, revs)
    passive = run_loop(plant, None, sc, fs)
    ph = weighted_harmonics(passive, w)
    prev = float(per_revolution_fundamental(passive, w).mean())
    r_sf = run_loop(SensedAirframe(af, "strut_force", plant.model), QPAllocator(), sc, fs)
    m_sf = measure(r_sf, ph, prev, w, pdata, fs)
    gain = controllers["qp"]["acceleration_reduction_db"] - m_sf["acceleration_reduction_db"]
    sat = saturation_study(af, plant, fs, revs, 4.0)
    best = max(controllers, key=lambda k: controllers[k]["acceleration_reduction_db"])
    floor = cases["nominal"]["least_squares_floor_db"]
    # the bound table: the QP's own steady-state problem on the linear model
    opt = {case: constrained_optimum(plant, airframe_scenario(af, c["speed_ratio"], revs), fs)
           for case, c in cases.items()}
    opt_free = constrained_optimum(plant, sc, fs, shaft=False)
    need = rms_torque_for_floor(plant, sc, fs)
    bound = {
        "constrained_optimum_db": {case: o["reduction_db"] for case, o in opt.items()},
        "binding": opt["nominal"]["binding"],
        "nominal": opt["nominal"],
        "without_shaft_constraint_db": opt_free["reduction_db"],
        "rms_torque_for_floor": need,
        "note": ("constrained optimum: the QP's problem at convergence (every limit, the "
                 "non-reversing shaft) on the controllers' linear model; the least-squares "
                 "floor bounds it; 20 dB needs a floor above 20 dB"),
    }
    summary = {
        "plant_model": plant_model,
        "plant_model_note": (
            "nonlinear ResonantEHA struts (Appendix C Heavy pump 1, free play and Coulomb "
            "friction) in the airframe's compiled integrator; the controllers' model (T-matrix, "
            "internal model) is the 'linearised' airframe" if plant_model == "nonlinear" else
            "linear single-DOF Resonant EHAs (eq 4.8-4.10, Appendix C Heavy pump 1)"),
        "controllers": controllers,
        "speed_cases": cases,
        "t_matrix": {name: (c_["t_matrix"] if "t_matrix" in c_ else "model")
                     for name, c_ in controllers.items()},
        "t_identification": {case: c["t_identification"] for case, c in cases.items()},
        "strut_force_nulling_vs_acceleration_db": gain,
        "strut_force_nulling": m_sf,
        "saturation": sat,
        "best_controller": best,
        "least_squares_floor_db": floor,
        "bound": bound,
        "targets": {
            "fundamental_20db": controllers[best]["acceleration_reduction_db"] >= 20.0,
            "orders_2_3_10db": all(controllers[best]["harmonic_reduction_db"][f"h{k}"] >= 10.0
                                   for k in (2, 3)),
            "qp_zero_shaft_reversals": controllers["qp"]["shaft_torque_reversals"] == 0,
            "qp_within_limits": (
                controllers["qp"]["peak_torque_nm"] <= pdata["torque_limit_nm"] + 1e-9
                and controllers["qp"]["rms_torque_nm"] <= pdata["rms_torque_limit_nm"] * 1.02
                and controllers["qp"]["max_power_w"] <= pdata["power_limit_w"]
                and controllers["qp"]["max_stroke_m"] <= pdata["stroke_limit_m"]),
            "saturation_qp_below_both": sat["qp_below_both"],
            "bound": ("the unconstrained weighted least-squares command of four actuators on "
                      f"{len(w)} accelerometers reaches {floor[0]:.1f} / {floor[1]:.1f} / "
                      f"{floor[2]:.1f} dB at orders 1 / 2 / 3 (linear model, nominal speed): "
                      "no controller can do better on this airframe; within the limits "
                      "(the QP's problem at convergence) "
                      + " / ".join(f"{v:.1f}" for v in opt["nominal"]["reduction_db"])
                      + " dB, bound by " + " + ".join(opt["nominal"]["binding"])),
        },
        "sample_rate_hz": fs,
        "revolutions": revs,
        "limits": {"torque_limit_nm": pdata["torque_limit_nm"],
                   "rms_torque_limit_nm": pdata["rms_torque_limit_nm"],
                   "power_limit_w": pdata["power_limit_w"],
                   "stroke_limit_m": pdata["stroke_limit_m"]},
        "run_time_s": time.perf_counter() - t0,
    }
    _figure(config, cases, w, results)
    return summary


def _figure(config: ExperimentConfig, cases: dict[str, Any], w: np.ndarray,
            results: dict) -> None:
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7, 4))
    for (case, name), (r, _) in results.items():
        if case != "nominal":
            continue
        pr = per_revolution_fundamental(r, w)
        ax.plot(np.arange(pr.size), 10 * np.log10(pr / pr[0]), label=name)
    ax.set_xlabel("revolution")
    ax.set_ylabel("weighted fundamental vs start [dB]")
    ax.legend()
    ax.grid(True, alpha=0.3)
    save_figure(fig, config.directory, "convergence")


main = make_main(__name__, run, params=EHAParams)

if __name__ == "__main__":
    raise SystemExit(main())
