#!/usr/bin/env python
"""The HRM on the second-generation door families alone: heavy leaves, shallow handles, levers, tall doors.

    python benchmarks/door_families.py [--episodes 30] [--out results/bench]

A door model counts when its target has a handle style the first object set did not have (edge strip, lip,
lever, bow, long bar, flush pull), or it is a tall door, or its leaf weighs at least HEAVY_KG. Episode i runs
model i mod (number of such models), taken in turn from train and test, at level 3000 + i (levels no evaluator
split uses); writes <out>/door_families.md and .jsonl (one line per episode).
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from maniskill2021.objects import SPLITS, procedural
from maniskill2021.objects.urdf import mass_properties
from spec2021 import TASKS as REGISTRY

CATEGORY = "cabinet_door"
TASK = next(spec.env_id for spec in REGISTRY.values() if spec.object_category == CATEGORY)
VERSION = 2
NEW_STYLES = ("edge_strip", "lip", "lever", "bow", "long_bar", "recessed")
HEAVY_KG = 8.0
LEVEL_BASE = 3000


def family_models() -> list[tuple[str, str, str]]:
    """(split, model id, why it counts), alternating train and test models."""
    by_split = {}
    for split in SPLITS:
        rows = []
        for record in procedural.split_records(TASK, split, VERSION):
            spec, info = procedural.build_record(CATEGORY, record)
            target = info["target_links"][0]
            link = spec.link(target["link"])
            mass = mass_properties(link.pieces, link.origin, link.density)[0]
            reasons = [f"handle {target['handle_style']}"] if target["handle_style"] in NEW_STYLES else []
            reasons += ["tall"] if record["variation"].startswith("tall_") else []
            reasons += [f"{mass:.1f} kg"] if mass >= HEAVY_KG else []
            if reasons:
                rows.append((split, record["model_id"], ", ".join(reasons)))
        by_split[split] = rows
    merged = []
    for i in range(max(len(rows) for rows in by_split.values())):
        merged += [rows[i] for rows in by_split.values() if i < len(rows)]
    return merged


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--episodes", type=int, default=30)
    parser.add_argument("--out", type=Path, default=Path("results/bench"))
    args = parser.parse_args(argv)

    import maniskill2021
    from maniskill2021.evaluation import load_policy
    from maniskill2021.evaluation.episodes import run_episode

    models = family_models()
    policy = load_policy("user_solution", TASK)
    args.out.mkdir(parents=True, exist_ok=True)
    rows = []
    with open(args.out / "door_families.jsonl", "w") as log:
        for i in range(args.episodes):
            split, model_id, why = models[i % len(models)]
            level = LEVEL_BASE + i
            start = time.perf_counter()
            # an env holding only this model: the level then draws everything but the model
            env = maniskill2021.make(TASK, obs_mode="pointcloud", split=split, objects=f"procedural-v{VERSION}",
                                     reward_mode="sparse", model_ids=[model_id])
            result = run_episode(env, policy, TASK, split, level)
            env.close()
            row = {"episode": i, "split": split, "model_id": model_id, "why": why, "level": level,
                   "success": result.success, "steps": result.steps, "failure": result.failure,
                   "subtask": result.subtask, "seconds": round(time.perf_counter() - start, 1)}
            rows.append(row)
            log.write(json.dumps(row) + "\n")
            log.flush()
            print(f"{i:2d} {split:5s} {model_id} ({why}): {'ok' if result.success else 'FAILED'}", file=sys.stderr)
    solved = sum(r["success"] for r in rows)
    lines = ["| episode | split | model | why it counts | success | steps | ended in / why |", "|---|---|---|---|---|---|---|"]
    lines += [f"| {r['episode']} | {r['split']} | {r['model_id']} | {r['why']} | {'yes' if r['success'] else 'no'} | {r['steps']} "
              f"| {'' if r['success'] else (r['failure'] or r['subtask'])} |" for r in rows]
    lines += ["", f"**{solved} of {len(rows)} solved ({solved / len(rows):.3f})**; {len(models)} second-generation door models "
              f"count; episode i: model i mod {len(models)}, level {LEVEL_BASE} + i."]
    table = "\n".join(lines)
    print(table)
    (args.out / "door_families.md").write_text(table + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
