"""Plumbing shared by every experiment: arguments, output folder, summary, figures.

An experiment module defines ``run(config: ExperimentConfig) -> dict`` (the summary)
and ``main = make_main(__name__, run)``; its module docstring's first line is the
description ``acsr list`` prints.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Sequence

from acsr._io import pyplot, to_jsonable

__all__ = [
    "ExperimentConfig",
    "make_main",
    "write_summary",
    "save_figure",
    "deviation",
    "to_jsonable",
    "pyplot",
]


@dataclass
class ExperimentConfig:
    """Options every experiment takes.

    Attributes
    ----------
    name : str
        Experiment name (module name).
    quick : bool
        Run a reduced version that finishes in seconds (used by the tests).
    out : Path
        Root output folder; the experiment writes to ``out / name``.
    seed : int
        Seed for everything random.
    progress : bool
        Show tqdm progress bars.
    """

    name: str
    quick: bool = False
    out: Path = Path("results")
    seed: int = 0
    progress: bool = True
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def directory(self) -> Path:
        d = Path(self.out) / self.name
        d.mkdir(parents=True, exist_ok=True)
        return d


def write_summary(directory: Path, summary: dict[str, Any]) -> Path:
    """Write ``summary.json`` (sorted keys, 2-space indent) and return its path."""
    path = Path(directory) / "summary.json"
    path.write_text(json.dumps(to_jsonable(summary), indent=2, sort_keys=True) + "\n")
    return path


def save_figure(fig, directory: Path, name: str) -> Path:
    """Save a figure as ``name.png`` (150 dpi) and close it."""
    plt = pyplot()
    path = Path(directory) / f"{name}.png"
    fig.savefig(path, dpi=150, bbox_inches="tight")
    plt.close(fig)
    return path


def deviation(key: str, computed: float, thesis: float, reason: str,
              tolerance: float = 0.05) -> dict[str, Any] | None:
    """A ``deviations`` entry if ``computed`` differs from ``thesis`` by more than
    ``tolerance`` (relative), else None."""
    rel = abs(computed - thesis) / abs(thesis) if thesis else abs(computed)
    if rel <= tolerance:
        return None
    return {"key": key, "computed": computed, "thesis": thesis,
            "relative_difference": rel, "reason": reason}


def make_main(module_name: str, run: Callable[[ExperimentConfig], dict[str, Any]]):
    """Build ``main(argv=None) -> int`` for an experiment module."""
    module = sys.modules[module_name]
    if module_name == "__main__":  # run as ``python -m experiments.NAME``
        spec = getattr(module, "__spec__", None)
        module_name = spec.name if spec is not None else Path(module.__file__).stem
    name = module_name.rsplit(".", 1)[-1]
    doc = (module.__doc__ or name).strip().splitlines()[0]

    def main(argv: Sequence[str] | None = None) -> int:
        parser = argparse.ArgumentParser(prog=f"python -m experiments.{name}", description=doc)
        parser.add_argument("--quick", action="store_true", help="reduced run (seconds)")
        parser.add_argument("--out", type=Path, default=Path("results"),
                            help="output root; writes OUT/%s/ (default: results/)" % name)
        parser.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
        parser.add_argument("--no-progress", action="store_true", help="hide progress bars")
        args = parser.parse_args(argv)
        config = ExperimentConfig(name=name, quick=args.quick, out=args.out, seed=args.seed,
                                  progress=not args.no_progress)
        t0 = time.perf_counter()
        summary = run(config)
        summary.setdefault("experiment", name)
        summary.setdefault("quick", config.quick)
        summary.setdefault("wall_time_s", time.perf_counter() - t0)
        path = write_summary(config.directory, summary)
        print(f"{name}: wrote {path}")
        return 0

    return main
