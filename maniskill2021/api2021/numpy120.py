"""The names numpy has removed since 1.20 (the 2021 challenge's numpy 1.20.3), back for a 2021 entry's process.

A 2021 entry that calls `x.astype(np.int)` raises AttributeError on numpy 2; one that catches its own exceptions
then returns its safe action for the rest of the episode, and scores silently wrong. `install` answers each removed
name with its numpy 1.20 meaning through numpy's module `__getattr__` (numpy's own answer, the error that names the
replacement, stays for every other name) and records the first use of each name: which name, from which file and
line. Only the entry's sandboxed process installs it (`entries.import_entry`, for an entry's own folder); the
kit's code and tests never rely on these names.
"""
from __future__ import annotations

import sys
from typing import Callable, Optional

# name -> its numpy 1.20 meaning, built from numpy 2 (a callable of the module)
_MEANINGS: dict[str, Callable] = {
    # the builtin-type aliases, deprecated in 1.20 and removed in 1.24 (numpy 2 has its own `np.bool`, numpy's
    # boolean type, which 1.20's `np.bool` = `bool` meant wherever a dtype is expected)
    "int": lambda np: int, "float": lambda np: float, "object": lambda np: object,
    "str": lambda np: str, "complex": lambda np: complex, "long": lambda np: int, "unicode": lambda np: str,
    # functions removed in 1.23 / 2.0
    "asscalar": lambda np: (lambda a: np.asarray(a).item()),
    "alltrue": lambda np: np.all, "sometrue": lambda np: np.any,
    "product": lambda np: np.prod, "cumproduct": lambda np: np.cumprod, "round_": lambda np: np.round,
    "asfarray": lambda np: (lambda a, dtype=np.float64: np.asarray(
        a, dtype=dtype if np.issubdtype(np.dtype(dtype), np.inexact) else np.float64)),
    "msort": lambda np: (lambda a: np.sort(a, axis=0)),
    "mat": lambda np: np.asmatrix,
    # constants removed in 2.0
    "NaN": lambda np: np.nan, "NAN": lambda np: np.nan, "Inf": lambda np: np.inf, "Infinity": lambda np: np.inf,
    "infty": lambda np: np.inf, "PINF": lambda np: np.inf, "NINF": lambda np: -np.inf,
    "PZERO": lambda np: 0.0, "NZERO": lambda np: -0.0,
    # scalar-type aliases removed in 2.0
    "float_": lambda np: np.float64, "complex_": lambda np: np.complex128, "cfloat": lambda np: np.complex128,
    "singlecomplex": lambda np: np.complex64, "longfloat": lambda np: np.longdouble,
    "longcomplex": lambda np: np.clongdouble, "clongfloat": lambda np: np.clongdouble,
    "string_": lambda np: np.bytes_, "unicode_": lambda np: np.str_,
    "int0": lambda np: np.intp, "uint0": lambda np: np.uintp, "bool8": lambda np: np.bool_,
    "object0": lambda np: np.object_, "str0": lambda np: np.str_, "bytes0": lambda np: np.bytes_,
    "void0": lambda np: np.void,
}
REMOVED_NAMES = tuple(_MEANINGS)

_uses: dict[str, str] = {}  # name -> "file:line" of its first use


def removed_name_meaning(np, name: str):
    return _MEANINGS[name](np)


def install() -> None:
    """Answer the removed names in this process from now on (idempotent)."""
    import numpy as np

    original: Optional[Callable] = getattr(np, "__getattr__", None)
    if getattr(original, "_answers_removed_names", False):
        return

    def __getattr__(name: str):
        if original is not None:  # numpy's own answer first: an older numpy still has some of these names
            try:
                return original(name)
            except AttributeError:
                if name not in _MEANINGS:
                    raise
        elif name not in _MEANINGS:
            raise AttributeError(f"module 'numpy' has no attribute {name!r}")
        if name not in _uses:
            _uses[name] = _caller()
        return _MEANINGS[name](np)

    __getattr__._answers_removed_names = True
    np.__getattr__ = __getattr__


def uses() -> list[str]:
    """'np.NAME at FILE:LINE' for each removed name used so far, in the order first used."""
    return [f"np.{name} at {where}" for name, where in _uses.items()]


def _caller() -> str:
    frame = sys._getframe(2)  # past numpy's __getattr__ (ours) and the attribute access itself
    return f"{frame.f_code.co_filename}:{frame.f_lineno}"
