#!/usr/bin/env python
"""Decision time per step of a policy (UserPolicy.act only, not the env): one episode per task and level.

    python benchmarks/decision_time.py [--levels 1000 2000] [--policy hrm|ensemble|il|dt]

Budgets: the HRM <= 5 ms median, the learned ensemble <= 50 ms on a 2-core CPU.
"""
from __future__ import annotations

import argparse
import sys

from spec2021 import env_ids

BUDGET_MS = {"hrm": 5.0, "ensemble": 50.0, "il": 50.0, "dt": 50.0}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--levels", type=int, nargs="+", default=[1000, 2000])
    p.add_argument("--policy", default="hrm")
    p.add_argument("--tasks", nargs="+", default=list(env_ids()))
    args = p.parse_args(argv)

    import maniskill2021
    from maniskill2021.evaluation import SPLIT_LEVEL_BASE, run_episode
    from submission import UserPolicy

    print("| task | level | steps | median ms | p90 ms | max ms |\n|---|---|---|---|---|---|")
    medians = []
    for env_id in args.tasks:
        policy = UserPolicy(env_id, policy=args.policy)
        for level in args.levels:
            split = "test" if level >= SPLIT_LEVEL_BASE["test"] else "train"
            env = maniskill2021.make(env_id, obs_mode="pointcloud", split=split)
            r = run_episode(env, policy, env_id, split, level)
            env.close()
            medians.append(r.decision_ms_median)
            print(f"| {env_id} | {level} | {r.steps} | {r.decision_ms_median:.2f} | {r.decision_ms_p90:.2f} | {r.decision_ms_max:.2f} |")
    budget = BUDGET_MS.get(args.policy)
    print(f"\npolicy {args.policy}; worst per-episode median {max(medians):.2f} ms"
          + (f" (budget: median <= {budget:g} ms)" if budget else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main())
