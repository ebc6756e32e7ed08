"""Result.to_csv / to_dataframe / to_xarray and Result.mean of single-channel signals."""

from __future__ import annotations

import csv
import math

import numpy as np
import pytest

from acsr import Result


def _result(rng) -> Result:
    n = 400  # 20 Hz, 2 kHz: 4 revolutions
    t = np.arange(1, n + 1) / 2000.0
    phase = 2 * math.pi * 20.0 * t
    return Result(t, {"F_net": 3.0 + np.sin(phase) + 1e-3 * rng.standard_normal(n),
                      "command": np.full((n, 1), -1.0) + 0.1 * np.sin(phase)[:, None],
                      "measurement": rng.standard_normal((n, 2)),
                      "rotor_phase": phase},
                  {"scenario": {"frequency_hz": 20.0}, "units": {"F_net": "N"}},
                  diagnostics_time=t[::100], diagnostics={"mu": np.arange(4.0)})


def test_mean_of_a_single_channel_signal_is_a_float(rng):
    r = _result(rng)
    m = r.mean("command", 3)
    assert isinstance(m, float) and m == pytest.approx(-1.0, abs=1e-12)
    assert isinstance(r.mean("F_net", 3), float)
    assert r.mean("F_net", 3) == pytest.approx(3.0, abs=1e-3)
    two = r.mean("measurement", 3)
    assert isinstance(two, np.ndarray) and two.shape == (2,)


def test_csv_round_trip_is_exact_and_atomic(tmp_path, rng):
    r = _result(rng)
    path = r.to_csv(tmp_path / "run.txt")  # the name given is kept
    assert path == tmp_path / "run.txt"
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    assert rows[0] == ["time", "F_net", "command[0]", "measurement[0]", "measurement[1]",
                       "rotor_phase"]
    data = np.array(rows[1:], dtype=float)
    assert data.shape == (400, 6)
    np.testing.assert_array_equal(data[:, 0], r.time)
    np.testing.assert_array_equal(data[:, 1], r["F_net"])
    np.testing.assert_array_equal(data[:, 3:5], r["measurement"])
    # a failing export leaves the earlier file whole and no temporary file behind
    good = path.read_bytes()
    bad = Result(r.time, {"x": np.array([object()] * 400)})
    with pytest.raises(ValueError, match="dtype object"):
        bad.to_csv(path)
    assert path.read_bytes() == good
    assert [p.name for p in tmp_path.iterdir()] == ["run.txt"]


def test_dataframe_and_xarray(rng):
    r = _result(rng)
    df = r.to_dataframe()
    assert list(df.columns) == ["F_net", "command[0]", "measurement[0]", "measurement[1]",
                                "rotor_phase"]
    np.testing.assert_array_equal(df.index.to_numpy(), r.time)
    np.testing.assert_array_equal(df["measurement[1]"].to_numpy(), r["measurement"][:, 1])
    assert df.attrs["units"]["F_net"] == "N" and df.attrs["units"]["command"] == "N m"
    ds = r.to_xarray()
    assert ds["measurement"].dims == ("time", "measurement_channel")
    np.testing.assert_array_equal(ds["F_net"].to_numpy(), r["F_net"])
    assert ds["F_net"].attrs["units"] == "N" and ds["time"].attrs["units"] == "s"
    np.testing.assert_array_equal(ds["diag_mu"].to_numpy(), np.arange(4.0))
    import json

    assert json.loads(ds.attrs["metadata_json"])["scenario"]["frequency_hz"] == 20.0


def test_simulated_results_carry_every_plant_signals_unit():
    """The plants publish ``output_units`` and the loop records them: every recorded
    signal of a simulated Result has its unit in ``units()`` and in the xarray attributes
    (the measurement's too, when its sensors share one)."""
    from acsr import Scenario, simulate
    from acsr.loop import run_open_loop
    from plants import GearboxAirframe, LinearPlant, ResonantEHA, SingleDOF, hub_load_scenario

    runs = [simulate(LinearPlant(SingleDOF.table_6_1()), None, Scenario(duration_s=0.05)),
            simulate(ResonantEHA.proof_of_concept(), None, Scenario(duration_s=0.02))]
    af = GearboxAirframe.aw101_scale("linear")
    runs.append(run_open_loop(af, hub_load_scenario(af.hub_loads_aw101((1,)), (1,),
                                                    duration_s=0.01), sample_rate_hz=2000.0))
    for r in runs:
        units = r.units()
        assert set(r.signals) <= set(units), set(r.signals) - set(units)
        ds = r.to_xarray()
        for name in r.signals:
            assert ds[name].attrs["units"] == units[name]
    assert runs[0].units()["F_net"] == "N" and runs[1].units()["P_acc"] == "Pa"
    assert runs[1].units()["measurement"] == "N"
    assert runs[2].units()["a_1"] == "m/s^2" and runs[2].units()["power_4"] == "W"
    assert runs[2].units()["measurement"] == "m/s^2"
