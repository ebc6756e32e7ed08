"""Lazy re-export of public names (PEP 562), so importing one part of a package does
not compile or import the others (numba kernels, cvxpy)."""

from __future__ import annotations

import importlib
from typing import Any


def lazy_exports(package: str, mapping: dict[str, str]):
    """Return ``(__getattr__, __dir__)`` resolving ``name -> package.module.name``."""

    def __getattr__(name: str) -> Any:
        try:
            module = mapping[name]
        except KeyError:
            raise AttributeError(f"module {package!r} has no attribute {name!r}") from None
        value = getattr(importlib.import_module(f"{package}.{module}"), name)
        return value

    def __dir__() -> list[str]:
        return sorted(mapping)

    return __getattr__, __dir__
