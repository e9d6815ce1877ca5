#!/usr/bin/env python
"""Where a demo episode's seconds go, and how many updates per second a member trains at.

    python benchmarks/demo_throughput.py --env PushChair-v0 --levels 5000 5001 5002
    python benchmarks/demo_throughput.py --env OpenCabinetDrawer-v0 --levels 5000 --train \\
        weights/recipes/OpenCabinetDrawer-v0.json drawer_v3_il_s0.pt demos/OpenCabinetDrawer-v0-v3/samples.h5 --updates 200

Demos: tools/generate_demos.py's own rollout (the HRM on the train split, the 2021 robot, point samples recorded)
on the given demo levels, after a warm-up episode on the first that builds the env. Each step's share is split into
the env's reset (a fresh scene per episode, spread over its steps), the env's step (physics, the cameras, the point
cloud), the HRM's decision, the point sample the member trains on, and the rest (the env state kept for replay,
bookkeeping). Training: the trainer on one samples file for --updates updates of a
recipe member (written under a scratch folder, never into weights/): its one-off data preparation, and updates
per second of the update loop alone (validation left out). On a shared machine both drift: compare runs made
side by side, and say what else ran.

Writes OUT/demo_throughput.md and .json (default OUT: results/bench).
"""
from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

PARTS = ("env reset", "env step", "HRM decision", "point sample", "the rest")


class Clock:
    """Seconds spent in wrapped calls, by part."""

    def __init__(self):
        self.seconds, self.calls = defaultdict(float), defaultdict(int)

    def wrap(self, part: str, fn):
        def timed(*args, **kwargs):
            start = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                self.seconds[part] += time.perf_counter() - start
                self.calls[part] += 1
        return timed


def demo_parts(env_id: str, levels: list[int], objects: str) -> dict:
    """Seconds per episode and ms per step of each part, over the levels' demo rollouts."""
    from submission.learned import sample_file
    from tools import generate_demos

    def job(level):
        return (env_id, level, "hrm", 0.0, None, 0.0, True, (None, "2021", objects), None)

    generate_demos.rollout(job(levels[0]))  # builds the env and the HRM: not a demo's cost
    clock, state = Clock(), generate_demos._state
    env, policy = state["env"], state["policy"]
    env.reset, env.step = clock.wrap("env reset", env.reset), clock.wrap("env step", env.step)
    policy.act = clock.wrap("HRM decision", policy.act)
    add = sample_file.EpisodeSampler.add
    sample_file.EpisodeSampler.add = clock.wrap("point sample", add)
    episodes, steps, total = [], 0, 0.0
    try:
        for level in levels:
            start = time.perf_counter()
            result = generate_demos.rollout(job(level))
            seconds = time.perf_counter() - start
            n = len(result["actions"])
            episodes.append({"level": level, "steps": n, "seconds": round(seconds, 2), "success": bool(result["success"][-1]) if n else False})
            steps, total = steps + n, total + seconds
    finally:
        sample_file.EpisodeSampler.add = add
    timed = {part: clock.seconds[part] for part in PARTS[:-1]}
    timed["the rest"] = total - sum(timed.values())
    return {"env_id": env_id, "objects": objects, "episodes": episodes, "steps": steps,
            "seconds_per_episode": round(total / len(levels), 2),
            "ms_per_step": {part: round(1e3 * s / max(steps, 1), 2) for part, s in timed.items()}}


def training_rate(recipe: Path, member: str, samples: Path, updates: int) -> dict:
    """Data preparation seconds and updates per second of one recipe member, trained in a scratch folder."""
    from submission.learned import trainer, training

    clock = Clock()
    prepare, step = trainer.prepare_chunk_data, training.train_step
    trainer.prepare_chunk_data = clock.wrap("preparation", prepare)
    training.train_step = clock.wrap("update", step)
    try:
        with tempfile.TemporaryDirectory() as scratch:
            trainer.train(recipe, member, [samples], Path(scratch) / "weights", Path(scratch) / "run", False,
                          [f"iters={updates}", f"eval_every={updates}"], "cpu", save_as="benchmark.pt")
    finally:
        trainer.prepare_chunk_data, training.train_step = prepare, step
    return {"member": member, "samples": str(samples), "updates": clock.calls["update"],
            "preparation_s": round(clock.seconds["preparation"], 1),
            "updates_per_s": round(clock.calls["update"] / clock.seconds["update"], 2)}


def markdown(result: dict) -> str:
    demo = result["demos"]
    lines = [f"# Demo throughput: {demo['env_id']} ({demo['objects']})", "",
             f"`python benchmarks/demo_throughput.py {result['command']}`", "",
             f"{len(demo['episodes'])} demo episodes, {demo['steps']} steps: **{demo['seconds_per_episode']} s per episode**", "",
             "| part | ms per step |", "|---|---|"]
    lines += [f"| {part} | {ms} |" for part, ms in demo["ms_per_step"].items()]
    lines += ["", "| level | steps | seconds | success |", "|---|---|---|---|"]
    lines += [f"| {e['level']} | {e['steps']} | {e['seconds']} | {e['success']} |" for e in demo["episodes"]]
    if result.get("training"):
        t = result["training"]
        lines += ["", f"Training `{t['member']}` on {t['samples']}: data preparation {t['preparation_s']} s, "
                      f"**{t['updates_per_s']} updates per second** over {t['updates']} updates."]
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--env", required=True)
    p.add_argument("--levels", type=int, nargs="+", default=[5000, 5001])
    p.add_argument("--objects", default="procedural-v3")
    p.add_argument("--train", nargs=3, metavar=("RECIPE", "MEMBER", "SAMPLES"), help="also time a member's training")
    p.add_argument("--updates", type=int, default=200)
    p.add_argument("--out", type=Path, default=ROOT / "results" / "bench")
    args = p.parse_args(argv)
    from maniskill2021.levels import demo_level_conflict

    conflicts = [c for c in (demo_level_conflict(level, 1) for level in args.levels) if c]
    if conflicts:
        p.error(conflicts[0])
    result = {"command": " ".join(sys.argv[1:] if argv is None else argv), "demos": demo_parts(args.env, args.levels, args.objects)}
    if args.train:
        recipe, member, samples = args.train
        result["training"] = training_rate(Path(recipe), member, Path(samples), args.updates)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "demo_throughput.json").write_text(json.dumps(result, indent=1) + "\n")
    (args.out / "demo_throughput.md").write_text(markdown(result))
    print(markdown(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
