"""The ``acsr`` command and the experiment plumbing."""

import json
import subprocess
import sys

import pytest

from acsr import cli
from experiments import _common


def test_list_reads_docstrings_without_importing(capsys):
    assert cli.main(["list"]) == 0
    out = capsys.readouterr().out
    names = cli.list_experiments()
    assert names, "no experiments found"
    for name, desc in names.items():
        assert name in out
        assert desc, f"experiment {name} has no one-line docstring"


def test_run_unknown_experiment_is_a_clear_error(capsys):
    with pytest.raises(SystemExit):
        cli.main(["run", "no_such_experiment"])
    assert "unknown experiment" in capsys.readouterr().err


def test_console_script_entry_point():
    proc = subprocess.run([sys.executable, "-m", "acsr.cli", "list"], capture_output=True,
                          text=True, check=True)
    assert proc.stdout.strip()


def test_summary_json_rejects_nothing_silently(tmp_path):
    path = _common.write_summary(tmp_path, {"a": 1.0, "b": float("nan"), "c": [1, 2]})
    data = json.loads(path.read_text())
    assert data == {"a": 1.0, "b": None, "c": [1, 2]}


def test_deviation_threshold():
    assert _common.deviation("k", 1.04, 1.0, "r") is None
    dev = _common.deviation("k", 1.2, 1.0, "because")
    assert dev["relative_difference"] == pytest.approx(0.2) and dev["reason"] == "because"
