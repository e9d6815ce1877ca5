"""How a layer finds the implementations that register themselves with it.

A registry (the env classes, the object generators, the HRM plans, the policies and member kinds) is filled by
the modules that implement it, each calling its layer's `register_...` when imported. On a lookup that misses,
the layer imports the modules of its own package, so that adding an implementation is adding a module: no
list of modules to keep. A module that fails to import is recorded, not raised, so one broken task cannot
take the others down; the lookup that needed it names the failure.
"""
from __future__ import annotations

import importlib
import pkgutil
from typing import Callable, Optional

_failures: dict[str, str] = {}  # module -> why it did not import


def _try_import(name: str) -> bool:
    # import_module even for a name in sys.modules: a module another thread is still executing is there before it
    # has registered anything, and import_module waits for it to finish. And no record of our own of what was
    # imported: the evaluator drops the kit's `submission` modules when an entry ships a package of that name,
    # and a later import of the kit must register its policies again.
    if name not in _failures:
        try:
            importlib.import_module(name)
        except Exception as err:  # recorded for the lookup that needs this module (see the module docstring)
            _failures[name] = f"{type(err).__name__}: {err}"
    return name not in _failures


def import_package_modules(package: str, recursive: bool = False,
                           until: Optional[Callable[[], bool]] = None) -> dict[str, str]:
    """Import the modules of `package` (names starting with "_" excepted; sub-packages too when `recursive`), in
    name order, stopping early once `until()` holds. Returns {module: error} of the modules that failed."""
    def walk(pkg: str) -> bool:
        for info in sorted(pkgutil.iter_modules(importlib.import_module(pkg).__path__), key=lambda i: i.name):
            if info.name.startswith("_"):
                continue
            name = f"{pkg}.{info.name}"
            if _try_import(name) and recursive and info.ispkg and walk(name):
                return True
            if until is not None and until():
                return True
        return False

    walk(package)
    return {m: e for m, e in _failures.items() if m.startswith(package + ".")}


def failure_note(failures: dict[str, str]) -> str:
    """' (modules that failed to import: a.b: ImportError: ...)', or '' when none failed."""
    if not failures:
        return ""
    return " (modules that failed to import: " + "; ".join(f"{m}: {e}" for m, e in failures.items()) + ")"
