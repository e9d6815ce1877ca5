#!/usr/bin/env python
"""One leaderboard-layout table from several evaluator result folders (one row per run), e.g. Table 1:

    python tools/compare_runs.py results/eval_il results/eval_dt results/eval_ensemble --out table1.md
    python tools/compare_runs.py results/eval_il results/eval_ensemble --by-object     # solved per object family

--by-object adds a table of episodes solved per (task, split, object family): for the procedural objects a
family is the layout and the handle styles of the model's target parts (e.g. "double_door, knob"), which tells
whether a policy fails on a held-out layout or handle style; for other object sources it is the model id.
"""
from __future__ import annotations

import argparse
import json
import sys
from functools import lru_cache
from pathlib import Path

from maniskill2021.evaluation.report import comparison_table, family_table

ROOT = Path(__file__).resolve().parents[1]


def load_run(folder: Path) -> tuple[str, dict]:
    path = folder / "results.json"
    if not path.exists():
        raise SystemExit(f"{folder} has no results.json (run tools/local_eval.py --out {folder} first)")
    summary = json.loads(path.read_text())
    return summary.get("config", {}).get("policy", folder.name), summary


def load_episodes(folder: Path) -> list[dict]:
    path = folder / "episodes.jsonl"
    if not path.exists():
        raise SystemExit(f"{folder} has no episodes.jsonl")
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


@lru_cache(maxsize=None)  # one lookup per model, not per episode
def procedural_family(task: str, split: str, model_id: str, version: int) -> str:
    """"<layout>, <target handle styles>" of a procedural model."""
    from maniskill2021.objects import procedural

    record = procedural.find_record(task, split, model_id, version)
    info = procedural.split_info(task, split, version).get(model_id, {})
    styles = sorted({t["handle_style"] for t in info.get("target_links", []) if t.get("handle_style")})
    return ", ".join([record["variation"]] + styles)


def family_namer(summary: dict):
    """family_of(episode) for the object source a run was evaluated on."""
    config = summary.get("config", {})
    if not str(config.get("objects", "procedural")).startswith("procedural"):
        return lambda ep: ep["model_id"]
    version = config.get("splits_version")
    return lambda ep: procedural_family(ep["env_id"], ep["split"], ep["model_id"], version)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("runs", type=Path, nargs="+")
    p.add_argument("--labels", nargs="+", default=None, help="row labels (default: each run's --policy)")
    p.add_argument("--out", type=Path, default=None, help="also write the table to this Markdown file")
    p.add_argument("--by-object", action="store_true", help="add episodes solved per object family")
    args = p.parse_args(argv)
    rows = [load_run(r) for r in args.runs]
    if args.labels:
        if len(args.labels) != len(rows):
            raise SystemExit(f"{len(args.labels)} labels for {len(rows)} runs")
        rows = [(label, summary) for label, (_, summary) in zip(args.labels, rows)]
    labels = [label for label, _ in rows]
    if len(set(labels)) < len(labels):  # e.g. two ensemble runs: tell them apart by their folders
        if args.labels:
            raise SystemExit(f"--labels repeat: {args.labels}")
        rows = [(folder.name, summary) for folder, (_, summary) in zip(args.runs, rows)]
    counts = {k: v for _, s in rows for k, v in s.get("episodes", {}).items()}
    table = comparison_table(rows)
    note = f"\n\nEpisodes per split: {min(counts.values()) if counts else 0}-{max(counts.values()) if counts else 0}."
    if args.by_object:
        namer = family_namer(rows[0][1])
        families = family_table([(label, load_episodes(folder)) for folder, (label, _) in zip(args.runs, rows)], namer)
        note += "\n\nEpisodes solved per object family (layout, target handle styles):\n\n" + families
    print(table + note)
    if args.out:
        args.out.write_text(table + note + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
