"""The transfer-function notebook runs top to bottom and is stored without outputs."""

from pathlib import Path

import nbformat
import pytest

NOTEBOOK = (Path(__file__).resolve().parents[1] / "experiments" / "notebooks"
            / "transfer_functions.ipynb")
ROOT = NOTEBOOK.parents[2]


def assert_stored_without_outputs(path: Path) -> None:
    """A notebook in the tree is valid and carries no outputs or execution counts."""
    nb = nbformat.read(path, as_version=4)
    nbformat.validate(nb)
    for cell in nb.cells:
        if cell.cell_type == "code":
            assert cell.outputs == [] and cell.execution_count is None


def execute_notebook(path: Path, timeout: float = 180) -> str:
    """Run a notebook top to bottom from the checkout's root; return its printed text."""
    nbclient = pytest.importorskip("nbclient", reason="nbclient not installed (test extra)")
    from jupyter_client.kernelspec import KernelSpecManager

    if "python3" not in KernelSpecManager().find_kernel_specs():
        pytest.skip("no 'python3' Jupyter kernel installed (pip install ipykernel)")
    nb = nbformat.read(path, as_version=4)
    client = nbclient.NotebookClient(nb, timeout=timeout, kernel_name="python3",
                                     resources={"metadata": {"path": str(ROOT)}})
    client.execute()  # raises CellExecutionError on any failing cell
    errors = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs
              if o.output_type == "error"]
    assert not errors
    return "".join(o.get("text", "") for c in nb.cells if c.cell_type == "code"
                   for o in c.outputs if o.output_type == "stream")


def test_notebook_is_stored_without_outputs():
    assert_stored_without_outputs(NOTEBOOK)


@pytest.mark.slow
def test_notebook_executes():
    text = execute_notebook(NOTEBOOK)
    assert "identity holds" in text
