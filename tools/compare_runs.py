#!/usr/bin/env python
"""One leaderboard-layout table from several evaluator result folders (one row per run), e.g. Table 1:

    python tools/compare_runs.py results/eval_il results/eval_dt results/eval_ensemble --out table1.md
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from maniskill2021.evaluation.report import comparison_table

ROOT = Path(__file__).resolve().parents[1]


def load_run(folder: Path) -> tuple[str, dict]:
    path = folder / "results.json"
    if not path.exists():
        raise SystemExit(f"{folder} has no results.json (run tools/local_eval.py --out {folder} first)")
    summary = json.loads(path.read_text())
    return summary.get("config", {}).get("policy", folder.name), summary


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("runs", type=Path, nargs="+")
    p.add_argument("--labels", nargs="+", default=None, help="row labels (default: each run's --policy)")
    p.add_argument("--out", type=Path, default=None, help="also write the table to this Markdown file")
    args = p.parse_args(argv)
    rows = [load_run(r) for r in args.runs]
    if args.labels:
        if len(args.labels) != len(rows):
            raise SystemExit(f"{len(args.labels)} labels for {len(rows)} runs")
        rows = [(label, summary) for label, (_, summary) in zip(args.labels, rows)]
    counts = {k: v for _, s in rows for k, v in s.get("episodes", {}).items()}
    table = comparison_table(rows)
    note = f"\n\nEpisodes per split: {min(counts.values()) if counts else 0}-{max(counts.values()) if counts else 0}."
    print(table + note)
    if args.out:
        args.out.write_text(table + note + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
