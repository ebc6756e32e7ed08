"""experiments/notebooks/controller_design.ipynb runs top to bottom, stored without outputs."""

import re
from pathlib import Path

import nbformat
import pytest

NOTEBOOK = (Path(__file__).resolve().parents[1] / "experiments" / "notebooks"
            / "controller_design.ipynb")
ROOT = NOTEBOOK.parents[2]


def test_notebook_is_stored_without_outputs():
    nb = nbformat.read(NOTEBOOK, as_version=4)
    nbformat.validate(nb)
    for cell in nb.cells:
        if cell.cell_type == "code":
            assert cell.outputs == [] and cell.execution_count is None


@pytest.mark.slow
def test_notebook_executes():
    nbclient = pytest.importorskip("nbclient", reason="nbclient not installed (test extra)")
    from jupyter_client.kernelspec import KernelSpecManager

    if "python3" not in KernelSpecManager().find_kernel_specs():
        pytest.skip("no 'python3' Jupyter kernel installed (pip install ipykernel)")
    nb = nbformat.read(NOTEBOOK, as_version=4)
    client = nbclient.NotebookClient(nb, timeout=300, kernel_name="python3",
                                     resources={"metadata": {"path": str(ROOT)}})
    client.execute()
    text = "".join(o.get("text", "") for c in nb.cells if c.cell_type == "code"
                   for o in c.outputs if o.output_type == "stream")
    # the phase margin of each loop brackets the grid point where its factor reaches 1
    for name in ("hhc", "fxlms"):
        m = re.search(rf"{name}: phase margin ([\d.]+) deg; factor < 1 for \|D\| <= (\d+) deg",
                      text)
        assert m, text
        pm, grid = float(m.group(1)), float(m.group(2))
        assert grid <= pm < grid + 5.0
    assert "closed-loop poles" in text and "step-size bound" in text
