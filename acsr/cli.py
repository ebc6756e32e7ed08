"""The ``acsr`` command: ``acsr list``, ``acsr run NAME [options]``,
``acsr sweep SPEC.toml --out DIR`` (:mod:`acsr.sweep`) and ``acsr report RESULTS...
--out report.html`` (:mod:`acsr.report`).

``acsr run NAME --help`` shows the experiment's own options (``--quick``, ``--out``,
``--seed``, ``--jobs``, ``--params FILE.toml`` and the study's, e.g. ``--frequencies``);
everything after ``NAME`` goes to the experiment.
"""

from __future__ import annotations

import argparse
import ast
import importlib
import pkgutil
import sys
from pathlib import Path
from typing import Sequence

__all__ = ["main", "list_experiments"]


def list_experiments() -> dict[str, str]:
    """Experiment name -> one-line description (read from the module docstring, so
    listing imports nothing heavy)."""
    import experiments

    out: dict[str, str] = {}
    for mod in pkgutil.iter_modules(experiments.__path__):
        if mod.name.startswith("_") or mod.ispkg:
            continue
        path = Path(experiments.__path__[0]) / f"{mod.name}.py"
        doc = ast.get_docstring(ast.parse(path.read_text())) or ""
        out[mod.name] = doc.strip().splitlines()[0] if doc.strip() else ""
    return dict(sorted(out.items()))


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="acsr", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    sub.add_parser("list", help="list experiments")
    run = sub.add_parser("run", help="run an experiment (acsr run NAME --help: its options)",
                         add_help=False)
    run.add_argument("name")
    run.add_argument("rest", nargs=argparse.REMAINDER)
    sub.add_parser("precompile", help="compile the numba kernels into the cache "
                   "(acsr precompile --help)", add_help=False)
    from acsr import report as _report
    from acsr import sweep as _sweep

    _sweep.add_subcommand(sub)
    _report.add_subcommand(sub)
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] == ["precompile"]:  # its own options (acsr.precompile.main)
        from acsr import precompile

        return precompile.main(argv[1:])
    args = parser.parse_args(argv)
    if args.command in ("sweep", "report"):
        return int(args.handler(args) or 0)
    if args.command == "list":
        for name, desc in list_experiments().items():
            print(f"{name:28s} {desc}")
        return 0
    known = list_experiments()
    if args.name not in known:
        parser.error(f"unknown experiment {args.name!r}; one of: {', '.join(known)}")
    module = importlib.import_module(f"experiments.{args.name}")
    return int(module.main(list(args.rest), prog=f"acsr run {args.name}") or 0)


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
