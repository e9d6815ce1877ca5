"""Parameter sampling helpers shared by the generators.

Sampled values are rounded so the params stored in the splits files are short, human-readable and survive a JSON
round trip exactly.
"""
from __future__ import annotations

import numpy as np

PARAM_DECIMALS = 4


def uniform(rng: np.random.Generator, low: float, high: float) -> float:
    return round(float(rng.uniform(low, high)), PARAM_DECIMALS)


def integer(rng: np.random.Generator, low: int, high_inclusive: int) -> int:
    return int(rng.integers(low, high_inclusive + 1))


def choice(rng: np.random.Generator, options):
    options = list(options)
    return options[int(rng.integers(len(options)))]


def clip(value: float, low: float, high: float) -> float:
    return round(float(min(max(value, low), high)), PARAM_DECIMALS)
