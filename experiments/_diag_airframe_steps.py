"""Diagnostic: where the nonlinear airframe's integrator spends its steps (issue 13).

Replays the commands of a closed loop on ``GearboxAirframe.aw101_scale("nonlinear")``
through :func:`plants.instrumentation.airframe_work_counts` (the production kernel's
step sequence with the interval integrator's counters on: trial steps, rejections, rhs
evaluations, kink cuts, the state that dominated each step's error norm, the kinks by
EHA and edge) and prints them per sample and per revolution.

``python -m experiments._diag_airframe_steps [--hhc] [--duration S]``.
"""

from __future__ import annotations

import argparse

import numpy as np


def replay(plant, scenario, commands, fs=2000.0):
    """:func:`plants.instrumentation.airframe_work_counts` of ``commands`` (n, 4)."""
    from plants.instrumentation import airframe_work_counts

    return airframe_work_counts(plant, scenario, commands, fs)


def _print(tag, d, rev_samples):
    print(f"== {tag}: {d['samples']} samples, {d['cpu_us_per_sample']:.1f} us CPU/sample")
    print(f"   per sample: steps {d['steps']:.2f} (rejected {d['rejected']:.2f}), "
          f"rhs {d['rhs']:.1f}, kink cuts {d['kink_cuts']:.2f}")
    kb = d["kinks_by_edge"] * rev_samples
    print("   kink crossings per revolution (rows EHA 1-4; +fp, -fp, +band, -band):")
    for i in range(4):
        print("     " + "  ".join(f"{v:7.1f}" for v in kb[i]))
    print("   error norm dominated by (fraction of steps):")
    for nm, f in d["error_limited_by"][:12]:
        print(f"     {nm:18s} {f:.3f}")


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--duration", type=float, default=1.0)
    ap.add_argument("--hhc", action="store_true")
    a = ap.parse_args(argv)
    from acsr.loop import run_open_loop, simulate
    from controllers import HHC
    from experiments._bench_airframe import _SineEach
    from plants import GearboxAirframe, hub_load_scenario

    lin = GearboxAirframe.aw101_scale("linear")
    hub = lin.hub_loads_aw101((1, 2, 3))
    limit = lin.controller_info_data()["torque_limit_nm"]
    nl = lin.with_actuators("nonlinear")
    fs = 2000.0
    rev = fs / 18.0
    sc = hub_load_scenario(hub, (1, 2, 3), duration_s=a.duration, offset_torque_nm=-1.0)
    r = simulate(nl, _SineEach(), sc, sample_rate_hz=fs, torque_limit_nm=limit)
    cmds = np.asarray(r.signals["command"], float)
    d = replay(nl, sc, cmds, fs)
    ref = run_open_loop(nl, sc, commands=cmds, sample_rate_hz=fs)
    diff = np.max(np.abs(d["outputs"][:, 0] - ref.signals["a_1"]))
    print(f"replay vs run_open_loop a_1 max |diff| = {diff:.3g}")
    _print("_SineEach commands", d, rev)
    d0 = replay(nl, sc, np.full_like(cmds, -1.0), fs)
    _print("passive (-1 N m)", d0, rev)
    if a.hhc:
        rms = lin.controller_info_data()["rms_torque_limit_nm"]
        sch = hub_load_scenario(hub, (1, 2, 3), duration_s=max(a.duration, 2.0),
                                offset_torque_nm=-limit / 6)
        rh = simulate(nl, HHC(), sch, sample_rate_hz=fs, harmonics=(1, 2, 3),
                      torque_limit_nm=limit, rms_torque_limit_nm=rms)
        dh = replay(nl, sch, np.asarray(rh.signals["command"], float), fs)
        _print("HHC commands", dh, rev)
    return d


if __name__ == "__main__":
    main()
