"""experiments/notebooks/controller_design.ipynb runs top to bottom, stored without outputs."""

import re
from pathlib import Path

import pytest

from tests.test_notebook import assert_stored_without_outputs, execute_notebook

NOTEBOOK = (Path(__file__).resolve().parents[1] / "experiments" / "notebooks"
            / "controller_design.ipynb")


def test_notebook_is_stored_without_outputs():
    assert_stored_without_outputs(NOTEBOOK)


@pytest.mark.slow
def test_notebook_executes():
    text = execute_notebook(NOTEBOOK, timeout=300)
    # the phase margin of each loop brackets the grid point where its factor reaches 1
    for name in ("hhc", "fxlms"):
        m = re.search(rf"{name}: phase margin ([\d.]+) deg; factor < 1 for \|D\| <= (\d+) deg",
                      text)
        assert m, text
        pm, grid = float(m.group(1)), float(m.group(2))
        assert grid <= pm < grid + 5.0
    assert "closed-loop poles" in text and "step-size bound" in text
