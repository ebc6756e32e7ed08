"""Two-mass strut (thesis §4.1): displacement-input vs gearbox-force / fuselage-mass modelling.

The thesis models the strut with a prescribed gearbox displacement and a fixed fuselage,
so its best isolation is the minimum of the strut's passive force per displacement
``|Z(w)|`` (eq 4.13). §4.1 asks for the strut between a quarter-gearbox mass with a force
input and a quarter-fuselage mass whose acceleration is minimised
(:class:`plants.TwoMassStrut`). This experiment compares the two:

* damping off (c1 = c2 = 0): the fuselage-acceleration null of the two-mass model against
  the single strut's anti-resonance (they coincide whatever the masses: a DAVI-type
  isolator transmits no force at its anti-resonance);
* damping on (Table 4.1's single-DOF device, ``TwoMassStrut()``): the damped fuselage null
  against the single strut's minimum (they part: the fuselage response is about
  ``|Z| / w^2`` for heavy masses), and the same for the zero-DOF device with damping ratio
  0.3 (eq 4.14), whose heavy-mass limit is ``1 / (1 - 2 zeta^2)`` = 1.22 (22 % apart);
* ``mass_ratio_sweep``: the damped null against quarter gearbox and fuselage masses.

``--params FILE.toml``: another device (a ``LinearEHAParams``, or an ``EHAParams`` through
its ``linear()`` lumped parameters) in place of Table 4.1's; its zero-DOF twin keeps the
damping ratio 0.3. ``--gearbox-mass`` / ``--fuselage-mass``: the quarter masses [kg].
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from acsr.params import EHAParams, LinearEHAParams
from experiments._common import ExperimentConfig, Option, make_main, number, pyplot, save_figure
from plants import SingleDOF, TwoMassStrut, ZeroDOF


def _undamped(s: SingleDOF) -> SingleDOF:
    return SingleDOF(s.strut_stiffness, s.piston_area, s.pump_displacement, s.inertia, 0.0,
                     0.0, s.bulk_modulus, s.fluid_volume)


def zero_dof_as_single(z: ZeroDOF, bulk_modulus: float = 1e14) -> SingleDOF:
    """The zero-DOF device (eq 4.4) as a single-DOF one with an (effectively) rigid fluid
    (B = ``bulk_modulus`` [Pa]) and all its damping in c1."""
    s = SingleDOF.table_4_1()
    return SingleDOF(z.strut_stiffness, z.piston_area, z.pump_displacement, z.inertia,
                     z.damping, 0.0, bulk_modulus, s.fluid_volume)


def devices(params: Any = None) -> tuple[SingleDOF, ZeroDOF]:
    """The single-DOF device and its zero-DOF twin (damping ratio 0.3, eq 4.14): Table
    4.1's, or those of ``params`` (LinearEHAParams, or EHAParams by ``linear()``)."""
    if params is None:
        return SingleDOF.table_4_1(), ZeroDOF.table_4_1(0.3)
    lin = params.linear() if isinstance(params, EHAParams) else params
    return SingleDOF.from_params(lin), ZeroDOF.from_damping_ratio(
        lin.strut_stiffness, lin.piston_area, lin.pump_displacement, lin.inertia, 0.3)


def run(config: ExperimentConfig) -> dict[str, Any]:
    """Compute the nulls and minima; write the summary, data and a figure."""
    device, z = devices(config.params)
    defaults = TwoMassStrut()
    base = TwoMassStrut(device, config.opt("gearbox_mass", defaults.gearbox_mass),
                        config.opt("fuselage_mass", defaults.fuselage_mass))
    und = TwoMassStrut(_undamped(device), base.gearbox_mass, base.fuselage_mass)
    null_u = und.fuselage_null_frequency_hz()
    anti = und.strut_minimum_frequency_hz()
    exact_anti = _undamped(device).passive_min_frequency_hz()
    null_d = base.fuselage_null_frequency_hz()
    strut_min = base.strut_minimum_frequency_hz()
    # undamped: any masses, with and without a mounting spring
    masses = [(5.0, 5.0), (50.0, 450.0), (500.0, 5000.0)] if config.quick else \
        [(5.0, 5.0), (20.0, 100.0), (50.0, 450.0), (200.0, 2000.0), (500.0, 5000.0),
         (5000.0, 50000.0)]
    undamped_nulls = []
    for mg, mf in masses:
        for km in (0.0, 2e6):
            t = TwoMassStrut(_undamped(device), mg, mf, mounting_stiffness=km)
            f = t.fuselage_null_frequency_hz()
            undamped_nulls.append({"gearbox_mass_kg": mg, "fuselage_mass_kg": mf,
                                   "mounting_stiffness_n_per_m": km, "null_frequency_hz": f,
                                   "relative_difference": f / anti - 1.0})
    sweep_g = [25.0, 50.0, 100.0] if config.quick else [10.0, 25.0, 50.0, 100.0, 200.0, 500.0]
    sweep_f = [300.0, 450.0] if config.quick else [100.0, 300.0, 450.0, 1000.0, 5000.0]
    sweep = []
    for mg in sweep_g:
        for mf in sweep_f:
            t = TwoMassStrut(device, mg, mf)
            try:
                f = t.fuselage_null_frequency_hz()
            except ValueError:
                f = None
            sweep.append({"gearbox_mass_kg": mg, "fuselage_mass_kg": mf,
                          "null_frequency_hz": f,
                          "shift_vs_single_strut": None if f is None else f / strut_min - 1.0})
    # zero-DOF device, damping ratio 0.3 (eq 4.14), towards the heavy-mass limit
    zs = zero_dof_as_single(z)
    z_min = TwoMassStrut(zs).strut_minimum_frequency_hz()
    z_rows = []
    for scale in ((1.0, 100.0, 1e4) if config.quick else (1.0, 10.0, 100.0, 1e3, 1e4)):
        t = TwoMassStrut(zs, base.gearbox_mass * scale, base.fuselage_mass * scale)
        f = t.fuselage_null_frequency_hz()
        z_rows.append({"mass_scale": scale, "null_frequency_hz": f,
                       "relative_difference": f / z_min - 1.0})
    zeta = z.damping_ratio
    summary: dict[str, Any] = {
        "null_frequency_hz_undamped": null_u,
        "antiresonance_hz": anti,
        "antiresonance_hz_eq_4_13": exact_anti,
        "relative_difference": null_u / anti - 1.0,
        "undamped_nulls": undamped_nulls,
        "undamped_max_relative_difference": max(abs(r["relative_difference"])
                                                for r in undamped_nulls),
        "null_frequency_hz": null_d,
        "single_strut_minimum_hz": strut_min,
        "damped_relative_difference": null_d / strut_min - 1.0,
        "mass_ratio_sweep": sweep,
        "zero_dof_zeta_0_3": {
            "damping_ratio": zeta,
            "single_strut_minimum_hz": z_min,
            "single_strut_minimum_theory_hz": z.antiphase_frequency_hz * math.sqrt(1 - 2 * zeta**2),
            "heavy_mass_null_theory_hz": z.antiphase_frequency_hz / math.sqrt(1 - 2 * zeta**2),
            "heavy_mass_limit_relative_difference": 1.0 / (1.0 - 2.0 * zeta**2) - 1.0,
            "by_mass_scale": z_rows,
        },
        "masses": {"gearbox_mass_kg": base.gearbox_mass, "fuselage_mass_kg": base.fuselage_mass,
                   "source": ("assumed: quarter of 10 % / 90 % of Table 4.1's 2 t rotorcraft"
                              if (base.gearbox_mass, base.fuselage_mass)
                              == (defaults.gearbox_mass, defaults.fuselage_mass)
                              else "--gearbox-mass / --fuselage-mass")},
        "device": repr(device),
        "note": ("Displacement-input modelling (the thesis) places the best isolation at the "
                 "strut's |Z| minimum; with the gearbox as a force-driven mass and the "
                 "fuselage acceleration as the objective the best isolation moves up by "
                 "damped_relative_difference; undamped both are the anti-resonance."),
    }
    f = np.geomspace(5.0, 80.0, 400 if config.quick else 1500)
    z_mag = np.abs(base.strut_impedance(f))
    a_mag = np.abs(base.frequency_response(f)[:, 0, 0])
    np.savez(config.directory / "two_mass_strut.npz", frequency_hz=f, strut_impedance=z_mag,
             fuselage_acceleration_per_newton=a_mag)
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.semilogy(f, z_mag / z_mag.max(), label="single strut |Z| (displacement input)")
    ax.semilogy(f, a_mag / a_mag.max(), label="two-mass |a_f / F_g|")
    ax.axvline(strut_min, ls=":", c="C0")
    ax.axvline(null_d, ls=":", c="C1")
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel("normalised magnitude [-]")
    ax.legend()
    save_figure(fig, config.directory, "two_mass_strut")
    return summary


OPTIONS = (
    Option("gearbox_mass", number("kg"), "quarter gearbox mass [kg] (default 50: a quarter "
           "of 10 % of Table 4.1's 2 t)"),
    Option("fuselage_mass", number("kg"), "quarter fuselage mass [kg] (default 450)"),
)

main = make_main(__name__, run, options=OPTIONS, params=(LinearEHAParams, EHAParams))

if __name__ == "__main__":
    raise SystemExit(main())
