#!/usr/bin/env python
"""Record the HRM's closed-loop actions on fixed levels, or compare them with a recording: the check that a
refactor of a plan changed nothing (or exactly where it changed something).

    python benchmarks/hrm_trace.py record results/hrm_trace_before.npz          # on the old code
    python benchmarks/hrm_trace.py compare results/hrm_trace_before.npz         # on the new code

Prints, per episode, the steps of both runs and the first step where the actions differ (none: identical).
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from spec2021 import env_ids

DEFAULT_LEVELS = {"train": (1000, 1001, 1002), "test": (2000, 2001)}


def record(tasks: list[str], levels: dict, max_steps: int = 200) -> dict[str, np.ndarray]:
    import maniskill2021
    from maniskill2021.evaluation import load_policy

    traces = {}
    for env_id in tasks:
        policy = load_policy("hrm", env_id)
        for split, split_levels in levels.items():
            env = maniskill2021.make(env_id, obs_mode="pointcloud", split=split)
            try:
                for level in split_levels:
                    start = time.perf_counter()
                    policy.reset()
                    obs, _ = env.reset(seed=level)
                    actions, info = [], {}
                    for _ in range(max_steps):
                        action = policy.act(obs)
                        actions.append(action)
                        obs, _, terminated, truncated, info = env.step(action)
                        if terminated or truncated:
                            break
                    traces[f"{env_id}/{split}/{level}"] = np.array(actions)
                    success = bool(info.get("eval_info", {}).get("success"))
                    attempts, mode = policy.status.get("attempts"), policy.status.get("opening_mode")
                    print(f"{env_id} {split} {level}: {len(actions)} steps, success {success}, "
                          f"{time.perf_counter() - start:.1f} s" + (f", last opening mode {mode}" if mode else "")
                          + (f"; attempts: {'; '.join(attempts)}" if attempts else ""), flush=True)
            finally:
                env.close()
    return traces


def first_difference(old: np.ndarray, new: np.ndarray, tolerance: float = 0.0):
    """The first step whose actions differ by more than `tolerance` (or where one run ended), else None."""
    steps = min(len(old), len(new))
    differs = np.abs(old[:steps] - new[:steps]).max(axis=1) > tolerance
    if differs.any():
        return int(np.argmax(differs))
    return None if len(old) == len(new) else steps


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("mode", choices=["record", "compare"])
    p.add_argument("file", type=Path)
    p.add_argument("--tasks", nargs="+", default=list(env_ids()))
    p.add_argument("--tolerance", type=float, default=0.0)
    args = p.parse_args(argv)
    if args.mode == "record":
        traces = record(args.tasks, DEFAULT_LEVELS)
        args.file.parent.mkdir(parents=True, exist_ok=True)
        np.savez_compressed(args.file, **traces)
        print(f"wrote {args.file}")
        return 0
    before = np.load(args.file)
    keys = [k for k in before.files if k.split("/")[0] in args.tasks]
    after = record(sorted({k.split("/")[0] for k in keys}, key=args.tasks.index), DEFAULT_LEVELS)
    changed = 0
    for key in keys:
        step = first_difference(before[key], after[key], args.tolerance)
        changed += step is not None
        print(f"{key}: {len(before[key])} -> {len(after[key])} steps, "
              + ("identical" if step is None else f"first difference at step {step}"))
    print(f"{changed} of {len(keys)} episodes changed")
    return 1 if changed else 0


if __name__ == "__main__":
    sys.exit(main())
