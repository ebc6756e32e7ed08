"""experiments: scripts that reproduce the thesis's figures and compare controllers.

Each is ``experiments/<name>.py``, runnable as ``python -m experiments.<name>`` or
``acsr run <name>``, with ``--quick`` and ``--out DIR`` (default ``results/``). It writes
``DIR/<name>/summary.json``, PNG figures and its data. ``acsr list`` shows them all.
Shared plumbing lives in :mod:`experiments._common`.
"""
