"""The package's import structure (issue 12), checked over the source tree by AST.

Rules
-----
1. Nothing imports another top-level package's private module or name: no
   ``from plants._x import ...``, ``import controllers._y``, ``from plants import _z``,
   ``from acsr._io import ...`` outside ``acsr``, ``scipy.integrate._ivp`` anywhere. A
   package's public surface is what its ``__init__`` exports (``__all__``); its own
   modules may import its private ones.
2. The rule holds for the tests too: a test imports the package's public names. The only
   exceptions are :data:`ALLOWED` -- tests and the benchmark that must reach a compiled
   kernel's internals (index constants, counters, drive tables, the raw right-hand side
   and the tableau) because those are what they check or time -- and :data:`PENDING`,
   imports another branch of issue 12 is removing (each fails here once it is gone, so
   the list cannot go stale). ``tests._toy`` is the tests' own private module.
3. ``plants`` and ``controllers`` never import each other (DESIGN.md: both depend only on
   ``acsr``).
"""

from __future__ import annotations

import ast
import functools
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("acsr", "plants", "controllers", "experiments", "tests")

#: (importing file, imported private module) pairs allowed for good: white-box checks and
#: instrumentation of the compiled kernels.
ALLOWED = {
    # component functions against their thesis equations; kernel drive tables, step
    # counters and index constants
    ("tests/test_eha.py", "plants._components"),
    ("tests/test_eha.py", "plants._eha_kernel"),
    # the lane kernel equals the scalar kernel bit for bit (both called directly)
    ("tests/test_eha_lanes.py", "plants._eha_kernel"),
    ("tests/test_eha_lanes.py", "plants._eha_lanes"),
    # the experiments' shared plumbing is tested directly
    ("tests/test_cli.py", "experiments._common"),
    ("tests/test_controller_experiments.py", "experiments._bench_controllers"),
    # the shared kernel pieces themselves: tableau order conditions, a kernel composed
    # from the shared rhs and stepper
    ("tests/test_kernel_api.py", "plants._eha_kernel"),
    ("tests/test_kernel_api.py", "plants._components"),
    ("tests/test_kernel_api.py", "plants._dp5"),
    ("tests/test_kernel_api.py", "plants._eha_layout"),
    ("tests/test_kernel_api.py", "plants._eha_rhs"),
    ("tests/test_tableau.py", "plants._tableau"),
    # FxLMS's compiled closed loop calls the controller's per-sample kernel and the
    # plant's one-sample kernel by name (numba cannot cache a function passed as an
    # argument; plants and controllers may not import each other, so it lives in acsr)
    ("acsr/_fxlms_loop.py", "controllers.fxlms_block._fxlms_sample"),
    ("acsr/_fxlms_loop.py", "plants._eha_kernel"),
    # ... and the runs of a batch side by side: the same controller kernel between the
    # lane kernel's intervals, composed from the lane kernel's pieces and the stepper's
    # rules by name (one compiled loop), and its dispatcher (the lane block's layout
    # sizes, drive table and scope check); the test drives simulate_many with the study's
    # lane batcher to compare whole results
    ("acsr/_fxlms_lanes.py", "controllers.fxlms_block._fxlms_sample"),
    ("acsr/_fxlms_lanes.py", "plants._eha_kernel"),
    ("acsr/_fxlms_lanes.py", "plants._eha_lanes"),
    ("acsr/_fxlms_batch.py", "plants._eha_kernel"),
    ("acsr/_fxlms_batch.py", "plants._eha_lanes"),
    ("tests/test_fxlms_lanes.py", "acsr.study._LaneBatcher"),
    # the direct conic form of the QP update against the cvxpy problem it restates
    ("tests/test_qp_conic.py", "controllers._qp_conic"),
    # the lost-actuator switch: the internal command model's state carried over exactly
    # (the model, its harmonic state and synthesis are the controllers' internals), and
    # the post-failure T measurement of the experiment's probe on the linear airframe
    ("tests/test_airframe_lost_actuator.py", "controllers._harmonic"),
    ("tests/test_airframe_lost_actuator.py", "controllers._mimo"),
    ("tests/test_airframe_lost_actuator.py", "controllers.hhc._harmonic_state"),
    ("tests/test_airframe_lost_actuator.py", "experiments._failure_t_probe"),
}

#: Imports other issue-12 branches remove; the lead deletes each entry on merging them
#: (the test below fails on an entry that no longer occurs).
PENDING: set[tuple[str, str]] = set()


def _sources(root: Path) -> list[Path]:
    files = []
    for pkg in PACKAGES:
        files += sorted((root / pkg).rglob("*.py"))
    return [f for f in files if "__pycache__" not in f.parts]


def _private(parts: list[str]) -> bool:
    return any(p.startswith("_") and not p.startswith("__") for p in parts)


def _imports(path: Path) -> list[tuple[str, int]]:
    """Absolute module (or ``module.name``) paths imported by ``path``, with line numbers."""
    tree = ast.parse(path.read_text(), filename=str(path))
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(alias.name, node.lineno) for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            out.append((node.module, node.lineno))
            out += [(f"{node.module}.{alias.name}", node.lineno) for alias in node.names
                    if alias.name != "*"]
    return out


@functools.lru_cache(maxsize=None)
def _private_imports(root: Path = ROOT) -> frozenset[tuple[str, str, int]]:
    """(file, private module path, line) for every import of another package's private
    module or name; the module path is cut after its first private component."""
    found = set()
    for path in _sources(root):
        rel = path.relative_to(root).as_posix()
        own = rel.split("/")[0]
        for module, line in _imports(path):
            parts = module.split(".")
            if parts[0] == own or parts[0] == "__future__" or not _private(parts[1:]):
                continue
            cut = next(i for i, p in enumerate(parts) if i and p.startswith("_")
                       and not p.startswith("__"))
            found.add((rel, ".".join(parts[:cut + 1]), line))
    return frozenset(found)


def test_no_module_imports_another_packages_private_module():
    bad = sorted(f"{f}:{line} imports {m}" for f, m, line in _private_imports()
                 if (f, m) not in ALLOWED | PENDING)
    assert not bad, ("private modules imported across package lines (import the public "
                     "name from the package __init__ instead):\n" + "\n".join(bad))


def test_allowed_and_pending_exceptions_still_occur():
    occurring = {(f, m) for f, m, _ in _private_imports()}
    stale = sorted((ALLOWED | PENDING) - occurring)
    assert not stale, f"exceptions that no longer occur (delete them): {stale}"


@pytest.mark.parametrize("package, forbidden", [("plants", "controllers"),
                                                ("controllers", "plants")])
def test_plants_and_controllers_never_import_each_other(package, forbidden):
    bad = [f"{p.relative_to(ROOT).as_posix()}:{line} imports {m}"
           for p in sorted((ROOT / package).rglob("*.py"))
           for m, line in _imports(p) if m.split(".")[0] == forbidden]
    assert not bad, "\n".join(bad)


def test_the_checker_sees_a_private_import(tmp_path):
    """The walk is not vacuous: a planted cross-package private import is reported."""
    pkg = tmp_path / "plants"
    pkg.mkdir()
    (pkg / "x.py").write_text("from controllers._harmonic import zoh_factor\n"
                              "from acsr import _io\nimport plants._eha_kernel\n")
    found = {(f, m) for f, m, _ in _private_imports(tmp_path)}
    assert found == {("plants/x.py", "controllers._harmonic"), ("plants/x.py", "acsr._io")}
