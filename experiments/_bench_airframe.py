"""Benchmark section: speed of the four-strut airframe (issue 13).

* ``airframe_nonlinear_realtime_factor``: ``acsr.simulate`` closed loop at 2 kHz with a
  Python controller (a sinusoid per strut about a -1 N m bias) on
  ``GearboxAirframe.aw101_scale("nonlinear")`` (four full ResonantEHAs: free play,
  friction, leakage, cavitation) with hub loads at orders 1-3; simulated seconds per wall
  second, best of repeats (target >= 20).
* ``airframe_nonlinear_hhc_realtime_factor``: the same plant in ``acsr.simulate`` at
  2 kHz with the package's MIMO HHC (defaults: internal command model, time-domain and
  phasor failure tests; orders 1-3, the plant's torque limits) for 2 s at 18 Hz (the
  updates start after two revolutions), block-stepped (``metadata["loop"] == "block"``:
  the plant a block at a time between revolution updates, bit for bit the per-sample
  loop's result); ``airframe_nonlinear_hhc_per_sample_realtime_factor``: the same run
  with ``block_stepping=False``.
* ``airframe_linear_realtime_factor``: the linear airframe (single-DOF EHAs) open loop
  through ``run_open_loop`` / ``advance_many`` (the exact ZOH stepped in block-diagonal
  coordinates, one compiled loop), 4 s at 2 kHz (target >= 1000);
  ``airframe_linear_closed_loop_realtime_factor``: the same plant in ``acsr.simulate``
  with the Python controller (the loop's per-sample cost dominates).
* ``airframe_nonlinear_open_loop_realtime_factor``: the nonlinear plant via
  ``advance_many`` (no controller), and ``single_strut_realtime_factor_same_time``: the
  proof-of-concept single strut timed in the same section, so that the shared machine's
  load can be judged (the airframe/single-strut ratio is the load-independent figure).

``airframe_section(bench)`` is the registry hook for ``experiments.benchmark``;
``airframe_timings(quick)`` returns the keys as a dict.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from experiments._common import best_time

FS = 2000.0


class _SineEach:
    """Python controller: bias plus a fixed sinusoid at the fundamental on every strut."""

    def __init__(self, amplitude: float = 0.5, bias: float = -1.0) -> None:
        self.amplitude = amplitude
        self.bias = bias

    def reset(self, info) -> None:
        self.bias = info.offset_torque_nm
        self.n = info.n_actuators
        self._shift = 0.5 * np.arange(self.n)

    def step(self, t, rotor_phase, rotor_speed, measurement):
        return self.bias + self.amplitude * np.sin(rotor_phase + self._shift)

    def diagnostics(self) -> dict:
        return {}


def airframe_timings(quick: bool = False) -> dict[str, Any]:
    """Time the airframe plants (see module docstring); returns the summary keys."""
    from acsr.loop import run_open_loop, simulate
    from acsr.scenarios import Scenario
    from controllers import HHC
    from plants import GearboxAirframe, ResonantEHA, hub_load_scenario

    lin = GearboxAirframe.aw101_scale("linear")
    hub = lin.hub_loads_aw101((1, 2, 3))
    dur_nl = 0.25 if quick else 1.0
    dur_lin = 0.5 if quick else 4.0
    reps = 1 if quick else 3
    limit = lin.controller_info_data()["torque_limit_nm"]
    sc_nl = hub_load_scenario(hub, (1, 2, 3), duration_s=dur_nl, offset_torque_nm=-1.0)
    sc_lin = hub_load_scenario(hub, (1, 2, 3), duration_s=dur_lin, offset_torque_nm=-1.0)
    nl = lin.with_actuators("nonlinear")
    # compile / warm up
    warm = hub_load_scenario(hub, (1, 2, 3), duration_s=0.01, offset_torque_nm=-1.0)
    simulate(nl, _SineEach(), warm, sample_rate_hz=FS, torque_limit_nm=limit)
    run_open_loop(lin, warm, sample_rate_hz=FS)
    simulate(lin, _SineEach(), warm, sample_rate_hz=FS, torque_limit_nm=limit)
    t_nl = best_time(lambda: simulate(nl, _SineEach(), sc_nl, sample_rate_hz=FS,
                                  torque_limit_nm=limit), reps)
    t_nl_open = best_time(lambda: run_open_loop(nl, sc_nl, sample_rate_hz=FS), reps)
    # the package's HHC on the nonlinear airframe, block-stepped and per sample
    rms = lin.controller_info_data()["rms_torque_limit_nm"]
    dur_hhc = 0.5 if quick else 2.0
    sc_hhc = hub_load_scenario(hub, (1, 2, 3), duration_s=dur_hhc, offset_torque_nm=-limit / 6)

    def hhc_run(block: bool) -> Any:
        return simulate(nl, HHC(), sc_hhc, sample_rate_hz=FS, harmonics=(1, 2, 3),
                        torque_limit_nm=limit, rms_torque_limit_nm=rms, block_stepping=block)

    hhc_loop = hhc_run(True).metadata["loop"]  # (also the warm-up of the stepper's kernels)
    t_hhc = best_time(lambda: hhc_run(True), reps)
    t_hhc_ps = best_time(lambda: hhc_run(False), 1)
    t_lin = best_time(lambda: run_open_loop(lin, sc_lin, sample_rate_hz=FS), reps)
    t_lin_cl = best_time(lambda: simulate(lin, _SineEach(), sc_nl, sample_rate_hz=FS,
                                      torque_limit_nm=limit), reps)
    single = ResonantEHA.proof_of_concept()
    sc1 = Scenario(duration_s=dur_nl)
    run_open_loop(single, Scenario(duration_s=0.01), sample_rate_hz=FS)
    t_single = best_time(lambda: run_open_loop(single, sc1, sample_rate_hz=FS), reps)
    out = {
        "airframe_nonlinear_realtime_factor": dur_nl / t_nl,
        "airframe_nonlinear_open_loop_realtime_factor": dur_nl / t_nl_open,
        "airframe_nonlinear_hhc_realtime_factor": dur_hhc / t_hhc,
        "airframe_nonlinear_hhc_per_sample_realtime_factor": dur_hhc / t_hhc_ps,
        "airframe_nonlinear_hhc_loop": hhc_loop,
        "airframe_linear_realtime_factor": dur_lin / t_lin,
        "airframe_linear_closed_loop_realtime_factor": dur_nl / t_lin_cl,
        "single_strut_realtime_factor_same_time": dur_nl / t_single,
    }
    out["airframe_nonlinear_over_single_strut"] = (
        out["airframe_nonlinear_open_loop_realtime_factor"]
        / out["single_strut_realtime_factor_same_time"])
    out["airframe_targets_met"] = {
        "airframe_nonlinear_realtime_factor": out["airframe_nonlinear_realtime_factor"] >= 20,
        "airframe_nonlinear_hhc_realtime_factor":
            out["airframe_nonlinear_hhc_realtime_factor"] >= 20,
        "airframe_linear_realtime_factor": out["airframe_linear_realtime_factor"] >= 1000,
    }
    return out


def airframe_section(bench) -> None:
    """Registry hook: ``SECTIONS.append(Section("airframe", airframe_section))``."""
    res = airframe_timings(bool(getattr(bench, "quick", False)))
    bench.summary.update(res)
    met = res["airframe_targets_met"]
    bench.row("airframe nonlinear closed loop (4 ResonantEHAs)",
              f"{res['airframe_nonlinear_realtime_factor']:.1f} x real time", ">= 20",
              "met" if met["airframe_nonlinear_realtime_factor"] else "missed")
    bench.row("airframe nonlinear closed loop, HHC (block-stepped)",
              f"{res['airframe_nonlinear_hhc_realtime_factor']:.1f} x real time "
              f"({res['airframe_nonlinear_hhc_per_sample_realtime_factor']:.1f} per sample)",
              ">= 20", "met" if res["airframe_nonlinear_hhc_realtime_factor"] >= 20 else "missed")
    bench.row("airframe linear open loop", f"{res['airframe_linear_realtime_factor']:.0f} x "
              "real time", ">= 1000",
              "met" if met["airframe_linear_realtime_factor"] else "missed")
    bench.row("  same-time single strut", f"{res['single_strut_realtime_factor_same_time']:.0f}"
              " x real time", "", "")
