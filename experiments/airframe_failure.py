"""AW101-scale airframe: one EHA loses power mid-run ("runs free"); detection, reallocation.

Issue 13: the controllers find the lost actuator from their measurements and redistribute
over the other three.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

from acsr.params import EHAParams
from acsr.scenarios import Fault
from controllers import HHC, QPAllocator
from experiments._common import ExperimentConfig, make_main
from experiments.airframe_control import (
    PLANT_MODEL,
    SensedAirframe,
    airframe_scenario,
    constrained_optimum,
    make_airframe,
    per_revolution_fundamental,
    run_loop,
    t_matrix_used,
    weighted_harmonics,
)

__all__ = ["run", "main"]


def run(config: ExperimentConfig) -> dict[str, Any]:
    """QP (and HHC) on ``aw101_scale()`` at 18 Hz, orders 1-3, other path on; actuator
    ``failed_actuator`` gets no torque from mid-run on (``Fault("actuator_gain", value=0)``:
    the motor unpowered, its rotor free on the fluid spring). Reductions of the weighted
    accelerometer sum at the fundamental over the 10 revolutions before the failure and
    the last 10 of the run, against the passive airframe (all EHAs passive). Both
    refine their T-matrix online (``t_identification="rls"``, key ``t_matrix``); each
    controller's ``model_t`` is the same run on the model's T alone. Once a controller
    finds the loss it takes the plant's post-failure model (``plant_data
    ["lost_actuator_model"]``: the lost strut's EHA runs free, its rotor decoupled in the
    gear-pump free play; key ``loss_model_used``). Bounds: ``constrained_optimum_db_after``
    on the intact model with the lost column removed, ``..._after_runs_free`` on the
    post-failure model (both against the intact model's passive cost;
    ``model_passive_vs_plant_passive_db`` is the plant's passive cost over the model's).
    ``--quick``: linear EHAs, 32 revolutions."""
    t0 = time.perf_counter()
    plant_model = "linear" if config.quick else PLANT_MODEL
    af, plant = make_airframe(plant_model, eha=config.params)
    w = np.asarray(plant.controller_info_data()["sensor_weights"])[:plant.n_accelerometers]
    fs = 1000.0
    revs = 32.0 if config.quick else 80.0
    fail_rev = revs / 2
    failed = 1
    f0 = 18.0
    t_fail = fail_rev / f0
    sc = airframe_scenario(af, 1.0, revs, faults=(Fault("actuator_gain", t_fail, 0.0, failed),))
    passive = run_loop(plant, None, airframe_scenario(af, 1.0, revs), fs)
    p_h = weighted_harmonics(passive, w)
    out: dict[str, Any] = {}
    for name, c in (("qp", QPAllocator(t_identification="rls")),
                    ("hhc", HHC(t_identification="rls"))):
        r = run_loop(plant, c, sc, fs)
        before = weighted_harmonics(r, w, start_rev=fail_rev - 10, end_rev=fail_rev)
        after = weighted_harmonics(r, w)
        t_det = float(c.failure_time_s[failed])
        cmd = r["command"]
        k_end = cmd.shape[0]
        i_f = int(t_fail * fs)
        # commands of the working three before and after (RMS over 10 revolutions)
        n10 = int(10 * fs / f0)
        rms_b = np.sqrt(np.mean(cmd[i_f - n10:i_f] ** 2, axis=0))
        rms_a = np.sqrt(np.mean(cmd[k_end - n10:] ** 2, axis=0))
        others = [a for a in range(4) if a != failed]
        out[name] = {
            "reduction_db_before": float(10 * math.log10(p_h[0] / before[0])),
            "reduction_db_after": float(10 * math.log10(p_h[0] / after[0])),
            "harmonic_reduction_db_after": [float(10 * math.log10(p_h[k] / after[k]))
                                            for k in range(3)],
            "reallocated": bool((not c.alive[failed]) and c.alive[others].all()),
            "loss_model_used": bool(c.loss_model_used),
            "detected_actuator": [int(a) for a in np.flatnonzero(~c.alive)],
            "detection_time_s": t_det,
            "declared_time_s": float(c.failure_declared_s[failed]),
            "declared_after_revolutions": (float(c.failure_declared_s[failed]) - t_fail) * f0,
            "detection_delay_revolutions": (t_det - t_fail) * f0 if math.isfinite(t_det)
            else math.inf,
            "rms_command_before_nm": rms_b.tolist(),
            "rms_command_after_nm": rms_a.tolist(),
            "per_revolution_fundamental_db": (10 * np.log10(
                p_h[0] / per_revolution_fundamental(r, w))).tolist(),
            "t_matrix": t_matrix_used(c),
            "prediction_error_ratio": [float(v) for v in
                                       c.t_identification.prediction_error_ratio],
        }
        # the same controller on the model's T alone (before the identification)
        c0 = QPAllocator() if name == "qp" else HHC()
        r0 = run_loop(plant, c0, sc, fs)
        a0 = weighted_harmonics(r0, w)
        b0 = weighted_harmonics(r0, w, start_rev=fail_rev - 10, end_rev=fail_rev)
        out[name]["model_t"] = {
            "reduction_db_before": float(10 * math.log10(p_h[0] / b0[0])),
            "reduction_db_after": float(10 * math.log10(p_h[0] / a0[0])),
            "reallocated": bool((not c0.alive[failed]) and c0.alive[others].all())}
    q = out["qp"]
    alive = [a != failed for a in range(4)]
    opt = constrained_optimum(plant, sc, fs, alive=alive)
    opt4 = constrained_optimum(plant, sc, fs)
    # the same bound on the controllers' post-failure model (the lost strut runs free:
    # its rotor decoupled in the free play), against the intact model's passive cost
    lost_model = plant.model.with_lost_actuators([failed])
    opt_free = constrained_optimum(SensedAirframe(af, "acceleration", lost_model), sc, fs,
                                   alive=alive)
    p_model = np.asarray(opt4["passive_weighted_cost_m2_s4"])
    free_db = [float(10 * math.log10(a / b))
               for a, b in zip(p_model, opt_free["weighted_cost_m2_s4"])]
    return {
        "constrained_optimum_db_after_runs_free": free_db,
        "constrained_optimum_binding_after_runs_free": opt_free["binding"],
        "model_passive_vs_plant_passive_db": [float(10 * math.log10(a / b))
                                              for a, b in zip(p_h, p_model)],
        "constrained_optimum_db_before": opt4["reduction_db"][0],
        "constrained_optimum_db_after": opt["reduction_db"][0],
        "constrained_optimum_binding_after": opt["binding"],
        "least_squares_floor_db_after": opt["floor_db"][0],
        "plant_model": plant_model,
        "failed_actuator": failed,
        "failure_time_s": t_fail,
        "reduction_db_before": q["reduction_db_before"],
        "reduction_db_after": q["reduction_db_after"],
        "reallocated": q["reallocated"],
        "t_matrix": q["t_matrix"],
        "controllers": out,
        "target_10db_with_three": q["reduction_db_after"] >= 10.0,
        "revolutions": revs,
        "sample_rate_hz": fs,
        "run_time_s": time.perf_counter() - t0,
    }


main = make_main(__name__, run, params=EHAParams)

if __name__ == "__main__":
    raise SystemExit(main())
