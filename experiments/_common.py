"""Plumbing shared by every experiment: arguments, output folder, summary, figures.

An experiment module defines ``run(config: ExperimentConfig) -> dict`` (the summary)
and ``main = make_main(__name__, run)``; its module docstring's first line is the
description ``acsr list`` prints. A study declares its own command-line options as data:

    OPTIONS = (Option("frequencies", floats("Hz"), "rotor frequencies [Hz], e.g. 15,20,25"),
               Option("controllers", names(("fxlms", "hhc", "qp")), "controllers to run"))
    main = make_main(__name__, run, options=OPTIONS, params=EHAParams)

``run`` reads them with ``config.opt("frequencies", default)`` (None on the command line,
or a config built without them, means the study's own default, which the help states).
Every experiment also takes ``--quick``, ``--out DIR``, ``--seed N`` (>= 0), ``--jobs N``,
``--no-progress`` and ``--params FILE.toml`` (a preset written by
:func:`acsr.params.save_toml`; ``config.params``, None when not given; ``params=`` names
the parameter type(s) the study accepts and a file of another type is refused before the
run; a study that declares no type refuses ``--params``).

What a run writes belongs to that run: the output folder is validated (created, writable)
before the run starts; an earlier ``summary.json`` there is replaced at the start by one
that says ``"complete": false``; every file is written atomically (:func:`save_figure`,
:func:`save_npz`, :func:`save_text`, :func:`write_summary`: temporary file, then rename);
and the final ``summary.json``, written last, has ``"complete": true`` and a
``provenance`` block (package version, git commit when available, the command line, the
seed, the options and ``files``: what this run wrote in the folder; anything else there
is an earlier run's). Ctrl-C or SIGTERM stops the run, shuts its worker processes down
and leaves the incomplete summary; the exit status is then 130.
"""

from __future__ import annotations

import argparse
import contextlib
import datetime as _dt
import json
import math
import os
import re
import shlex
import signal
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable, Sequence

from acsr import atomic_path, atomic_write_text, pyplot, to_jsonable

__all__ = [
    "best_time",
    "ExperimentConfig",
    "Option",
    "floats",
    "names",
    "number",
    "integer",
    "make_main",
    "check_record",
    "MAX_RUN_SAMPLES",
    "write_summary",
    "save_figure",
    "save_npz",
    "save_text",
    "provenance",
    "deviation",
    "to_jsonable",
    "pyplot",
]


# --------------------------------------------------------------------------------------
# options as data
# --------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Option:
    """A study's command-line option ``--NAME`` (underscores become dashes).

    Attributes
    ----------
    name : str
        Key in ``config.options`` (``"phase_error_deg"`` -> ``--phase-error-deg``).
    parse : callable
        ``str -> value``; raises ValueError (or argparse.ArgumentTypeError) for bad text.
        :func:`floats`, :func:`names`, :func:`number`, :func:`integer` build the usual ones.
    help : str
        Shown by ``--help``; say the unit and the study's default.
    default : Any
        Value when the option is not given (None: the study's own default).
    """

    name: str
    parse: Callable[[str], Any]
    help: str = ""
    default: Any = None

    @property
    def flag(self) -> str:
        return "--" + self.name.replace("_", "-")


def _number(text: str, unit: str, check: str, integer_only: bool = False) -> float:
    try:
        v = float(text) if not integer_only else int(text)
    except ValueError:
        kind = "an integer" if integer_only else "a number"
        raise argparse.ArgumentTypeError(f"{text!r} is not {kind} [{unit}]") from None
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"{text!r} [{unit}] is not finite")
    if check == "positive" and v <= 0:
        raise argparse.ArgumentTypeError(f"{text!r} [{unit}] must be > 0")
    if check == "nonnegative" and v < 0:
        raise argparse.ArgumentTypeError(f"{text!r} [{unit}] must be >= 0")
    return v


def _out_root(text: str) -> Path:
    """``--out``: a non-empty folder path."""
    if not text.strip():
        raise argparse.ArgumentTypeError("an empty path; give a folder, e.g. --out results")
    return Path(text)


def number(unit: str, check: str = "positive") -> Callable[[str], float]:
    """Parser of one number in ``unit``; ``check``: "positive", "nonnegative" or "finite"."""
    def parse(text: str) -> float:
        return _number(text, unit, check)

    parse.__name__ = f"number[{unit}]"
    return parse


def integer(check: str = "positive") -> Callable[[str], int]:
    """Parser of one integer (``check`` as :func:`number`)."""
    def parse(text: str) -> int:
        return int(_number(text, "-", check, integer_only=True))

    parse.__name__ = "integer"
    return parse


def floats(unit: str, check: str = "positive") -> Callable[[str], tuple[float, ...]]:
    """Parser of a comma-separated list of numbers in ``unit`` (``15,20,25``)."""
    def parse(text: str) -> tuple[float, ...]:
        items = [s.strip() for s in text.split(",")]
        if not any(items) or not all(items):
            raise argparse.ArgumentTypeError(f"{text!r}: expected a comma-separated list "
                                             f"of numbers [{unit}], no empty item")
        values = tuple(_number(s, unit, check) for s in items)
        if len(set(values)) < len(values):
            raise argparse.ArgumentTypeError(f"{text!r} [{unit}]: a value is repeated")
        return values

    parse.__name__ = f"floats[{unit}]"
    return parse


def names(choices: Sequence[str]) -> Callable[[str], tuple[str, ...]]:
    """Parser of a comma-separated list of names from ``choices`` (``fxlms,qp``)."""
    allowed = tuple(choices)

    def parse(text: str) -> tuple[str, ...]:
        items = tuple(s.strip() for s in text.split(","))
        bad = [s for s in items if s not in allowed]
        if bad or not items:
            raise argparse.ArgumentTypeError(f"{text!r}: names from {', '.join(allowed)}")
        if len(set(items)) < len(items):
            raise argparse.ArgumentTypeError(f"{text!r}: a name is repeated")
        return items

    parse.__name__ = "names"
    return parse


# --------------------------------------------------------------------------------------
# the configuration a run gets
# --------------------------------------------------------------------------------------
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
    extra : dict
        Free-form (kept for compatibility).
    options : dict
        The study's declared options (:class:`Option`), by name; None or absent = the
        study's default.
    params : ParamsBase | None
        The preset given with ``--params`` (None: the study's own plant).
    n_jobs : int | None
        Worker processes for :meth:`map` (None: all CPUs for a full run, 1 for --quick).
    """

    name: str
    quick: bool = False
    out: Path = Path("results")
    seed: int = 0
    progress: bool = True
    extra: dict[str, Any] = field(default_factory=dict)
    options: dict[str, Any] = field(default_factory=dict)
    params: Any = None
    n_jobs: int | None = None

    @property
    def directory(self) -> Path:
        d = Path(self.out) / self.name
        d.mkdir(parents=True, exist_ok=True)
        return d

    def opt(self, name: str, default: Any = None) -> Any:
        """The option ``name`` if given, else ``default`` (the study's own)."""
        v = self.options.get(name)
        return default if v is None else v

    def map(self, fn: Callable[..., Any], jobs: Iterable[Any], desc: str | None = None
            ) -> list[Any]:
        """:func:`acsr.parallel.parallel_map` with this run's workers and progress
        (``--quick`` runs in process unless ``--jobs`` says otherwise)."""
        from acsr.parallel import parallel_map

        n_jobs = self.n_jobs if self.n_jobs is not None else (1 if self.quick else None)
        return parallel_map(fn, jobs, n_jobs=n_jobs, progress=self.progress,
                            desc=desc or self.name)


# --------------------------------------------------------------------------------------
# files
# --------------------------------------------------------------------------------------
def best_time(fn: Callable[[], Any], repeats: int) -> float:
    """The shortest wall time [s] of ``repeats`` calls of ``fn`` (timeit's best of
    repeats: what the code can do, without the interference of a shared machine)."""
    best = math.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def write_summary(directory: Path, summary: dict[str, Any]) -> Path:
    """Write ``summary.json`` atomically (sorted keys, 2-space indent); return its path."""
    path = Path(directory) / "summary.json"
    atomic_write_text(path, json.dumps(to_jsonable(summary), indent=2, sort_keys=True) + "\n")
    return path


def save_figure(fig, directory: Path, name: str) -> Path:
    """Save a figure as ``name.png`` (150 dpi) atomically and close it."""
    plt = pyplot()
    path = Path(directory) / f"{name}.png"
    try:
        with atomic_path(path) as tmp:
            fig.savefig(tmp, dpi=150, bbox_inches="tight")
    finally:
        plt.close(fig)
    return path


def save_npz(path: Path, **arrays: Any) -> Path:
    """``np.savez(path, **arrays)`` atomically (``path`` should end in ``.npz``)."""
    import numpy as np

    path = Path(path)
    with atomic_path(path, suffix=".npz") as tmp:
        np.savez(tmp, **arrays)
    return path


def save_text(path: Path, text: str) -> Path:
    """Write ``text`` to ``path`` atomically."""
    return atomic_write_text(path, text)


def deviation(key: str, computed: float, thesis: float, reason: str,
              tolerance: float = 0.05) -> dict[str, Any] | None:
    """A ``deviations`` entry if ``computed`` differs from ``thesis`` by more than
    ``tolerance`` (relative), else None."""
    rel = abs(computed - thesis) / abs(thesis) if thesis else abs(computed)
    if rel <= tolerance:
        return None
    return {"key": key, "computed": computed, "thesis": thesis,
            "relative_difference": rel, "reason": reason}


def _git_commit() -> dict[str, Any]:
    root = Path(__file__).resolve().parent.parent
    try:
        head = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"],
                              capture_output=True, text=True, timeout=10)
        if head.returncode != 0:
            return {}
        dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain",
                                "--untracked-files=no"], capture_output=True, text=True,
                               timeout=10)
        return {"git_commit": head.stdout.strip(),
                "git_dirty": bool(dirty.stdout.strip()) if dirty.returncode == 0 else None}
    except (OSError, subprocess.SubprocessError):
        return {}


def provenance(config: ExperimentConfig, command: str | None = None) -> dict[str, Any]:
    """How to reproduce a run: versions, git commit (when the source is a git checkout),
    command line, seed, options and parameter file."""
    import numpy as np

    import acsr

    out: dict[str, Any] = {
        "acsr_version": acsr.__version__,
        "python": sys.version.split()[0],
        "numpy": np.__version__,
        "command": command,
        "seed": config.seed,
        "quick": config.quick,
        "options": {k: v for k, v in config.options.items() if v is not None},
        "params_file": config.extra.get("params_file"),
        "params": None if config.params is None else config.params.to_dict(),
        "n_jobs": config.n_jobs,
    }
    out.update(_git_commit())
    return out


def _prepare_directory(parser: argparse.ArgumentParser, out: Path, name: str) -> Path:
    """Create ``out/name`` and check it is writable, before any work (parser error if
    not)."""
    if not str(out).strip():
        parser.error("--out: an empty path; give a folder, e.g. --out results")
    d = Path(out) / name
    try:
        d.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(prefix=".write-test.", dir=d)
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        parser.error(f"--out {str(out)!r}: cannot write to {d}: {exc.strerror or exc}")
    return d


@contextlib.contextmanager
def _sigterm_as_interrupt():
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum, frame):  # noqa: ARG001
        raise KeyboardInterrupt(f"signal {signum}")

    previous = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def _join_negative_values(argv: list[str], parser: argparse.ArgumentParser) -> list[str]:
    """``--flag -36,0,36`` -> ``--flag=-36,0,36`` for the parser's options, so that a value
    starting with a minus sign is read as the value (argparse would take it for an
    option) and checked by the option's own parser (``--seed -5`` is refused as a
    negative seed, not as a missing argument)."""
    flags = {f for a in parser._actions for f in a.option_strings if a.nargs is None}
    out: list[str] = []
    i = 0
    while i < len(argv):
        a = argv[i]
        if a in flags and i + 1 < len(argv) and re.match(r"^-[\d.]", argv[i + 1]):
            out.append(f"{a}={argv[i + 1]}")
            i += 2
        else:
            out.append(a)
            i += 1
    return out


def _params_types(params: Any) -> tuple[type, ...]:
    if params is None:
        return ()
    return tuple(params) if isinstance(params, (tuple, list)) else (params,)


#: most samples one run may record: beyond it a duration is refused before the run (each
#: recorded signal is 8 bytes a sample: 1e8 samples, 0.8 GB a signal, ~14 h at 2 kHz)
MAX_RUN_SAMPLES = 100_000_000


def check_record(frequencies_hz: Sequence[float], duration_s: float | None,
                 sample_rate_hz: float, max_order: int = 5,
                 last_revolutions: float = 10.0, option: str = "--frequencies",
                 duration_option: str = "--duration") -> None:
    """Refuse, before a study runs, the records its runs could not make or measure
    (``ValueError`` naming the option, the value and its unit):

    - a frequency whose highest order ``max_order`` lies at or above the Nyquist frequency
      of ``sample_rate_hz`` (the loop refuses it per run: ``acsr.loop``);
    - a ``duration_s`` shorter than the ``last_revolutions`` the metrics read at the
      lowest frequency (``acsr.metrics`` refuses it per run);
    - a ``duration_s`` of more than :data:`MAX_RUN_SAMPLES` samples (the record would not
      fit in memory).

    ``duration_s`` None skips the duration checks (the study's default is used)."""
    freqs = [float(f) for f in frequencies_hz]
    for f in freqs:
        if not f * max_order < sample_rate_hz / 2.0:
            raise ValueError(f"{option}: {f:g} Hz -- its order {max_order} ({f * max_order:g} "
                             f"Hz) is at or above the Nyquist frequency {sample_rate_hz / 2:g} "
                             f"Hz of the study's {sample_rate_hz:g} Hz sample rate; at most "
                             f"{sample_rate_hz / (2 * max_order):g} Hz")
    if duration_s is None or not freqs:
        return
    need = last_revolutions / min(freqs)
    if duration_s < need:
        raise ValueError(f"{duration_option}: {duration_s:g} s is shorter than the "
                         f"{last_revolutions:g} revolutions the metrics read "
                         f"({need:.4g} s at {min(freqs):g} Hz)")
    n = duration_s * sample_rate_hz
    if n > MAX_RUN_SAMPLES:
        raise ValueError(f"{duration_option}: {duration_s:g} s is {n:.3g} samples at "
                         f"{sample_rate_hz:g} Hz, more than the {MAX_RUN_SAMPLES:.0e} one run "
                         f"may record ({8 * n / 1e9:.3g} GB a signal)")


def make_main(module_name: str, run: Callable[[ExperimentConfig], dict[str, Any]],
              options: Sequence[Option] = (), params: Any = None,
              check: Callable[[ExperimentConfig], None] | None = None):
    """Build ``main(argv=None, prog=None) -> int`` for an experiment module.

    Parameters
    ----------
    module_name : str
        The module's ``__name__``.
    run : callable
        ``run(config) -> summary dict``.
    options : sequence of Option
        The study's own options (see the module docstring).
    params : type | tuple of types | None
        The :class:`acsr.params.ParamsBase` types ``--params`` accepts (None: the study
        takes no preset, and ``--params`` is refused before the run).
    check : callable or None
        ``check(config)`` before anything is written: raises ``ValueError`` for options
        the study cannot run (e.g. :func:`check_record`); its message becomes the usage
        error, exit status 2.
    """
    module = sys.modules[module_name]
    if module_name == "__main__":  # run as ``python -m experiments.NAME``
        spec = getattr(module, "__spec__", None)
        module_name = spec.name if spec is not None else Path(module.__file__).stem
    name = module_name.rsplit(".", 1)[-1]
    doc = (module.__doc__ or name).strip().splitlines()[0]
    declared = tuple(options)
    types = _params_types(params)

    def main(argv: Sequence[str] | None = None, prog: str | None = None) -> int:
        argv = list(sys.argv[1:] if argv is None else argv)
        prog = prog or f"python -m experiments.{name}"
        parser = argparse.ArgumentParser(prog=prog, description=doc)
        parser.add_argument("--quick", action="store_true", help="reduced run (seconds)")
        parser.add_argument("--out", type=_out_root, default=Path("results"),
                            help="output root; writes OUT/%s/ (default: results/)" % name)
        parser.add_argument("--seed", type=integer("nonnegative"), default=0,
                            help="random seed, an integer >= 0 (default 0)")
        parser.add_argument("--jobs", type=integer("positive"), default=None,
                            help="worker processes (default: all CPUs; 1 with --quick)")
        parser.add_argument("--no-progress", action="store_true", help="hide progress bars")
        kinds = "/".join(t.__name__ for t in types)
        parser.add_argument("--params", type=Path, default=None, metavar="FILE.toml",
                            help=(f"parameter preset written by acsr.params.save_toml "
                                  f"({kinds}); default: the study's own plant" if types else
                                  "not taken: this study's plants are fixed (thesis "
                                  "tables it reproduces, or a benchmark's reference "
                                  "plants)"))
        for o in declared:
            parser.add_argument(o.flag, dest=f"opt_{o.name}", type=o.parse, default=o.default,
                                help=o.help.replace("%", "%%"),  # (argparse formats help)
                                metavar=o.name.upper())
        args = parser.parse_args(_join_negative_values(argv, parser))
        preset = None
        if args.params is not None and not types:
            parser.error(f"--params {args.params}: {name} takes no parameter preset (its "
                         "plants are fixed: thesis tables it reproduces, or a benchmark's "
                         "reference plants)")
        if args.params is not None:
            from acsr.params import load_toml

            try:
                preset = load_toml(args.params)
            except (OSError, ValueError, TypeError) as exc:
                parser.error(f"--params {args.params}: {exc}")
            if not isinstance(preset, types):
                parser.error(f"--params {args.params}: a {type(preset).__name__} preset; "
                             f"{name} takes {kinds}")
        config = ExperimentConfig(
            name=name, quick=args.quick, out=args.out, seed=args.seed,
            progress=not args.no_progress,
            extra={"params_file": None if args.params is None else str(args.params)},
            options={o.name: getattr(args, f"opt_{o.name}") for o in declared},
            params=preset, n_jobs=args.jobs)
        if check is not None:
            try:
                check(config)
            except ValueError as exc:
                parser.error(str(exc))
        directory = _prepare_directory(parser, args.out, name)
        command = " ".join([prog] + [shlex.quote(a) for a in argv])
        prov = provenance(config, command)
        wall0 = time.time() - 1.0  # file times have a coarse resolution on some systems
        prov["started_utc"] = _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")
        # an earlier run's summary must not stand beside this run's data
        write_summary(directory, {"experiment": name, "complete": False,
                                  "status": "running (or interrupted)", "provenance": prov})
        t0 = time.perf_counter()
        try:
            with _sigterm_as_interrupt():
                summary = run(config)
        except KeyboardInterrupt:
            from acsr.parallel import shutdown_workers

            shutdown_workers()
            print(f"{name}: interrupted; {directory / 'summary.json'} says complete: false",
                  file=sys.stderr)
            return 130
        summary.setdefault("experiment", name)
        summary.setdefault("quick", config.quick)
        summary.setdefault("wall_time_s", time.perf_counter() - t0)
        prov["finished_utc"] = _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")
        # the files this run wrote (anything else in the folder is an earlier run's)
        prov["files"] = sorted(p.name for p in directory.iterdir()
                               if p.is_file() and not p.name.startswith(".")
                               and p.name != "summary.json" and p.stat().st_mtime >= wall0)
        summary["provenance"] = prov
        summary["complete"] = True
        path = write_summary(directory, summary)
        print(f"{name}: wrote {path}")
        return 0

    main.options = declared
    main.params_types = types
    return main
