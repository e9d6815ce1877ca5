"""The fixed, documented level lists: episode i of a split runs level base + i (a level is the reset seed)."""
SPLIT_LEVEL_BASE = {"train": 1000, "test": 2000}


def levels_for(split: str, n: int) -> list[int]:
    if split not in SPLIT_LEVEL_BASE:
        raise ValueError(f"unknown split {split!r}; expected one of {list(SPLIT_LEVEL_BASE)}")
    if n < 1:
        raise ValueError(f"need at least one episode per split, got {n}")
    return [SPLIT_LEVEL_BASE[split] + i for i in range(n)]
