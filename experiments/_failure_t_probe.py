"""The post-failure T-matrix measured on the plant (issue 13, airframe_failure).

The QP runs the ``airframe_failure`` scenario (actuator 2 unpowered at revolution 40); at
revolution ``freeze_rev`` its command is frozen (:class:`FrozenQP`: no more updates, no
limits applied to the small step, no further loss tests) and, in one run per
(actuator, order, direction), a phasor ``delta`` or ``i delta`` [N m] is added to one
working actuator's command at one order. The sensor phasors over the revolutions
``[measure_from_rev, revolutions)`` against the unperturbed run's, divided by the
recorded command phasor's change, give that column of T (per held command: the
recorded command is the one held over the sample interval that ends at the sensor's
sample, one sample, ``k w / fs`` rad at order k, behind the controllers' convention; the
phase is put back). On the linear plant it returns the model's T within 0.5 %
(tests/test_airframe_lost_actuator.py).

A response to ``delta`` and one to ``i delta`` that differ say the plant is not a
complex-linear map there (``z = A du + B conj(du)``: ``A = (T_re + T_im) / 2`` is its
complex-linear part, ``B = (T_re - T_im) / 2`` the part a T-matrix cannot hold).
:func:`measured_bound` solves :func:`experiments.airframe_control.constrained_optimum`
on ``A`` and the measured operating point (``d = z0 - A u0``).

Run: ``python -m experiments._failure_t_probe [delta_nm] [revolutions]`` (JSON on
stdout; ~20 closed-loop runs of the nonlinear airframe, about 2 minutes);
``python -m experiments._failure_t_probe cause``: :func:`free_play_cause`.
"""

from __future__ import annotations

import json
import math
import sys
from typing import Any

import numpy as np

from acsr.results import phase_fourier
from acsr.scenarios import Fault
from controllers import QPAllocator, zoh_factor

__all__ = ["FrozenQP", "probe", "measured_bound", "model_errors", "free_play_cause"]

F0 = 18.0
FS = 1000.0


class FrozenQP(QPAllocator):
    """The QP until ``t_freeze`` [s], then its command held (plus ``du``, (3, 4) complex
    [N m], from then on), no loss tests, and no limit projection of the step."""

    def __init__(self, t_freeze: float, du: np.ndarray | None = None, **kw: Any) -> None:
        super().__init__(**kw)
        self.t_freeze, self.du, self._frozen = float(t_freeze), du, None

    def _update(self, t: float, rotor_speed: float, z: np.ndarray) -> None:
        if t < self.t_freeze:
            super()._update(t, rotor_speed, z)
            return
        if self._frozen is None:
            self._frozen = (self.u_ctrl.copy(), self.offset.copy())
        self.u_ctrl = self._frozen[0] + (0.0 if self.du is None else self.du)
        self.offset = self._frozen[1].copy()
        self.u = self.u_ctrl.copy()

    def _check_actuators(self, t: float, rotor_speed: float, z: np.ndarray) -> None:
        if t < self.t_freeze:
            super()._check_actuators(t, rotor_speed, z)

    def _actuator_lost(self, a: int, t_fail: float) -> None:
        if self.t < self.t_freeze:
            super()._actuator_lost(a, t_fail)


def _phasors(r: Any, names: list[str], r0: float, r1: float) -> np.ndarray:
    ph = r["rotor_phase"] - r["rotor_phase"][0]
    y = np.column_stack([r[n] for n in names] + [r["command"]])
    c, _ = phase_fourier(y, ph, 2 * math.pi * np.array([r0, r1]), 3)
    return c[0]  # (3, n_s + 4)


def probe(plant_model: str = "nonlinear", delta_nm: float = 0.2, revolutions: float = 140.0,
          failed: int | None = 1, freeze_rev: float = 80.0, measure_from_rev: float = 100.0,
          actuators: Any = None, orders: Any = (0, 1, 2)) -> dict[str, Any]:
    """Measured T columns (per held command, the controllers' convention) for the
    working ``actuators`` (default: all but ``failed``) and order indices ``orders``;
    returns ``T_re``, ``T_im`` (3, n_s, 4) complex (zero where not measured), the
    unperturbed phasors ``z0`` (3, n_s), command phasors ``u0`` (3, 4) (recorded), the
    controllers' model T ``T_model`` and the post-failure model's ``T_lost``
    (:meth:`plants.GearboxAirframe.with_lost_actuators`), sensor names."""
    from experiments.airframe_control import airframe_scenario, make_airframe, run_loop

    af, plant = make_airframe(plant_model)
    names = list(plant.sensor_names)
    ns = len(names)
    faults = (Fault("actuator_gain", 40.0 / F0, 0.0, failed),) if failed is not None else ()
    sc = airframe_scenario(af, 1.0, revolutions, faults=faults)
    t_freeze = freeze_rev / F0 - 1e-9
    base = run_loop(plant, FrozenQP(t_freeze), sc, FS)
    zb = _phasors(base, names, measure_from_rev, revolutions)
    acts = [a for a in range(4) if a != failed] if actuators is None else list(actuators)
    shift = np.exp(-1j * np.arange(1, 4) * 2 * math.pi * F0 / FS)  # recorded -> held
    T = {0: np.zeros((3, ns, 4), complex), 1: np.zeros((3, ns, 4), complex)}
    for a in acts:
        for k in orders:
            for j, dd in enumerate((delta_nm, 1j * delta_nm)):
                du = np.zeros((3, 4), complex)
                du[k, a] = dd
                r = run_loop(plant, FrozenQP(t_freeze, du), sc, FS)
                dz = _phasors(r, names, measure_from_rev, revolutions) - zb
                T[j][k, :, a] = dz[k, :ns] / dz[k, ns + a] * shift[k]
    f = np.arange(1, 4) * F0
    pd = plant.controller_info_data()
    zoh = zoh_factor(f, FS)[:, None, None]
    lost = pd["lost_actuator_model"]((failed,)) if failed is not None else {}
    T_lost = lost["secondary_path"](f) * zoh if lost else pd["secondary_path"](f) * zoh
    return {"T_re": T[0], "T_im": T[1], "z0": zb[:, :ns], "u0": zb[:, ns:],
            "T_model": pd["secondary_path"](f) * zoh, "T_lost": T_lost, "names": names,
            "actuators": acts, "orders": list(orders), "failed": failed,
            "plant_model": plant_model, "delta_nm": delta_nm}


def model_errors(p: dict[str, Any]) -> dict[str, Any]:
    """Per order, on the accelerometer rows of the measured columns: relative error of
    the model T and of the post-failure model T against the complex-linear part ``A``,
    and ``|B| / |A|`` (the part no T-matrix holds)."""
    acc = [i for i, n in enumerate(p["names"]) if n.startswith("a_")]
    cols = p["actuators"]
    out: dict[str, list[float]] = {"model": [], "lost_model": [], "widely_linear_ratio": []}
    for k in p["orders"]:
        A = 0.5 * (p["T_re"][k] + p["T_im"][k])[acc][:, cols]
        B = 0.5 * (p["T_re"][k] - p["T_im"][k])[acc][:, cols]
        na = float(np.linalg.norm(A))
        out["model"].append(float(np.linalg.norm(p["T_model"][k][acc][:, cols] - A)) / na)
        out["lost_model"].append(float(np.linalg.norm(p["T_lost"][k][acc][:, cols] - A)) / na)
        out["widely_linear_ratio"].append(float(np.linalg.norm(B)) / na)
    return out


def measured_bound(p: dict[str, Any]) -> dict[str, Any]:
    """:func:`experiments.airframe_control.constrained_optimum` with the measured
    complex-linear T (``A``) and the operating point's ``d = z0 - A u0`` (the failed
    actuator off); reductions [dB] against the intact model's passive cost (the
    reference of ``constrained_optimum_db_*``) and the frozen operating point's."""
    from experiments.airframe_control import SensedAirframe, airframe_scenario, constrained_optimum
    from plants import GearboxAirframe

    f = np.arange(1, 4) * F0
    zoh = zoh_factor(f, FS)
    shift = np.exp(-1j * np.arange(1, 4) * 2 * math.pi * F0 / FS)[:, None, None]
    A = 0.5 * (p["T_re"] + p["T_im"])
    d_eff = p["z0"] - np.einsum("ksa,ka->ks", A / shift, p["u0"])  # recorded phasors
    af = GearboxAirframe.aw101_scale(p["plant_model"], other_path=True)
    lin = (GearboxAirframe.aw101_scale("linearised", other_path=True)
           if p["plant_model"] == "nonlinear" else af)
    names = list(p["names"])
    out_lin = list(af.output_names[:len(af.output_names) - 4])
    idx = np.array([out_lin.index(n) for n in names])

    class _Measured:
        frequency_response = staticmethod(lin.frequency_response)
        linear_model = staticmethod(lin.linear_model)
        with_lost_actuators = staticmethod(lin.with_lost_actuators)

        def disturbance_response(self, f_: np.ndarray, hub: np.ndarray) -> np.ndarray:
            r = np.zeros((len(f_), len(out_lin)), complex)
            r[:, idx] = 1j * d_eff  # constrained_optimum takes d = -1j * this
            return r

    class _Plant(SensedAirframe):
        def controller_info_data(self) -> dict[str, Any]:
            d = super().controller_info_data()
            d["secondary_path"] = lambda f_: A / zoh[:, None, None]
            return d

    plant = _Plant(af, "acceleration", lin)
    plant.model = _Measured()
    faults = (Fault("actuator_gain", 40.0 / F0, 0.0, p["failed"]),) \
        if p["failed"] is not None else ()
    sc = airframe_scenario(af, 1.0, 80.0, faults=faults)
    alive = [a != p["failed"] for a in range(4)]
    opt = constrained_optimum(plant, sc, FS, alive=alive)
    ref = constrained_optimum(SensedAirframe(af, "acceleration", lin), sc, FS)
    p_ref = np.asarray(ref["passive_weighted_cost_m2_s4"])
    acc = [i for i, n in enumerate(names) if n.startswith("a_")]
    w = np.asarray(plant.controller_info_data()["sensor_weights"], float)[acc]
    p_now = (np.abs(p["z0"][:, acc]) ** 2 * w[None, :]).sum(axis=1)
    return {"reduction_db": (10 * np.log10(p_ref / np.asarray(opt["weighted_cost_m2_s4"])
                                           )).tolist(),
            "operating_point_db": (10 * np.log10(p_ref / p_now)).tolist(),
            "binding": opt["binding"], "status": opt["status"]}


class _IntactModelQP(QPAllocator):
    """The QP as before the post-failure model: the intact model's T after a loss."""

    def _use_loss_model(self) -> None:
        pass


def free_play_cause(revolutions: float = 80.0) -> dict[str, Any]:
    """The causal test: the ``airframe_failure`` QP run (actuator 2 unpowered at
    revolution 40, the intact model's T after the loss) on nonlinear airframes whose
    struts have the gear-pump free play (eq 5.5) or not, per strut. Reductions [dB] at
    orders 1-3 over the last 10 revolutions against each airframe's passive run, and
    whether the loss was found."""
    from experiments.airframe_control import (
        SensedAirframe,
        airframe_scenario,
        run_loop,
        weighted_harmonics,
    )
    from plants import GearboxAirframe
    from plants.eha import ResonantEHA

    base = GearboxAirframe.aw101_scale("nonlinear", other_path=True)
    model = GearboxAirframe.aw101_scale("linearised", other_path=True)
    cases = {"free_play_all": [True] * 4, "no_free_play_on_failed": [True, False, True, True],
             "free_play_on_failed_only": [False, True, False, False],
             "no_free_play": [False] * 4}
    out: dict[str, Any] = {}
    for name, fp in cases.items():
        af = base.with_actuators([ResonantEHA(base.eha, free_play=v) for v in fp])
        plant = SensedAirframe(af, "acceleration", model)
        w = np.asarray(plant.controller_info_data()["sensor_weights"])[:plant.n_accelerometers]
        sc = airframe_scenario(af, 1.0, revolutions,
                               faults=(Fault("actuator_gain", 40.0 / F0, 0.0, 1),))
        p_h = weighted_harmonics(run_loop(plant, None, airframe_scenario(af, 1.0, revolutions),
                                          FS), w)
        c = _IntactModelQP()
        h = weighted_harmonics(run_loop(plant, c, sc, FS), w)
        out[name] = {"free_play": fp, "reduction_db_after": (10 * np.log10(p_h / h)).tolist(),
                     "loss_found": bool(not c.alive[1])}
    return out


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    if args and args[0] == "cause":
        print(json.dumps(free_play_cause(), indent=1))
        return 0
    delta = float(args[0]) if args else 0.2
    revs = float(args[1]) if len(args) > 1 else 140.0
    p = probe("nonlinear", delta, revs)
    print(json.dumps({"delta_nm": delta, "revolutions": revs, "errors": model_errors(p),
                      "measured_bound": measured_bound(p)}, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
