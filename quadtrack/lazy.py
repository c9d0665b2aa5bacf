"""A package face that loads its modules on first use: ``__getattr__`` for a package whose
names live in its submodules, searched in a given order; a name is taken only from the module
that defines it (a name a module merely imports has its home elsewhere). So importing the
package costs nothing, and a caller that needs one light module never loads the others
(the in-process route never imports fmpy, ``quadtrack``'s parser never python-control)."""

from __future__ import annotations

import importlib

_MISSING = object()


def face(package: str, modules: tuple[str, ...], namespace: dict):
    """``__getattr__`` for the package ``package`` (its globals: ``namespace``), searching
    its submodules ``modules`` in order and keeping what it finds in ``namespace``."""

    def __getattr__(name: str):
        for module in () if name.startswith("_") else modules:
            home = f"{package}.{module}"
            value = getattr(importlib.import_module(home), name, _MISSING)
            if value is not _MISSING and getattr(value, "__module__", home) in (home, None):
                namespace[name] = value
                return value
        raise AttributeError(f"module {package!r} has no attribute {name!r}")

    return __getattr__


__all__ = ["face"]
