"""acsr.nbcache: a compiled kernel's on-disk cache is keyed on every source it compiles
in, so editing a dependency recompiles (no manual purge), and an unchanged tree loads the
cache; every cached function of ``plants`` and ``controllers`` is keyed that way."""

from __future__ import annotations

import importlib
import os
import pkgutil
import subprocess
import sys
import textwrap

import pytest
from numba.core.registry import CPUDispatcher

import controllers
import plants
from acsr import nbcache

_DEP = '''
from numba import njit
VALUE = {value}

@njit(cache=True)
def dep():
    return VALUE
'''
_KERNEL = '''
from numba import njit
from pkgx.dep import dep

@njit(cache=True)
def kernel():
    return dep() + 1.0
'''
_INIT = '''
import os
from acsr import nbcache
nbcache.register_root(os.path.dirname(__file__), "pkgx")
'''
_RUN = ("import pkgx, pkgx.kern, numba.core.caching as c; "
        "print('VALUE', pkgx.kern.kernel())")


def _run(tmp_path) -> tuple[float, str]:
    env = dict(os.environ, NUMBA_DEBUG_CACHE="1",
               PYTHONPATH=os.pathsep.join([str(tmp_path), os.getcwd()]))
    env.pop("NUMBA_CACHE_DIR", None)
    r = subprocess.run([sys.executable, "-c", _RUN], capture_output=True, text=True, env=env,
                       check=False,
                       cwd=tmp_path, timeout=300)
    assert r.returncode == 0, r.stderr
    value = float(r.stdout.split("VALUE")[1].split()[0])
    return value, r.stdout


def test_dependency_edit_recompiles_and_unchanged_tree_loads(tmp_path):
    """A kernel inlining a function of another module: after editing only that module the
    next process gets the new value (numba's own keying, on the kernel's file alone,
    would load the stale compiled 2.0); an untouched tree loads from the cache."""
    pkg = tmp_path / "pkgx"
    pkg.mkdir()
    (pkg / "__init__.py").write_text(textwrap.dedent(_INIT))
    (pkg / "dep.py").write_text(_DEP.format(value=1.0))
    (pkg / "kern.py").write_text(_KERNEL)
    value, out = _run(tmp_path)
    assert value == 2.0 and "data saved" in out
    value, out = _run(tmp_path)
    assert value == 2.0 and "kern.kernel" in out and "data loaded" in out
    assert "data saved" not in out
    (pkg / "dep.py").write_text(_DEP.format(value=5.0))  # the kernel's file is untouched
    value, out = _run(tmp_path)
    assert value == 6.0
    assert "data saved" in out


def test_dependencies_of_the_lane_kernel():
    """The lane kernel's stamp covers the modules it compiles in, transitively, and no
    module outside the package."""
    root = os.path.dirname(plants.__file__)
    deps = {os.path.basename(p) for p in nbcache.dependencies(
        os.path.join(root, "_eha_lanes.py"))}
    assert {"_eha_lanes.py", "_eha_kernel.py", "_eha_rhs.py", "_eha_layout.py", "_dp5.py",
            "_tableau.py", "_components.py", "poppet.py"} <= deps
    assert all(os.path.dirname(p) == os.path.realpath(root)
               for p in nbcache.dependencies(os.path.join(root, "_eha_lanes.py")))


@pytest.mark.parametrize("package", [plants, controllers], ids=["plants", "controllers"])
def test_every_cached_function_uses_the_dependency_stamp(package):
    """Every ``cache=True`` function of every ``plants`` and ``controllers`` module is keyed
    by :mod:`acsr.nbcache` (a module that compiled before its package registered would not
    be)."""
    checked = 0
    for info in pkgutil.iter_modules(package.__path__):
        mod = importlib.import_module(f"{package.__name__}.{info.name}")
        for obj in vars(mod).values():
            if isinstance(obj, CPUDispatcher) and obj.py_func.__module__ == mod.__name__ \
                    and type(obj._cache).__name__ != "NullCache":
                assert isinstance(obj._cache._impl.locator, (
                    nbcache.DependencyInTreeLocator,
                    nbcache.DependencyUserProvidedLocator)), obj
                checked += 1
    assert checked > (50 if package is plants else 10)
