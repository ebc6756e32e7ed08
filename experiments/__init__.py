"""experiments: scripts that reproduce the thesis's figures and compare controllers.

Each is ``experiments/<name>.py``, runnable as ``python -m experiments.<name>`` or
``acsr run <name>``, with ``--quick`` and ``--out DIR`` (default ``results/``). It writes
``DIR/<name>/summary.json``, PNG figures and its data. ``acsr list`` shows them all.
Shared plumbing lives in :mod:`experiments._common`; its public names are exported here
(``from experiments import make_main, Option, floats``), for new experiment modules and for
tests.
"""

from acsr import lazy_exports

_EXPORTS = {name: "_common" for name in (
    "ExperimentConfig", "Option", "floats", "names", "number", "integer", "make_main",
    "write_summary", "save_figure", "save_npz", "save_text", "provenance", "deviation",
    "check_record")}
__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
