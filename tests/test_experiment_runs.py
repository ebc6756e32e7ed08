"""Experiment plumbing: study options, --params, bad arguments before the run, a summary
that belongs to its run (complete flag, provenance), interrupted and killed runs."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
import types

import pytest

import experiments as _common  # the public plumbing (experiments.__all__)
from acsr import pyplot
from acsr.params import EHAParams, PiezoPumpParams, save_toml
from experiments import Option, floats, names, number


def _module(run, **make_kw):
    """A throwaway experiment module ``fake_study`` built by make_main."""
    mod = types.ModuleType("fake_study", "A fake study: first docstring line.")
    sys.modules["fake_study"] = mod
    mod.main = _common.make_main("fake_study", run, **make_kw)
    return mod


OPTIONS = (Option("frequencies", floats("Hz"), "frequencies [Hz] (default 20)"),
           Option("controllers", names(("fxlms", "hhc", "qp")), "controllers"),
           Option("phase_error_deg", number("deg", "finite"), "phase error [deg]"))


def _read(tmp_path):
    return json.loads((tmp_path / "fake_study" / "summary.json").read_text())


def test_options_params_and_provenance(tmp_path):
    seen = {}

    def run(config):
        seen["config"] = config
        fig = pyplot().figure()
        _common.save_figure(fig, config.directory, "fig")
        return {"f": list(config.opt("frequencies", (20.0,)))}

    mod = _module(run, options=OPTIONS, params=EHAParams)
    preset = save_toml(EHAParams.table_5_2(), tmp_path / "p.toml")
    argv = ["--out", str(tmp_path), "--seed", "7", "--frequencies", "15,20,25",
            "--controllers", "fxlms,qp", "--phase-error-deg", "-36", "--params", str(preset),
            "--no-progress"]
    assert mod.main(argv) == 0
    cfg = seen["config"]
    assert cfg.options == {"frequencies": (15.0, 20.0, 25.0), "controllers": ("fxlms", "qp"),
                           "phase_error_deg": -36.0}
    assert cfg.params == EHAParams.table_5_2() and cfg.seed == 7
    s = _read(tmp_path)
    assert s["complete"] is True and s["f"] == [15.0, 20.0, 25.0]
    p = s["provenance"]
    assert p["seed"] == 7 and p["options"]["controllers"] == ["fxlms", "qp"]
    assert p["command"].endswith("--phase-error-deg -36 --params " + str(preset)
                                 + " --no-progress")
    assert p["params_file"] == str(preset) and p["params"]["strut_stiffness"] == 14.6e6
    import acsr

    assert p["acsr_version"] == acsr.__version__
    git = subprocess.run(["git", "-C", os.path.dirname(os.path.abspath(__file__)), "rev-parse",
                          "HEAD"],
                         capture_output=True, text=True, check=False)
    if git.returncode == 0:
        assert p["git_commit"] == git.stdout.strip()
    assert p["files"] == ["fig.png"]
    # atomic writes leave no temporary files behind
    assert sorted(x.name for x in (tmp_path / "fake_study").iterdir()) == ["fig.png",
                                                                         "summary.json"]
    # defaults: None means "the study's own"
    assert mod.main(["--out", str(tmp_path), "--no-progress"]) == 0
    assert _read(tmp_path)["f"] == [20.0]


@pytest.mark.parametrize("argv, message", [
    (["--seed", "-5"], "must be >= 0"),
    (["--seed", "1.5"], "--seed"),
    (["--out", ""], "--out"),
    (["--frequencies", "15,abc"], "--frequencies"),
    (["--frequencies", "-15"], "--frequencies"),
    (["--frequencies", "-15,20"], "must be > 0"),
    (["--controllers", "fxlms,lms"], "--controllers"),
    (["--controllers", "fxlms,fxlms"], "a name is repeated"),
    (["--frequencies", "15,,20"], "no empty item"),
    (["--frequencies", "15,15.0"], "a value is repeated"),
    (["--phase-error-deg", "nan"], "--phase-error-deg"),
    (["--jobs", "0"], "--jobs"),
])
def test_bad_arguments_stop_before_the_run(tmp_path, capsys, argv, message):
    ran = []
    mod = _module(lambda config: ran.append(1) or {}, options=OPTIONS)
    out = [] if "--out" in argv else ["--out", str(tmp_path)]
    with pytest.raises(SystemExit) as exc:
        mod.main(out + argv)
    assert exc.value.code == 2 and not ran
    assert message in capsys.readouterr().err
    assert not (tmp_path / "fake_study" / "summary.json").exists()


@pytest.mark.parametrize("study, argv, message", [
    ("compare_controllers", ["--frequencies", "15,1e6"], "order 5 (5e+06 Hz) is at or above"),
    ("compare_controllers", ["--duration", "0.2"], "shorter than the 10 revolutions"),
    ("compare_controllers", ["--frequencies", "15", "--duration", "0.6"],
     "(0.6667 s at 15 Hz)"),
    ("compare_controllers", ["--duration", "1e9"], "more than the 1e+08"),
    ("robustness", ["--phase-errors-deg", "10,20"], "must include 0 deg"),
    ("robustness", ["--frequency", "250"], "--frequency: 250 Hz"),
    ("manual_search", ["--frequencies", "999"], "at most 200 Hz"),
    ("passive_response", ["--rejected-frequencies", "300"], "--rejected-frequencies: 300 Hz"),
])
def test_options_no_run_could_make_stop_before_the_run(tmp_path, capsys, study, argv,
                                                        message):
    """The studies' own checks (make_main's ``check``): a usage error naming the option,
    value and unit, nothing written."""
    import importlib

    mod = importlib.import_module(f"experiments.{study}")
    with pytest.raises(SystemExit) as exc:
        mod.main(["--quick", "--out", str(tmp_path)] + argv)
    assert exc.value.code == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / study).exists()


def test_check_record_accepts_what_runs():
    _common.check_record([15.0, 20.0, 199.0], 0.7, 2000.0)  # 10.5 revolutions at 15 Hz
    _common.check_record([20.0], None, 2000.0)


def test_bad_out_and_params_found_before_the_run(tmp_path, capsys):
    ran = []
    mod = _module(lambda config: ran.append(1) or {}, params=EHAParams)
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    with pytest.raises(SystemExit):
        mod.main(["--out", str(blocker)])
    assert "cannot write" in capsys.readouterr().err
    piezo = save_toml(PiezoPumpParams.table_3_1(), tmp_path / "piezo.toml")
    with pytest.raises(SystemExit):
        mod.main(["--out", str(tmp_path), "--params", str(piezo)])
    assert "PiezoPumpParams preset" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        mod.main(["--out", str(tmp_path), "--params", str(tmp_path / "missing.toml")])
    assert "missing.toml" in capsys.readouterr().err
    no_params = _module(lambda config: ran.append(1) or {})
    with pytest.raises(SystemExit):
        no_params.main(["--out", str(tmp_path), "--params", str(piezo)])
    assert "takes no parameter preset" in capsys.readouterr().err
    assert not ran


def test_an_interrupted_rerun_leaves_no_stale_complete_summary(tmp_path):
    d = tmp_path / "fake_study"
    d.mkdir()
    (d / "summary.json").write_text(json.dumps({"complete": True, "x": 1}))

    def run(config):
        raise KeyboardInterrupt

    assert _module(run).main(["--out", str(tmp_path)]) == 130
    s = _read(tmp_path)
    assert s["complete"] is False and "x" not in s

    def broken(config):
        raise RuntimeError("bug in the study")

    (d / "summary.json").write_text(json.dumps({"complete": True, "x": 1}))
    with pytest.raises(RuntimeError):
        _module(broken).main(["--out", str(tmp_path)])
    assert _read(tmp_path)["complete"] is False


def test_cli_help_shows_the_study_options(capsys):
    from acsr import cli

    with pytest.raises(SystemExit) as exc:
        cli.main(["run", "compare_controllers", "--help"])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    for flag in ("--frequencies", "--controllers", "--duration", "--params", "--seed"):
        assert flag in out
    assert out.startswith("usage: acsr run compare_controllers")
    # every experiment's help renders (a '%' in an option's help once broke argparse)
    import importlib

    for name in cli.list_experiments():
        with pytest.raises(SystemExit) as exc:
            importlib.import_module(f"experiments.{name}").main(["--help"])
        assert exc.value.code == 0, name
    capsys.readouterr()
    with pytest.raises(SystemExit) as exc:
        cli.main(["run", "faults", "--help"])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    for flag in ("--phase-error-deg", "--frequencies", "--controllers", "--faults",
                 "--params"):
        assert flag in out
    mod = _module(lambda config: {}, options=(Option("x", number("%"), "a 10 % share"),))
    with pytest.raises(SystemExit):
        mod.main(["--help"])
    assert "a 10 % share" in capsys.readouterr().out


@pytest.mark.slow
def test_killed_experiment_shuts_its_workers_down(tmp_path):
    """A real experiment with two worker processes, SIGTERM while they run: exit status
    130, the summary says incomplete (the stale one of an earlier run is gone), and no
    worker survives."""
    from tests._proc import gone, loky_workers, wait_for

    d = tmp_path / "rotor_speed"
    d.mkdir()
    (d / "summary.json").write_text(json.dumps({"complete": True, "stale": True}))
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    proc = subprocess.Popen([sys.executable, "-m", "experiments.rotor_speed", "--quick",
                             "--jobs", "2", "--out", str(tmp_path), "--no-progress"], cwd=root)
    try:
        assert wait_for(lambda: len(loky_workers(proc.pid)) == 2, 180), "no workers"
        workers = loky_workers(proc.pid)
        time.sleep(1.0)
        assert proc.poll() is None, "finished before it could be killed"
        os.kill(proc.pid, signal.SIGTERM)
        assert proc.wait(timeout=60) == 130
        assert wait_for(lambda: gone(workers), 30), "workers left behind"
        s = json.loads((d / "summary.json").read_text())
        assert s["complete"] is False and "stale" not in s
        assert not [p for p in d.iterdir() if p.name.startswith(".")]  # no temporary files
    finally:
        if proc.poll() is None:
            proc.kill()


def test_controller_and_airframe_studies_take_a_device_preset():
    """The studies that run a plant of their own take ``--params`` (an EHAParams device);
    faults' runs are built on it (``plants.default_plant(params=...)``)."""
    import dataclasses
    import importlib

    from plants import default_plant

    for study in ("compare_controllers", "robustness", "manual_search", "passive_response",
                  "rotor_speed", "faults", "airframe_passive", "airframe_control",
                  "airframe_failure"):
        mod = importlib.import_module(f"experiments.{study}")
        assert EHAParams in mod.main.params_types, study
    from acsr.params import LinearEHAParams
    from experiments import two_mass_strut

    assert set(two_mass_strut.main.params_types) == {EHAParams, LinearEHAParams}
    p = EHAParams.table_5_2()
    p = dataclasses.replace(p, hydraulics=dataclasses.replace(p.hydraulics,
                                                              bulk_modulus=600e6))
    plant = default_plant(20.0, params=p)
    assert plant.controller_info_data()["secondary_path"] is not None
    assert plant._plant.params == p
    assert default_plant(20.0)._plant.params.hydraulics.bulk_modulus == 700e6
