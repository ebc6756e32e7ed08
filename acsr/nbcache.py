"""numba's on-disk cache keyed on every source a kernel compiles in, not on its own file
(for the compiled kernels of ``plants`` and ``controllers``, and of any package that
registers itself).

numba validates a cached function by a hash of the one source file that defines it
(``numba.core.caching``: the index stores the stamp, a mismatch recompiles). The kernels
of this package inline functions and freeze constants from other modules (the
components, the poppet valve, the tableau, the stepper, the layout): an edit there left
the old compiled code running until the cache was deleted by hand.

This module registers two cache locators (numba's in-tree ``__pycache__`` one and the
``NUMBA_CACHE_DIR`` one, same directories and file names) for functions defined in a
registered package directory (:func:`register_root`). Their source stamp is the SHA-256
over the function's file and every module of a registered package it imports,
transitively (read from the ``import`` statements, so a dependency counts whether it
contributes a compiled function or a constant). Any change to one of them gives a new
stamp, and numba recompiles and overwrites the stale entry.

``plants`` and ``controllers`` register themselves in their ``__init__`` (which runs
before any of their modules, hence before any ``@njit`` of theirs);
``tests/test_kernel_cache.py`` checks every cached function of both. A package of your
own with compiled kernels does the same::

    import os
    from acsr import nbcache
    nbcache.register_root(os.path.dirname(__file__), __name__)

Why it lives in ``acsr``: both kernel packages use it and neither may import the other.
"""

from __future__ import annotations

import ast
import functools
import hashlib
import os

from numba.core import caching as _caching

_ROOTS: dict[str, str] = {}  # package directory -> package name


def register_root(directory: str, package: str) -> None:
    """Key the cache of every ``cache=True`` function defined under ``directory`` (the
    package ``package``'s directory) on its module's transitive imports within the
    registered packages. Takes effect for functions decorated after the call."""
    _ROOTS[os.path.realpath(directory)] = package
    _install()


def _module_file(name: str) -> str | None:
    """Source file of module ``name`` if it lies in a registered package, else None."""
    parts = name.split(".")
    for root, pkg in _ROOTS.items():
        if parts[0] != pkg:
            continue
        base = os.path.join(root, *parts[1:])
        for cand in (base + ".py", os.path.join(base, "__init__.py")):
            if os.path.isfile(cand):
                return cand
    return None


@functools.cache
def _imports(path: str, mtime_ns: int, size: int) -> tuple[str, ...]:
    """Files of the registered packages that ``path`` imports (directly)."""
    with open(path, "rb") as f:
        tree = ast.parse(f.read(), filename=path)
    out = []
    for node in ast.walk(tree):
        names = []
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            # ``from pkg import sub`` may name a submodule
            names = [node.module] + [node.module + "." + a.name for a in node.names]
        for n in names:
            f = _module_file(n)
            if f is not None and not f.endswith("__init__.py"):
                out.append(os.path.realpath(f))
    return tuple(sorted(set(out)))


def dependencies(path: str) -> tuple[str, ...]:
    """``path`` and every file of a registered package it imports, transitively (sorted
    real paths)."""
    seen: set[str] = set()
    todo = [os.path.realpath(path)]
    while todo:
        p = todo.pop()
        if p in seen:
            continue
        seen.add(p)
        st = os.stat(p)
        todo.extend(_imports(p, st.st_mtime_ns, st.st_size))
    return tuple(sorted(seen))


@functools.cache
def _file_hash(path: str, mtime_ns: int, size: int) -> bytes:
    with open(path, "rb") as f:
        return hashlib.sha256(f.read()).digest()


def source_stamp(path: str) -> bytes:
    """SHA-256 over the names and contents of :func:`dependencies` of ``path``."""
    h = hashlib.sha256()
    for p in dependencies(path):
        st = os.stat(p)
        h.update(os.path.basename(p).encode())
        h.update(_file_hash(p, st.st_mtime_ns, st.st_size))
    return h.digest()


def _registered(py_file: str) -> bool:
    d = os.path.dirname(os.path.realpath(py_file))
    return any(d == r or d.startswith(r + os.sep) for r in _ROOTS)


class _DependencyStamp:
    """Mixin: the source stamp over the function's transitive sources."""

    def get_source_stamp(self):
        return source_stamp(self._py_file)

    @classmethod
    def from_function(cls, py_func, py_file):
        if not _registered(py_file):
            return None
        return super().from_function(py_func, py_file)


class DependencyInTreeLocator(_DependencyStamp, _caching.InTreeCacheLocator):
    """numba's ``__pycache__`` locator with the transitive source stamp."""


class DependencyUserProvidedLocator(_DependencyStamp, _caching.UserProvidedCacheLocator):
    """numba's ``NUMBA_CACHE_DIR`` locator with the transitive source stamp."""


def _install() -> None:
    classes = _caching.CacheImpl._locator_classes
    for cls in (DependencyInTreeLocator, DependencyUserProvidedLocator):
        if cls not in classes:
            classes.insert(0, cls)  # NUMBA_CACHE_DIR first, as numba's own order

