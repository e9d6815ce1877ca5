#!/usr/bin/env python
"""HRM decision time per step (UserPolicy.act only, not the env), one episode per task per level.

    python benchmarks/hrm_decision_time.py [--levels 1000 1001] [--policy hrm]
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np

TASKS = ["OpenCabinetDoor-v0", "OpenCabinetDrawer-v0", "PushChair-v0", "MoveBucket-v0"]


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--levels", type=int, nargs="+", default=[1000, 2000])
    p.add_argument("--policy", default="hrm")
    p.add_argument("--tasks", nargs="+", default=TASKS)
    args = p.parse_args(argv)

    import maniskill2021
    from submission import UserPolicy

    rows = []
    for env_id in args.tasks:
        policy = UserPolicy(env_id, policy=args.policy)
        times = []
        for level in args.levels:
            split = "train" if level < 2000 else "test"
            env = maniskill2021.make(env_id, obs_mode="pointcloud", split=split)
            policy.reset()
            obs, _ = env.reset(seed=level)
            done = False
            while not done:
                t = time.perf_counter()
                action = policy.act(obs)
                times.append((time.perf_counter() - t) * 1000)
                obs, _, term, trunc, _ = env.step(action)
                done = term or trunc
            env.close()
        rows.append((env_id, len(times), np.median(times), np.percentile(times, 90), np.max(times)))
    print("| task | steps | median ms | p90 ms | max ms |\n|---|---|---|---|---|")
    for r in rows:
        print(f"| {r[0]} | {r[1]} | {r[2]:.2f} | {r[3]:.2f} | {r[4]:.2f} |")
    print(f"\npolicy {args.policy}, levels {args.levels}; acceptance: median <= 5 ms")
    return 0


if __name__ == "__main__":
    sys.exit(main())
