"""The fixed, documented level lists: episode i of a split runs level base + i (a level is the reset seed)."""
SPLIT_LEVEL_BASE = {"train": 1000, "test": 2000}


RESERVED_LEVELS_FROM = 9000  # levels from here on are kept for checks made outside the kit


def levels_for(split: str, n: int, offset: int = 0) -> list[int]:
    """The split's levels; a non-zero offset moves them off the evaluator's (tuning and validation runs)."""
    if split not in SPLIT_LEVEL_BASE:
        raise ValueError(f"unknown split {split!r}; expected one of {list(SPLIT_LEVEL_BASE)}")
    if n < 1:
        raise ValueError(f"need at least one episode per split, got {n}")
    levels = [SPLIT_LEVEL_BASE[split] + offset + i for i in range(n)]
    if levels[0] < 0 or levels[-1] >= RESERVED_LEVELS_FROM:
        raise ValueError(f"levels {levels[0]}..{levels[-1]} leave 0..{RESERVED_LEVELS_FROM - 1}: levels "
                         f"{RESERVED_LEVELS_FROM} and above are reserved for checks made outside the kit")
    return levels
