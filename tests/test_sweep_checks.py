"""acsr.sweep: a spec's inputs checked before any run, degree fields, exact unit scaling,
statistics that count the runs that never converged, and ``acsr sweep``'s error line
(issue 14, the audit's defects 1-6). No test here runs a simulation."""

import math

import numpy as np
import pytest

from acsr import sweep
from acsr.cli import main as cli


def _spec(**tables):
    spec = {"sweep": {"name": "chk"}, "scenario": {"frequency_hz": 20.0, "duration_s": 0.6},
            "controllers": {"names": ["hhc"]}}
    for k, v in tables.items():
        spec[k] = {**spec.get(k, {}), **v}
    return spec


# ---------------------------------------------------------------- 1. degree fields
def test_a_degree_field_takes_degrees_and_converts_radians():
    s = sweep.load_spec(_spec(scenario={"phase_error_deg": ["45 deg", "45 rad", 30.0]}))
    q = next(q for q in s.quantities if q.name == "phase_error_deg")
    assert q.unit == "deg"
    assert q.values[0] == 45.0 and q.values[2] == 30.0
    assert q.values[1] == pytest.approx(2578.3100780887044, rel=1e-12)  # 45 rad in deg
    s = sweep.load_spec(_spec(scenario={"phase_error_deg": {
        "distribution": "uniform", "low": "-45 deg", "high": "0.5 rad"}}))
    d = next(q for q in s.quantities if q.name == "phase_error_deg").distribution
    assert d.low == -45.0 and d.high == pytest.approx(math.degrees(0.5), rel=1e-12)
    s = sweep.load_spec(_spec(scenario={"phase_error_deg": "-20 deg"}))
    assert s.scenario["phase_error_deg"] == -20.0
    # a radian field (EHAParams) still takes degrees as radians
    s = sweep.load_spec(_spec(parameters={"free_play_angle": {"values": ["20 deg"]}}))
    assert s.quantities[0].values == (pytest.approx(math.radians(20.0), rel=1e-15),)
    with pytest.raises(ValueError, match=r"unit 'mm' is m, the field is in deg"):
        sweep.load_spec(_spec(scenario={"phase_error_deg": ["4 mm"]}))


# ---------------------------------------------------------------- 2. refused up front
@pytest.mark.parametrize("tables, match", [
    ({"scenario": {"frequency_hz": [20.0, 900.0]}},
     r"scenario\.frequency_hz\[1\] = 900\.0 Hz.*order 5 at up to 4500 Hz.*Nyquist"),
    ({"parameters": {"free_play_angle": {"values": ["-10 deg", "10 deg"]}}},
     r"parameters\.free_play_angle\.values\[0\] = '-10 deg' \(-0\.1745\d+ rad\).*>= 0"),
    ({"parameters": {"bulk_modulus": {"distribution": "uniform", "low": "-500 MPa",
                                      "high": "900 MPa"}}},
     r"parameters\.bulk_modulus\.low = '-500 MPa' \(-500000000\.0 Pa\).*must be > 0"),
    ({"parameters": {"bulk_modulus": {"distribution": "normal", "mean": "-1 MPa",
                                      "std": "100 MPa"}}},
     r"parameters\.bulk_modulus\.mean = '-1 MPa'.*must be > 0"),
    ({"parameters": {"friction": {"fields": ["cylinder.friction_force"], "relative": True,
                                  "values": [1.0, -0.5]}}},
     r"parameters\.friction\.values\[1\] = -0\.5 \(x 550 nominal = -275 for "
     r"cylinder\.friction_force\).*>= 0"),
    ({"scenario": {"frequency_hz": 20.0, "duration_s": 1e9}},
     r"duration_s = 1000000000\.0 s is 2000000000000 samples at 2000 Hz.*GiB.*"
     r"duration_s <= 1342 s"),
    ({"scenario": {"frequency_hz": 20.0, "duration_s": 0.3}},
     r"duration_s = 0\.3 s spans 5\.990 revolutions.*last 10 revolutions.*0\.5008 s"),
    # the window at the lowest frequency of a distribution (its low bound)
    ({"scenario": {"duration_s": 0.6, "frequency_hz": {"distribution": "uniform",
                                                       "low": 10.0, "high": 20.0}}},
     r"scenario\.frequency_hz\.low = 10\.0 Hz.*spans 5\.995 revolutions"),
    # ... and with a rotor-speed run-down
    ({"scenario": {"rotor_speed": {"kind": "ramp", "change": -0.5, "start_s": 0.1,
                                   "duration_s": 0.4}}}, r"spans 8\.995 revolutions"),
    ({"sweep": {"samples": 10**9}, "parameters": {"bulk_modulus": {
        "distribution": "uniform", "low": "500 MPa", "high": "900 MPa"}}},
     r"sweep: 1000000000 runs \(dims controller = 1, sample = 1000000000\) exceed 1000000"),
    ({"scenario": {"gain_error": [1.0, -1.0]}},
     r"controllers\.hhc at scenario\.gain_error\[1\] = -1\.0: .*gain_factor"),
])
def test_inputs_every_run_would_fail_on_are_refused_before_any_run(tables, match, tmp_path):
    with pytest.raises(sweep.SweepSpecError, match=match):
        sweep.load_spec(_spec(**tables))
    out = tmp_path / "o"
    with pytest.raises(ValueError, match=match):
        sweep.run(_spec(**tables), out, n_jobs=1, progress=False, figures=False)
    assert not out.exists()  # nothing started


def test_what_is_left_to_the_runs_still_loads():
    """A normal distribution whose mean is valid (its tails can fail single runs,
    recorded), a plant-level check (motor inertia below the pump gear's: ResonantEHA
    refuses it per run, tests/test_sweep.py) and durations at the window's edge load."""
    sweep.load_spec(_spec(sweep={"samples": 2}, parameters={"bulk_modulus": {
        "distribution": "normal", "mean": "700 MPa", "std": "400 MPa"}}))
    sweep.load_spec(_spec(parameters={"motor.inertia": {"values": ["0.04 kg cm^2"]}}))
    sweep.load_spec(_spec(scenario={"frequency_hz": 20.0, "duration_s": 0.51}))
    with pytest.raises(ValueError, match="spans 9.990"):
        sweep.load_spec(_spec(scenario={"frequency_hz": 20.0, "duration_s": 0.5}))


def test_an_unknown_controller_option_is_refused_with_the_valid_ones():
    with pytest.raises(sweep.SweepSpecError,
                       match=r"controllers\.hhc: unknown option\(s\) \['relaxaton'\] of HHC; "
                             r"valid: \[.*'relaxation'.*\]"):
        sweep.load_spec(_spec(controllers={"names": ["hhc"], "hhc": {"relaxaton": 0.3}}))
    with pytest.raises(ValueError, match=r"controllers\.passive: the passive strut takes no"):
        sweep.load_spec(_spec(controllers={"names": ["passive"], "passive": {"x": 1}}))
    s = sweep.load_spec(_spec(controllers={"names": ["hhc"], "hhc": {"relaxation": 0.3}}))
    assert s.controller_options == {"hhc": {"relaxation": 0.3}}


# ---------------------------------------------------------------- 6. repeats
def test_identical_repeats_and_duplicated_grid_values_are_refused():
    with pytest.raises(ValueError, match=r"sweep\.samples = 2 but nothing is sampled"):
        sweep.load_spec(_spec(sweep={"samples": 2}))
    # noise makes the samples differ (their noise seeds): accepted
    assert sweep.load_spec(_spec(sweep={"samples": 2}, scenario={"noise": 1.0})).samples == 2
    with pytest.raises(ValueError, match=r"scenario\.frequency_hz: 15 and 15\.0 are the same"):
        sweep.load_spec(_spec(scenario={"frequency_hz": [15, 15.0]}))
    with pytest.raises(ValueError, match=r"parameters\.bulk_modulus\.values: '500 MPa' and "
                                         r"500000000\.0 are the same"):
        sweep.load_spec(_spec(parameters={"bulk_modulus": {"values": ["500 MPa", 500e6]}}))


# ---------------------------------------------------------------- 4. exact units
def test_power_of_ten_units_give_the_float_literal_and_select():
    assert sweep.parse_quantity("0.18 mm", "m", "x") == 0.18e-3
    assert sweep.parse_quantity("0.04 kg cm^2", "kg m^2", "x") == 0.04e-4
    assert sweep.parse_quantity("0.3 %", None, "x") == 0.003
    assert sweep.parse_quantity("2.2 ms", "s", "x") == 2.2e-3
    assert sweep.parse_quantity("500 MPa", "Pa", "x") == 500e6
    s = sweep.load_spec(_spec(scenario={"amplitude_m": ["0.18 mm", "0.27 mm"]}))
    ds = sweep.to_dataset(s, {})
    assert list(ds["amplitude_m"].values) == [0.18e-3, 0.27e-3]
    assert ds.sel(amplitude_m=0.18e-3)["completed"].shape == (1, 1)


# ---------------------------------------------------------------- 3. statistics
def _records(conv, att):
    return {i: {"metrics": {"convergence_revolutions": c, "fundamental_attenuation_db": a,
                            "failed": False, "error": ""}, "wall_time_s": 0.1}
            for i, (c, a) in enumerate(zip(conv, att))}


STATS_SPEC = _spec(sweep={"samples": 8, "metrics": ["convergence_revolutions",
                                                    "fundamental_attenuation_db"]},
                   parameters={"bulk_modulus": {"distribution": "uniform",
                                                "low": "500 MPa", "high": "900 MPa"}})


def test_runs_that_never_converged_count_in_the_statistics():
    """7 of 8 runs never converged: the median is inf over n = 8 (was 28 over n = 1),
    n_inf = 7; the finite-only statistics are beside them."""
    s = sweep.load_spec(STATS_SPEC)
    conv = [28.0] + [math.inf] * 7
    att = [20.0, 21.0, 22.5, 19.0, 25.0, 18.0, 23.0, 24.0]
    summ = sweep.summarise(s, sweep.to_dataset(s, _records(conv, att)))
    st = summ["controllers"]["hhc"]["metrics"]["convergence_revolutions"]
    assert st["median"] == math.inf and st["p95"] == math.inf and st["p05"] == 28.0
    assert st["n"] == 8 and st["n_inf"] == 7
    assert st["finite"] == {"median": 28.0, "p05": 28.0, "p95": 28.0, "n": 1}
    assert "never converged" in summ["statistics"]
    # all finite: numpy's percentiles bit for bit (the existing summaries unchanged)
    fa = summ["controllers"]["hhc"]["metrics"]["fundamental_attenuation_db"]
    assert (fa["median"], fa["p05"], fa["p95"], fa["n"], fa["n_inf"]) == (
        float(np.median(att)), float(np.percentile(att, 5)), float(np.percentile(att, 95)),
        8, 0)
    # one inf of 8: the median is the finite order statistics', the p95 inf
    st = sweep.metric_statistics([10.0, 11, 12, 13, 14, 15, 16, math.inf])
    assert st["median"] == float(np.median([10.0, 11, 12, 13, 14, 15, 16, 17]))
    assert st["p95"] == math.inf and st["n_inf"] == 1 and st["n"] == 8
    st = sweep.metric_statistics([math.nan, math.nan])
    assert st["n"] == 0 and math.isnan(st["median"])


def test_the_distribution_figure_shows_the_non_converged_share(tmp_path, monkeypatch):
    s = sweep.load_spec(STATS_SPEC)
    ds = sweep.to_dataset(s, _records([28.0, 30.0] + [math.inf] * 6, [20.0] * 8))
    seen = {}

    def keep(fig, path, atomic_path, plt):
        seen[path.name] = [[t.get_text() for t in ax.get_xticklabels()] for ax in fig.axes]
        plt.close(fig)
        return path

    monkeypatch.setattr(sweep, "_save", keep)
    sweep._figures(s, ds, tmp_path)
    labels = seen["metric_distributions.png"]
    assert labels[0] == ["hhc\n6/8 inf"]  # convergence_revolutions
    assert labels[1] == ["hhc"]           # fundamental_attenuation_db: all finite


# ---------------------------------------------------------------- 5. the command line
@pytest.mark.parametrize("text, match", [
    ('[sweep]\nname = "x"\n[scenario]\nfrequency_hz = [20.0, 900.0]\n',
     "scenario.frequency_hz[1] = 900.0 Hz"),
    ('[controllers]\nnames = ["hhc"]\n[controllers.hhc]\nrelaxaton = 0.3\n',
     "unknown option(s) ['relaxaton'] of HHC; valid: ["),
    ('[sweep]\nname = "x"\nseed = = 3\n', "TOML syntax error"),
])
def test_acsr_sweep_prints_one_error_line_and_exits_2(text, match, tmp_path, capsys):
    spec = tmp_path / "bad.toml"
    spec.write_text(text)
    out = tmp_path / "o"
    assert cli(["sweep", str(spec), "--out", str(out), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("acsr sweep: error: ") and err.count("\n") == 1, err
    assert match in err and "Traceback" not in err
    if "TOML" in match:
        assert str(spec) in err  # the file is named
    assert not out.exists()


def test_acsr_sweep_refuses_a_missing_file_and_bad_jobs(tmp_path, capsys):
    assert cli(["sweep", str(tmp_path / "none.tml"), "--no-progress"]) == 2
    assert "no such file" in capsys.readouterr().err
    spec = tmp_path / "s.toml"
    spec.write_text('[scenario]\nfrequency_hz = 20.0\n')
    assert cli(["sweep", str(spec), "--jobs", "0"]) == 2
    assert capsys.readouterr().err.startswith("acsr sweep: error: --jobs = 0")


def test_cli_interrupt_and_unreachable_scheduler_are_one_line(tmp_path, capsys, monkeypatch):
    """``acsr sweep``: an interrupt is one line and status 130 (the finished runs stay on
    disk: tests/test_sweep.py resumes a killed sweep); a scheduler that cannot be reached
    one line and status 2; any other OSError (e.g. a full disk) keeps its traceback."""
    import argparse

    args = argparse.Namespace(spec=_spec(), out=str(tmp_path / "o"), jobs=None,
                              cluster=None, scheduler=None, no_progress=True,
                              no_figures=True)

    def interrupted(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(sweep, "run", interrupted)
    assert sweep._cli(args) == 130
    assert "interrupted" in capsys.readouterr().err

    def unreachable(*a, **k):
        raise OSError("Timed out trying to connect to tcp://127.0.0.1:1 after 30 s")

    monkeypatch.setattr(sweep, "run", unreachable)
    args.scheduler = "tcp://127.0.0.1:1"
    assert sweep._cli(args) == 2
    err = capsys.readouterr().err
    assert err.startswith("acsr sweep: error: --scheduler tcp://127.0.0.1:1") and \
        len(err.strip().splitlines()) == 1

    def disk_full(*a, **k):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(sweep, "run", disk_full)
    with pytest.raises(OSError, match="No space"):
        sweep._cli(args)


def test_a_nested_parameter_table_is_its_dotted_path():
    """``[parameters.pump.internal_leakage_pos]`` (TOML's nested tables) is the same axis
    as the quoted ``[parameters."pump.internal_leakage_pos"]``."""
    axis = {"values": ["1e-13 m^3/(s Pa)", "2e-13 m^3/(s Pa)"]}
    nested = sweep.load_spec(_spec(parameters={"pump": {"internal_leakage_pos": axis}}))
    quoted = sweep.load_spec(_spec(parameters={"pump.internal_leakage_pos": axis}))
    assert [q.name for q in nested.quantities] == ["pump.internal_leakage_pos"]
    assert nested.quantities == quoted.quantities
    assert nested.run_values(1) == quoted.run_values(1)
