"""Score sheet in the 2021 leaderboard layout, from per-episode results."""
from __future__ import annotations

from collections import defaultdict

LEADERBOARD_ORDER = ("MoveBucket-v0", "OpenCabinetDoor-v0", "OpenCabinetDrawer-v0", "PushChair-v0")
SHORT_NAMES = {"MoveBucket-v0": "MoveBucket", "OpenCabinetDoor-v0": "OpenDoor", "OpenCabinetDrawer-v0": "OpenDrawer",
               "PushChair-v0": "PushChair"}
SPLITS = ("train", "test")


def summarize(episodes: list[dict]) -> dict:
    """per_split: {"<env_id>/<split>": success rate}; final_score: mean over the splits present."""
    groups = defaultdict(list)
    for ep in episodes:
        groups[f"{ep['env_id']}/{ep['split']}"].append(ep)
    per_split = {k: sum(e["success"] for e in v) / len(v) for k, v in sorted(groups.items())}
    counts = {k: len(v) for k, v in sorted(groups.items())}
    errors = {k: sum(e.get("error") is not None for e in v) for k, v in sorted(groups.items())}
    flags = {}
    for k, v in sorted(groups.items()):
        keys = sorted({f for e in v for f in e.get("eval_info", {})})
        flags[k] = {f: sum(bool(e.get("eval_info", {}).get(f)) for e in v) / len(v) for f in keys}
    final = sum(per_split.values()) / len(per_split) if per_split else 0.0
    return {"final_score": final, "per_split": per_split, "episodes": counts, "errors": errors, "flags": flags}


def leaderboard_columns(summary: dict) -> list[tuple[str, float | None]]:
    cols = []
    for split in SPLITS:
        for env_id in LEADERBOARD_ORDER:
            cols.append((f"{SHORT_NAMES[env_id]} {split.capitalize()}", summary["per_split"].get(f"{env_id}/{split}")))
    cols.append(("Final", summary["final_score"]))
    return cols


def markdown_table(summary: dict) -> str:
    return comparison_table([("", summary)], label_header=None)


def comparison_table(rows: list[tuple[str, dict]], label_header: str | None = "policy") -> str:
    """Leaderboard-layout Markdown with one row per (label, summary), like the paper's Table 1."""
    cols = leaderboard_columns(rows[0][1])
    lead = [label_header] if label_header is not None else []
    lines = ["| " + " | ".join(lead + [c for c, _ in cols]) + " |", "|" + "---|" * (len(cols) + len(lead))]
    for label, summary in rows:
        values = ["-" if v is None else f"{v:.3f}" for _, v in leaderboard_columns(summary)]
        lines.append("| " + " | ".join(([label] if label_header is not None else []) + values) + " |")
    return "\n".join(lines)


def text_table(summary: dict) -> str:
    cols = leaderboard_columns(summary)
    widths = [max(len(c), 6) for c, _ in cols]
    head = "  ".join(c.rjust(w) for (c, _), w in zip(cols, widths))
    row = "  ".join(("-" if v is None else f"{v:.3f}").rjust(w) for (_, v), w in zip(cols, widths))
    return head + "\n" + row
