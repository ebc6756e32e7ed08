"""Appendix B: piezo pump sizing, current demand and temperature rise for five rotorcraft sizes.

Every derived row of the Appendix B table is computed from the rotorcraft inputs
(:func:`acsr.params.appendix_sizes`) and the catalogue stacks (:data:`plants.piezo_pump.
PI_STACKS`) with eq 3.1, 3.3, 3.4, 3.21 and 3.22, and compared with the printed value.
Outputs: ``summary.json``, ``table.csv`` and ``appendix_b.png``.
"""

from __future__ import annotations

import csv
import io
from typing import Any

import numpy as np

from acsr.parallel import parallel_map
from acsr.params import appendix_sizes
from experiments._common import (
    ExperimentConfig,
    deviation,
    make_main,
    pyplot,
    save_figure,
    save_text,
)
from plants.piezo_pump import appendix_b_row, peak_current

__all__ = ["run", "main", "APPENDIX_B_PRINTED"]

#: The printed Appendix B rows, in the table's units, per size (Light 1 ... Heavy).
APPENDIX_B_PRINTED: dict[str, tuple[tuple[float, ...], str, float]] = {
    # key: (values, unit of the printed row, factor printed-unit -> SI)
    "dynamic_load_n": ((7, 10.5, 17.5, 24.5, 35), "kN", 1e3),
    "piston_area_m2": ((0.000467, 0.0007, 0.00117, 0.00163, 0.00233), "m^2", 1.0),
    "rod_area_m2": ((0.000491, 0.000491, 0.000491, 0.000707, 0.000707), "m^2", 1.0),
    "piston_diameter_m": ((34.9, 38.9, 45.9, 54.6, 62.2), "mm", 1e-3),
    "max_flow_m3_s": ((0.0000257, 0.0000385, 0.0000616, 0.0000862, 0.0000924), "m^3/s", 1.0),
    "chamber_area_m2": ((0.000962, 0.00159, 0.00159, 0.00246, 0.00246), "m^2", 1.0),
    "displacement_m": ((66.7, 60.5, 96.8, 87.5, 93.8), "um", 1e-6),
    "free_displacement_m": ((133, 121, 194, 175, 188), "um", 1e-6),
    "target_blocking_force_n": ((28.9, 47.7, 47.7, 73.9, 73.9), "kN", 1e3),
    "current_a": ((6.53, 11.1, 16.3, 26.4, 26.4), "A", 1.0),
    "temperature_rise_k": ((87.5, 113, 113, 140, 140), "K", 1.0),
}


def run(config: ExperimentConfig) -> dict[str, Any]:
    """Compute the Appendix B table and compare it with the printed one."""
    plt = pyplot()
    sizes = appendix_sizes()
    rows = parallel_map(appendix_b_row, sizes, n_jobs=1, progress=config.progress,
                        desc="Appendix B")  # closed-form rows: no worker processes
    deviations: list[dict[str, Any]] = []
    worst = 0.0
    for key, (printed, unit, factor) in APPENDIX_B_PRINTED.items():
        for row, value in zip(rows, printed):
            thesis = value * factor
            rel = abs(row[key] - thesis) / abs(thesis)
            worst = max(worst, rel)
            dev = deviation(f"table.{row['name']}.{key}", row[key], thesis,
                            "computed from the Appendix B inputs; see the row's equation")
            if dev is not None:
                deviations.append(dev)

    # Which voltage does the current row use? eq 3.21 with the amplitude (V/2 = 500 V of a
    # 0-1000 V drive) or with the full 1000 V range.
    printed_current = np.array(APPENDIX_B_PRINTED["current_a"][0])
    caps = np.array([r["stack_capacitance_f"] for r in rows])
    err = {v: float(np.max(np.abs(peak_current(400.0, 1.0, v) * caps / printed_current - 1.0)))
           for v in (500.0, 1000.0)}
    voltage = min(err, key=err.get)

    shortfalls = [f"{r['name']}: {r['stack']} "
                  + ("blocking force %.1f kN < target %.1f kN" %
                     (r["stack_blocking_force_n"] / 1e3, r["target_blocking_force_n"] / 1e3)
                     if not r["stack_meets_blocking_force"] else "")
                  + ("; " if not (r["stack_meets_blocking_force"]
                                  or r["stack_meets_free_displacement"])
                     else "")
                  + ("free displacement %.0f um < required %.0f um" %
                     (r["stack_free_displacement_m"] * 1e6, r["free_displacement_m"] * 1e6)
                     if not r["stack_meets_free_displacement"] else "")
                  for r in rows
                  if not (r["stack_meets_blocking_force"] and r["stack_meets_free_displacement"])]

    out = config.directory
    fh = io.StringIO(newline="")
    w = csv.DictWriter(fh, fieldnames=list(rows[0]))
    w.writeheader()
    w.writerows(rows)
    save_text(out / "table.csv", fh.getvalue())

    names = [r["name"] for r in rows]
    x = np.arange(len(rows))
    fig, axs = plt.subplots(1, 2, figsize=(10, 4))
    axs[0].bar(x, [r["current_a"] for r in rows])
    axs[0].plot(x, printed_current, "kx", label="Appendix B")
    axs[0].set(ylabel="peak amplifier current [A] (eq 3.21)")
    axs[1].bar(x, [r["temperature_rise_k"] for r in rows], color="C3")
    axs[1].plot(x, APPENDIX_B_PRINTED["temperature_rise_k"][0], "kx", label="Appendix B")
    axs[1].set(ylabel="stack temperature rise [K] (eq 3.22)")
    for a in axs:
        a.set_xticks(x, names, rotation=30, ha="right")
        a.grid(True, axis="y", alpha=0.3)
        a.legend()
    fig.suptitle("Appendix B: piezo pump scalability at 400 Hz")
    save_figure(fig, out, "appendix_b")

    heavy = next(r for r in rows if r["name"] == "Heavy")
    return {
        "table": rows,
        "heavy_current_a": heavy["current_a"],
        "deviations": deviations,
        "worst_relative_difference": worst,
        "current_voltage_amplitude_v": voltage,
        "current_voltage_check": {
            "max_relative_error_500v": err[500.0], "max_relative_error_1000v": err[1000.0],
            "conclusion": (f"the current row is eq 3.21 with V = {voltage:g} V, the amplitude "
                           "of the 0-1000 V drive")},
        "catalogue_shortfalls": shortfalls,
        "temperature_note": ("eq 3.22 on the catalogue cylinder (surface pi D L, volume "
                             "pi D^2 L / 4) gives dT = U f D / (4 k): 87.5 K for the 35 mm "
                             "stack; the text's '89 C' for the smallest size is 1.7 % above "
                             "the table's 87.5"),
    }


main = make_main(__name__, run)

if __name__ == "__main__":
    raise SystemExit(main())
