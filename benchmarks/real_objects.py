#!/usr/bin/env python
"""The HRM on the real-object development set (objects="devset", built by tools/make_real_objects.py), per object.

    python benchmarks/real_objects.py [--levels 4] [--only sai-microwave rs-door] [--out results/real_objects]

Each model of the set runs LEVELS levels (LEVEL_BASE + i: the level draws the robot's placement, the target part,
the joint friction and damping) in an env holding that model alone. Writes <out>/real_objects.md (a table per
object: solved, how the failures ended, its picture), <out>/episodes.jsonl (one line per episode; --resume skips
those) and <out>/pictures/<model>.png (the scene at the first level's start and end, third-person camera).
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
from tqdm import tqdm

from maniskill2021.objects import partnet
from spec2021 import TASKS as REGISTRY
from spec2021 import task_spec

LEVEL_BASE = 100
TASK_OF = {spec.object_category: spec.env_id for spec in REGISTRY.values()}


def devset_models(only: list[str] | None) -> list[tuple[str, str, dict]]:
    """(category, model id, meta entry) of every development-set model (or of `only`)."""
    rows = []
    for category in ("cabinet_door", "cabinet_drawer"):
        for model_id, entry in partnet.model_infos(category, "devset").items():
            if only is None or model_id in only:
                rows.append((category, model_id, entry))
    if only:
        missing = set(only) - {m for _, m, _ in rows}
        if missing:
            raise SystemExit(f"not in the development set: {sorted(missing)}")
    return rows


def picture(frames: list[np.ndarray], path: Path) -> None:
    from PIL import Image

    path.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(np.concatenate(frames, axis=1)).save(path)


def frame(env) -> np.ndarray:
    image = np.asarray(env.unwrapped.render())
    return image.reshape(image.shape[-3:]).astype(np.uint8)


def run_model(category: str, model_id: str, levels: list[int], out: Path, done: set, log) -> list[dict]:
    import maniskill2021
    from maniskill2021.evaluation import load_policy
    from maniskill2021.evaluation.episodes import run_episode

    task = TASK_OF[category]
    env = maniskill2021.make(task, obs_mode="pointcloud", split="train", objects="devset", reward_mode="sparse",
                             model_ids=[model_id], render_mode="rgb_array")
    policy = load_policy("hrm", task)
    rows = []
    try:
        for level in levels:
            if (model_id, level) in done:
                continue
            start = time.perf_counter()
            first_level = level == levels[0]
            result = run_episode(env, policy, task, "train", level)
            if first_level:  # the start again (the reset is deterministic) and the end, side by side
                end = frame(env)
                env.reset(seed=level)
                picture([frame(env), end], out / "pictures" / f"{model_id}.png")
            row = {"model_id": model_id, "category": category, "level": level, "success": result.success,
                   "steps": result.steps, "subtask": result.subtask, "failure": result.failure,
                   "error": result.error, "opening_mode": policy.status.get("opening_mode"),
                   "seconds": round(time.perf_counter() - start, 1)}
            rows.append(row)
            log.write(json.dumps(row) + "\n")
            log.flush()
    finally:
        env.close()
    return rows


def opened_by(rows: list[dict]) -> str:
    """The opening modes of the solved episodes, with their counts (the mode of the attempt that won each)."""
    modes: dict = {}
    for r in rows:
        if r["success"]:
            mode = r.get("opening_mode") or "?"
            modes[mode] = modes.get(mode, 0) + 1
    return ", ".join(f"{mode} {n}" for mode, n in sorted(modes.items(), key=lambda x: -x[1])) or "-"


def table(models: list[tuple[str, str, dict]], rows: list[dict], levels: int) -> str:
    lines = ["| object | task | what it is | solved | opened by | how the others ended | picture (start, end) |",
             "|---|---|---|---|---|---|---|"]
    totals = {}
    for category, model_id, entry in models:
        mine = [r for r in rows if r["model_id"] == model_id]
        solved = sum(r["success"] for r in mine)
        ends = {}
        for r in mine:
            if not r["success"]:
                why = r["error"] or r["failure"] or f"ran out of time in {r['subtask']}"
                ends[why] = ends.get(why, 0) + 1
        totals.setdefault(category, [0, 0])
        totals[category][0] += solved
        totals[category][1] += len(mine)
        how = "; ".join(f"{why} ({n})" for why, n in sorted(ends.items(), key=lambda x: -x[1])) or "-"
        lines.append(f"| {model_id} | {task_spec(TASK_OF[category]).name} | {entry.get('describe', '')} "
                     f"| {solved}/{len(mine)} | {opened_by(mine)} | {how} | ![{model_id}](pictures/{model_id}.png) |")
    lines.append("")
    for category, (solved, count) in totals.items():
        rate = solved / count if count else 0.0
        lines.append(f"- {task_spec(TASK_OF[category]).name}: **{solved} of {count} ({rate:.3f})**")
    lines.append(f"\n{levels} levels per object ({LEVEL_BASE}+i), HRM (`--policy hrm`), objects='devset'.")
    return "\n".join(lines)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--levels", type=int, default=4)
    p.add_argument("--only", nargs="+", default=None, help="these model ids only")
    p.add_argument("--out", type=Path, default=Path("results/real_objects"))
    p.add_argument("--resume", action="store_true", help="skip the episodes already in OUT/episodes.jsonl")
    args = p.parse_args(argv)
    models = devset_models(args.only)
    args.out.mkdir(parents=True, exist_ok=True)
    log_path = args.out / "episodes.jsonl"
    rows = [json.loads(line) for line in log_path.read_text().splitlines() if line.strip()] if args.resume and log_path.exists() else []
    done = {(r["model_id"], r["level"]) for r in rows}
    levels = [LEVEL_BASE + i for i in range(args.levels)]
    with open(log_path, "a" if args.resume else "w") as log:
        for category, model_id, _ in tqdm(models, desc="objects", unit="object"):
            rows += run_model(category, model_id, levels, args.out, done, log)
    text = table(models, rows, args.levels)
    (args.out / "real_objects.md").write_text(text + "\n")
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
