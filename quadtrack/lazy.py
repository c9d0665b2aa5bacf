"""A package face that loads its modules on first use: ``__getattr__`` for a package whose
names live in its submodules, searched in a given order; a name is taken only from the module
that defines it (a name a module merely imports has its home elsewhere). So importing the
package costs nothing, and a caller that needs one light module never loads the others
(the in-process route never imports fmpy, ``quadtrack``'s parser never python-control)."""

from __future__ import annotations

import importlib
import importlib.util

_MISSING = object()


def _is_submodule(package: str, name: str) -> bool:
    """True if ``package`` has a submodule ``name`` (a file of its folder, not yet loaded)."""
    try:
        return importlib.util.find_spec(f"{package}.{name}") is not None
    except (ImportError, ValueError):
        return False


def face(package: str, modules: tuple[str, ...], namespace: dict):
    """``__getattr__`` for the package ``package`` (its globals: ``namespace``), searching
    its submodules ``modules`` in order and keeping what it finds in ``namespace``."""

    def __getattr__(name: str):
        # a submodule's own name is the import system's to load (``from . import kernel``
        # asks the package first): searching the modules for it would import them all,
        # half-initialized ones included
        if name.startswith("_") or name in modules or _is_submodule(package, name):
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        for module in modules:
            home = f"{package}.{module}"
            value = getattr(importlib.import_module(home), name, _MISSING)
            if value is not _MISSING and getattr(value, "__module__", home) in (home, None):
                namespace[name] = value
                return value
        raise AttributeError(f"module {package!r} has no attribute {name!r}")

    return __getattr__


__all__ = ["face"]
