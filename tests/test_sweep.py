"""acsr.sweep: declarative closed-loop sweeps (issue 14, section 2)."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from acsr import sweep
from acsr.cli import main as cli

ROOT = Path(__file__).resolve().parents[1]

# the issue's example, verbatim ("at least this must run as written")
ISSUE_SPEC = """\
[sweep]
name = "bar_sweep"
seed = 3
samples = 4
[plant]
preset = "proof_of_concept"
[parameters.bulk_modulus]
distribution = "uniform"
low = "500 MPa"
high = "900 MPa"
[scenario]
frequency_hz = [18.0, 20.0]
duration_s = 1.5
[controllers]
names = ["hhc"]
"""

NUMERIC = ("fundamental_attenuation_db", "peak_torque_nm", "rms_torque_nm",
           "rms_ratio_vs_passive")


@pytest.fixture(scope="module")
def issue_local(tmp_path_factory):
    d = tmp_path_factory.mktemp("issue")
    spec = d / "spec.toml"
    spec.write_text(ISSUE_SPEC)
    out = d / "out"
    assert cli(["sweep", str(spec), "--out", str(out), "--jobs", "1", "--no-progress"]) == 0
    return spec, out


def test_issue_spec_runs_as_written(issue_local):
    spec, out = issue_local
    ds = sweep.load_dataset(out / "bar_sweep.nc")
    assert dict(ds.sizes) == {"controller": 1, "frequency_hz": 2, "sample": 4}
    assert list(ds["frequency_hz"].values) == [18.0, 20.0]
    assert ds["frequency_hz"].attrs["units"] == "Hz"
    b = ds["bulk_modulus"]
    assert b.dims == ("sample",) and b.attrs["units"] == "Pa"
    assert np.all((b.values >= 500e6) & (b.values <= 900e6)) and np.ptp(b.values) > 0
    # the draws are the seeded generator's, in spec order
    np.testing.assert_array_equal(b.values, np.random.default_rng(3).uniform(500e6, 900e6, 4))
    assert json.loads(ds.attrs["spec_json"]) == sweep.load_spec(spec).raw
    assert ds["fundamental_attenuation_db"].attrs["units"] == "dB"
    assert int(ds["completed"].sum()) == 8 and int(ds["failed"].sum()) == 0
    for m in NUMERIC:
        assert np.all(np.isfinite(ds[m].values)), m
    # HHC attenuates the fundamental on every plant sample
    assert float(ds["fundamental_attenuation_db"].min()) > 10.0
    import pandas as pd

    table = pd.read_csv(out / "bar_sweep.csv")
    assert len(table) == 8 and {"controller", "frequency_hz", "sample", "bulk_modulus",
                                "fundamental_attenuation_db", "error"} <= set(table.columns)
    for name in ("metric_distributions", "target_fraction", "sensitivity"):
        assert (out / f"{name}.png").stat().st_size > 5000
    s = json.loads((out / "summary.json").read_text())
    assert s["kind"] == "sweep" and s["n_runs"] == 8
    assert s["controllers"]["hhc"]["metrics"]["fundamental_attenuation_db"]["median"] == \
        pytest.approx(float(np.median(ds["fundamental_attenuation_db"].values)), rel=1e-12)
    assert s["provenance"]["seed"] == 3 and isinstance(s["provenance"]["command"], str)
    assert len(list((out / "runs").glob("*.json"))) == 8


@pytest.mark.slow
def test_local_cluster_equals_the_local_run(issue_local, tmp_path):
    """The same spec on a real distributed.LocalCluster (2 worker processes, 1 thread
    each): every metric equal to the local run's."""
    spec, out = issue_local
    out2 = tmp_path / "cluster"
    assert cli(["sweep", str(spec), "--out", str(out2), "--cluster", "local", "--jobs", "2",
                "--no-progress"]) == 0
    a, b = sweep.load_dataset(out), sweep.load_dataset(out2)
    s = json.loads((out2 / "summary.json").read_text())
    assert s["execution"]["backend"] == "dask LocalCluster"
    assert s["execution"]["runs_computed"] == 8
    for name in sweep.load_spec(spec).metrics:
        np.testing.assert_array_equal(a[name].values, b[name].values, err_msg=name)
    np.testing.assert_array_equal(a["bulk_modulus"].values, b["bulk_modulus"].values)
    assert (a["error"].values == b["error"].values).all()


KILL_SPEC = """\
[sweep]
name = "resume"
seed = 1
samples = 5
[parameters.bulk_modulus]
distribution = "uniform"
low = "600 MPa"
high = "800 MPa"
[scenario]
frequency_hz = [20.0, 22.0]
duration_s = 0.6
[controllers]
names = ["hhc"]
"""


@pytest.mark.slow
def test_a_killed_sweep_resumes_without_losing_or_repeating_runs(tmp_path):
    """A real sweep process is killed (SIGKILL, no clean-up) after some runs finished;
    the restart reuses exactly those (their files untouched) and computes the rest."""
    spec = tmp_path / "spec.toml"
    spec.write_text(KILL_SPEC)
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "acsr.cli", "sweep", str(spec), "--out", str(out), "--jobs",
           "1", "--no-progress", "--no-figures"]
    env = {**os.environ, "MPLBACKEND": "Agg"}
    proc = subprocess.Popen(cmd, cwd=ROOT, env=env, start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    runs = out / "runs"
    deadline = time.monotonic() + 600
    try:
        while time.monotonic() < deadline and proc.poll() is None:
            if runs.is_dir() and len(list(runs.glob("[0-9]*.json"))) >= 3:
                break
            time.sleep(0.01)
        assert proc.poll() is None, "the sweep ended before it could be killed"
        os.killpg(proc.pid, signal.SIGKILL)  # the process group this test started
    finally:
        proc.wait(timeout=60)
    before = {p.name: p.read_bytes() for p in runs.glob("[0-9]*.json")}
    n_runs = 10
    assert 3 <= len(before) < n_runs
    assert not (out / "resume.nc").exists()
    done = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=900,
                          check=False)
    assert done.returncode == 0, done.stderr[-2000:]
    after = {p.name: p.read_bytes() for p in runs.glob("*.json")}
    # none lost, and no temporary file of a write the kill interrupted is left
    assert sorted(after) == [f"{i:06d}.json" for i in range(n_runs)]
    for name, data in before.items():
        assert after[name] == data, name  # not recomputed (pid and wall time included)
    s = json.loads((out / "summary.json").read_text())
    assert s["execution"]["runs_reused"] == len(before)
    assert s["execution"]["runs_computed"] == n_runs - len(before)
    ds = sweep.load_dataset(out)
    assert int(ds["completed"].sum()) == n_runs and int(ds["failed"].sum()) == 0
    # a third invocation computes nothing
    again = sweep.run(spec, out, n_jobs=1, progress=False, figures=False)
    assert again.n_computed == 0 and again.n_reused == n_runs


def test_a_failing_run_is_recorded_and_the_sweep_goes_on(tmp_path):
    """A motor inertia below the pump-gear inertia cannot be built (ResonantEHA raises):
    that run records the error, the others complete."""
    spec = {"sweep": {"name": "fails", "seed": 0},
            "parameters": {"motor.inertia": {"values": ["1.4 kg cm^2", "0.04 kg cm^2"]}},
            "scenario": {"frequency_hz": 20.0, "duration_s": 0.6},
            "controllers": {"names": ["hhc"]}}
    res = sweep.run(spec, tmp_path / "o", n_jobs=1, progress=False, figures=False)
    ds = res.dataset
    assert dict(ds.sizes) == {"controller": 1, "motor.inertia": 2, "sample": 1}
    np.testing.assert_allclose(ds["motor.inertia"].values, [1.4e-4, 4e-6])
    failed = ds["failed"].values.ravel()
    assert list(failed) == [0, 1] and res.n_failed == 1
    err = str(ds["error"].values.ravel()[1])
    assert err.startswith("ValueError") and "gear_inertia" in err
    assert np.isnan(ds["fundamental_attenuation_db"].values.ravel()[1])
    assert np.isfinite(ds["fundamental_attenuation_db"].values.ravel()[0])
    assert json.loads((tmp_path / "o" / "summary.json").read_text())["n_failed"] == 1


@pytest.mark.parametrize("patch, match", [
    ({"parameters": {"bulk_modulus": {"distribution": "uniform", "low": "500 mm",
                                      "high": "900 MPa"}}}, "unit 'mm' is m"),
    ({"parameters": {"bulk_modulus": {"distribution": "uniform", "low": "900 MPa",
                                      "high": "500 MPa"}}}, "must be below high"),
    ({"parameters": {"bulk_modulus": {"distribution": "gamma", "low": 1, "high": 2}}},
     "distribution"),
    ({"parameters": {"bulk_modulu": {"values": [1e9]}}}, "no EHAParams field"),
    ({"parameters": {"bulk_modulus": {"values": ["7 furlongs"]}}}, "unknown unit"),
    ({"scenario": {"frequency_hz": [20.0], "speed": 1}}, "scenario.speed"),
    ({"controllers": {"names": ["lqr"]}}, "lqr"),
    ({"controllers": {"names": ["hhc"], "hhc": {"relaxation": 3.0}}}, "relaxation"),
    ({"sweep": {"samples": 0}}, "samples"),
])
def test_bad_specs_are_refused_before_any_run(patch, match):
    spec = {"sweep": {"name": "x"}, "scenario": {"frequency_hz": [20.0]},
            "controllers": {"names": ["hhc"]}}
    for k, v in patch.items():
        spec[k] = {**spec.get(k, {}), **v}
    with pytest.raises(ValueError, match=match):
        sweep.load_spec(spec)


def test_quantities_and_a_different_spec_in_the_same_folder(tmp_path):
    assert sweep.parse_quantity("500 MPa", "Pa", "x") == 500e6
    assert sweep.parse_quantity("20 deg", "rad", "x") == pytest.approx(np.pi / 9)
    assert sweep.parse_quantity("1.52 cm^3/rev", "m^3/rad", "x") == pytest.approx(
        1.52e-6 / (2 * np.pi))
    assert sweep.parse_quantity("50 %", None, "x") == 0.5
    a = {"sweep": {"name": "a"}, "scenario": {"frequency_hz": 20.0, "duration_s": 0.6},
         "controllers": {"names": ["passive"]}}
    sweep.run(a, tmp_path, n_jobs=1, progress=False, figures=False)
    b = {**a, "scenario": {"frequency_hz": 21.0, "duration_s": 0.6}}
    with pytest.raises(ValueError, match="another spec"):
        sweep.run(b, tmp_path, n_jobs=1, progress=False, figures=False)


def test_shipped_robustness_spec_parses():
    """experiments/sweeps/robustness_mc.toml: FxLMS / HHC / QP over bulk modulus
    500-900 MPa, free play 10-30 deg, friction +-50 %, leakage x0.3-3, phase error
    +-45 deg at 15 / 20 / 25 Hz."""
    s = sweep.load_spec(ROOT / "experiments" / "sweeps" / "robustness_mc.toml")
    assert s.controllers == ("fxlms", "hhc", "qp")
    q = {x.name: x for x in s.quantities}
    assert q["frequency_hz"].values == (15.0, 20.0, 25.0)
    assert (q["bulk_modulus"].distribution.low, q["bulk_modulus"].distribution.high) == (
        500e6, 900e6)
    assert q["free_play_angle"].distribution.high == pytest.approx(np.radians(30))
    assert q["friction"].relative and q["friction"].distribution.low == 0.5
    assert q["leakage"].distribution.kind == "log-uniform"
    assert (q["leakage"].distribution.low, q["leakage"].distribution.high) == (0.3, 3.0)
    assert q["phase_error_deg"].distribution.high == 45.0
    # one sample's plant carries the draws; the controller sees the nominal model
    v = s.run_values(0)
    p = sweep._true_plant(s, v)
    nom = sweep._nominal_plant(s)
    assert p.params.hydraulics.bulk_modulus == v["bulk_modulus"]
    assert p.params.cylinder.friction_force == pytest.approx(
        nom.params.cylinder.friction_force * v["friction"])
    assert p.params.pump.external_leakage == pytest.approx(
        nom.params.pump.external_leakage * v["leakage"])


def test_a_params_file_is_the_nominal_plant(tmp_path):
    """plant.params: an EHAParams preset saved with acsr.params.save_toml (relative to
    the spec file) replaces the preset's parameters; the parameter axes vary around it."""
    import dataclasses

    from acsr.params import EHAParams, save_toml

    base = EHAParams.table_5_2()
    p = dataclasses.replace(base, hydraulics=dataclasses.replace(base.hydraulics,
                                                                 bulk_modulus=650e6))
    save_toml(p, tmp_path / "plant.toml")
    spec = tmp_path / "spec.toml"
    spec.write_text('[plant]\nparams = "plant.toml"\n[parameters.friction]\n'
                    'fields = ["cylinder.friction_force"]\nrelative = true\nvalues = [2.0]\n'
                    '[scenario]\nfrequency_hz = 20.0\n[controllers]\nnames = ["hhc"]\n')
    s = sweep.load_spec(spec)
    nominal = sweep._nominal_plant(s)
    assert nominal.params.hydraulics.bulk_modulus == 650e6
    true = sweep._true_plant(s, s.run_values(0))
    assert true.params.cylinder.friction_force == 2.0 * base.cylinder.friction_force
    assert true.params.hydraulics.bulk_modulus == 650e6
