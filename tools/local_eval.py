#!/usr/bin/env python
"""Local evaluator that scores a policy the way the 2021 leaderboard did.

For each task and split (train objects, held-out test objects) it runs N episodes on the fixed levels
train: 1000..1000+N-1, test: 2000..2000+N-1 (a level is the reset seed; it picks the object and the
placement), takes the success rate per split, and the final score = the mean of the 8 rates.

    python tools/local_eval.py --policy user_solution --episodes 20 --out results/eval_hrm
    python tools/local_eval.py --policy hrm --tasks PushChair-v0 --splits test --episodes 5 --workers 2
    python tools/local_eval.py --solution-dir /path/to/other_entry --out results/other    # any 2021 user_solution.py

Writes into --out: episodes.jsonl (one line per episode, appended as they finish; --resume skips those),
results.csv, results.json (final_score, per_split, ...), results.md, error.log, and with --video an MP4 per
episode under videos/.
"""
from __future__ import annotations

import argparse
import csv
import json
import multiprocessing as mp
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from maniskill2021.evaluation import POLICY_KINDS, levels_for, summarize  # noqa: E402
from maniskill2021.evaluation.report import LEADERBOARD_ORDER, markdown_table, text_table  # noqa: E402

ALL_TASKS = list(LEADERBOARD_ORDER)
ALL_SPLITS = ["train", "test"]

_worker_state: dict = {}


def episode_key(env_id: str, split: str, level: int) -> str:
    return f"{env_id}/{split}/{level}"


def plan_jobs(tasks, splits, episodes: int) -> list[tuple[str, str, int]]:
    return [(t, s, lv) for t in tasks for s in splits for lv in levels_for(s, episodes)]


def load_done(path: Path) -> dict[str, dict]:
    done = {}
    if path.exists():
        for line in path.read_text().splitlines():
            line = line.strip()
            if not line:
                continue
            try:
                ep = json.loads(line)
            except json.JSONDecodeError:
                continue  # a line cut by a killed run: that episode is simply redone
            done[episode_key(ep["env_id"], ep["split"], ep["level"])] = ep
    return done


def _worker_init(config: dict) -> None:
    _worker_state.clear()
    _worker_state["config"] = config


def _env_and_policy(env_id: str, split: str):
    import maniskill2021
    from maniskill2021.evaluation import load_policy

    cfg = _worker_state["config"]
    key = (env_id, split)
    if _worker_state.get("env_key") != key:
        if "env" in _worker_state:
            _worker_state["env"].close()
        _worker_state["env"] = maniskill2021.make(env_id, obs_mode="pointcloud", split=split, objects=cfg["objects"],
                                                  render_mode="rgb_array" if cfg["video"] else None)
        _worker_state["env_key"] = key
    if _worker_state.get("policy_key") != env_id:
        solution_dir = Path(cfg["solution_dir"]) if cfg["solution_dir"] else None
        _worker_state["policy"] = load_policy(cfg["policy"], env_id, solution_dir)
        _worker_state["policy_key"] = env_id
    return _worker_state["env"], _worker_state["policy"]


def run_job(job: tuple[str, str, int]) -> dict:
    from maniskill2021.evaluation import EpisodeResult, run_episode

    env_id, split, level = job
    cfg = _worker_state["config"]
    try:
        env, policy = _env_and_policy(env_id, split)
    except Exception as err:  # e.g. a user_solution that fails to import: recorded, the run goes on
        import traceback

        _worker_state.pop("policy_key", None)
        return EpisodeResult(env_id, split, level, error=f"{type(err).__name__}: {err}", traceback=traceback.format_exc()).to_json()
    frames = [] if cfg["video"] else None
    result = run_episode(env, policy, env_id, split, level, max_steps=cfg["max_steps"], frames=frames)
    if frames:
        import imageio

        out = Path(cfg["out"]) / "videos" / f"{env_id}_{split}_{level}.mp4"
        out.parent.mkdir(parents=True, exist_ok=True)
        imageio.mimsave(out, frames, fps=20)
    return result.to_json()


def write_reports(out: Path, episodes: list[dict], config: dict) -> dict:
    summary = summarize(episodes)
    summary["config"] = config
    (out / "results.json").write_text(json.dumps(summary, indent=1))
    with open(out / "results.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["env_id", "split", "episodes", "success_rate", "errors"])
        for key, rate in summary["per_split"].items():
            env_id, split = key.split("/")
            w.writerow([env_id, split, summary["episodes"][key], f"{rate:.4f}", summary["errors"][key]])
    failures = {}
    for ep in episodes:
        if not ep["success"]:
            reason = ep.get("error") or ep.get("failure") or (f"no success, ended in {ep['subtask']}" if ep.get("subtask") else "no success")
            failures.setdefault(f"{ep['env_id']}/{ep['split']}", {}).setdefault(reason, 0)
            failures[f"{ep['env_id']}/{ep['split']}"][reason] += 1
    lines = [f"# Local evaluation: policy `{config['policy']}`", "", markdown_table(summary), "",
             f"Episodes per split: {sorted(set(summary['episodes'].values()))}; levels train 1000+i, test 2000+i; "
             f"objects: {config['objects']}.", "", "## Failures", ""]
    for key, reasons in sorted(failures.items()):
        lines.append(f"- {key}: " + "; ".join(f"{r} ({n})" for r, n in sorted(reasons.items(), key=lambda x: -x[1])))
    if not failures:
        lines.append("- none")
    (out / "results.md").write_text("\n".join(lines) + "\n")
    with open(out / "error.log", "w") as f:
        for ep in episodes:
            if ep.get("error"):
                f.write(f"Error evaluating user policy on {ep['env_id']} {ep['split']} level {ep['level']}: {ep['error']}\n{ep['traceback']}\n")
    return summary


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--policy", default="user_solution", choices=POLICY_KINDS)
    p.add_argument("--solution-dir", type=Path, default=None, help="folder with a 2021-style user_solution.py")
    p.add_argument("--tasks", nargs="+", default=ALL_TASKS, choices=ALL_TASKS)
    p.add_argument("--splits", nargs="+", default=ALL_SPLITS, choices=ALL_SPLITS)
    p.add_argument("--episodes", type=int, default=20, help="episodes per split")
    p.add_argument("--objects", default="procedural", choices=["procedural", "partnet"])
    p.add_argument("--max-steps", type=int, default=None, help="cap steps per episode (smoke tests)")
    p.add_argument("--workers", type=int, default=1)
    p.add_argument("--ray", default=None, metavar="ADDRESS",
                   help="run episodes as Ray tasks: 'local' starts a local cluster, else a cluster address (e.g. auto, ray://host:10001)")
    p.add_argument("--resume", action="store_true", help="skip episodes already in OUT/episodes.jsonl")
    p.add_argument("--video", action="store_true", help="write an MP4 per episode (third-person camera)")
    p.add_argument("--out", type=Path, default=Path("results/eval"))
    args = p.parse_args(argv)
    if args.solution_dir is not None:
        args.policy = "user_solution"

    from tqdm import tqdm

    args.out.mkdir(parents=True, exist_ok=True)
    log_path = args.out / "episodes.jsonl"
    done = load_done(log_path) if args.resume else {}
    if not args.resume and log_path.exists():
        log_path.unlink()
    jobs = plan_jobs(args.tasks, args.splits, args.episodes)
    todo = [j for j in jobs if episode_key(*j) not in done]
    config = {"policy": args.policy, "solution_dir": str(args.solution_dir) if args.solution_dir else None,
              "episodes": args.episodes, "objects": args.objects, "max_steps": args.max_steps, "video": args.video,
              "out": str(args.out), "tasks": args.tasks, "splits": args.splits}
    results = [done[episode_key(*j)] for j in jobs if episode_key(*j) in done]
    start = time.time()
    with open(log_path, "a") as log, tqdm(total=len(jobs), initial=len(results), desc="episodes", unit="ep") as bar:
        def record(ep: dict) -> None:
            results.append(ep)
            log.write(json.dumps(ep) + "\n")
            log.flush()
            ok = sum(e["success"] for e in results)
            bar.set_postfix_str(f"success {ok}/{len(results)}")
            bar.update(1)

        if args.ray:
            from maniskill2021.evaluation.ray_backend import run_on_ray

            for ep in run_on_ray(args.ray, todo, config, args.workers, ROOT):
                record(ep)
        elif args.workers <= 1:
            _worker_init(config)
            for job in todo:
                record(run_job(job))
        else:
            # one task's jobs stay together so each worker rebuilds its env rarely
            with mp.get_context("spawn").Pool(args.workers, initializer=_worker_init, initargs=(config,)) as pool:
                for ep in pool.imap_unordered(run_job, todo, chunksize=max(1, min(5, len(todo) // (4 * args.workers) or 1))):
                    record(ep)
    summary = write_reports(args.out, results, config)
    print(text_table(summary))
    print(f"\n{len(results)} episodes ({len(todo)} run now) in {time.time() - start:.0f} s; "
          f"errors: {sum(summary['errors'].values())}; results in {args.out}/ (results.md, results.json, episodes.jsonl)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
