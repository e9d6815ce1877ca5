#!/usr/bin/env python
"""Ship a task's members from another weights folder (e.g. a training run's `--out-dir`) into weights/.

    python tools/ship_members.py --from /scratch/weights --env ENV_ID                # replace the task's members
    python tools/ship_members.py --from /scratch/weights --env ENV_ID --keep-old     # add them beside the old ones

The files are copied and checked against their sha256; the task's entries in weights/manifest.json are replaced
(the old files of the task are deleted unless --keep-old), and the task's entry in weights/probe_actions.json is
recorded again, since its shipped actions have changed (the other tasks' entries stay as recorded). What moves is
what each member's recipe ships: a member its recipe marks "ship": false (trained only as a later member's start)
stays behind. The members that move must load and act together (a broken file is refused before anything in
weights/ changes).
"""
from __future__ import annotations

import json
import shutil
import sys
import tempfile
from pathlib import Path

from maniskill2021 import cli
from spec2021 import task_name
from submission.learned.checkpoints import MANIFEST, WEIGHTS_DIR, WeightsError, members_for, read_manifest, sha256_of
from submission.learned.recipes import ROOT, RecipeError, member_from_recipe, shipped_members


def ship(source: Path, task: str, weights_dir: Path = WEIGHTS_DIR, keep_old: bool = False) -> list[str]:
    from submission.learned.ensemble import EnsemblePolicy
    from submission.learned.probe import record_task_probes

    task = task_name(task)
    trained = members_for(task, source)
    shipped = shipped_by_recipes(trained)
    new = [entry for entry in trained if entry["recipe"]["member"] in shipped]
    if not new:
        raise WeightsError(f"{source / MANIFEST} lists no enabled members of {task} that their recipe ships")
    missing = shipped - {entry["recipe"]["member"] for entry in trained}
    if missing:
        raise WeightsError(f"the recipe ships {sorted(missing)}, which {source / MANIFEST} does not list: train them first")
    with tempfile.TemporaryDirectory() as staging:  # exactly what moves, loaded together: sha256, config, state dict
        for entry in new:
            shutil.copy2(source / entry["file"], Path(staging) / entry["file"])
        (Path(staging) / MANIFEST).write_text(json.dumps({"members": new}))
        EnsemblePolicy(task, weights_dir=Path(staging))
    manifest = read_manifest(weights_dir)
    old = [m for m in manifest["members"] if m.get("task") == task]
    names = {m["file"] for m in new}
    for entry in new:
        shutil.copy2(source / entry["file"], weights_dir / entry["file"])
        if sha256_of(weights_dir / entry["file"]) != entry["sha256"]:
            raise WeightsError(f"copy of {entry['file']} does not match its sha256")
    kept = [m for m in manifest["members"] if m.get("task") != task or (keep_old and m["file"] not in names)]
    manifest["members"] = kept + new
    (weights_dir / MANIFEST).write_text(json.dumps(manifest, indent=1) + "\n")
    if not keep_old:
        for entry in old:
            if entry["file"] not in names:
                (weights_dir / entry["file"]).unlink(missing_ok=True)
    record_task_probes(task, weights_dir)
    return sorted(names)


def recipe_of(entry: dict) -> dict:
    """The recipe a member's manifest entry names (its path as this checkout has it)."""
    recorded = entry.get("recipe")
    if not recorded:
        raise WeightsError(f"{entry['file']} names no recipe: only a recipe's member can be shipped")
    try:
        return json.loads((ROOT / recorded["path"]).read_text())
    except (OSError, ValueError) as err:
        raise WeightsError(f"{entry['file']}: its recipe {recorded['path']} cannot be read: {err}") from None


def shipped_by_recipes(entries: list[dict]) -> set[str]:
    """The member names the entries' recipes ship; each entry's member must be one of its recipe's."""
    recipes = [(entry, recipe_of(entry)) for entry in entries]
    for entry, recipe in recipes:
        try:
            member_from_recipe(recipe, entry["recipe"]["member"])
        except RecipeError as err:
            raise WeightsError(f"{entry['file']}: {err}") from None
    try:
        return {m["file"] for _, recipe in recipes for m in shipped_members(recipe)}
    except RecipeError as err:
        raise WeightsError(str(err)) from None


def main(argv=None) -> int:
    p = cli.parser(__doc__)
    p.add_argument("--from", dest="source", type=Path, required=True, help="weights folder with its own manifest.json")
    cli.add_env_argument(p, help_text="the task whose members move")
    p.add_argument("--weights", type=Path, default=WEIGHTS_DIR, help="the weights folder they move into (default: the kit's weights/)")
    p.add_argument("--keep-old", action="store_true", help="keep the task's current members")
    args = p.parse_args(argv)
    try:
        shipped = ship(args.source, args.env, args.weights, args.keep_old)
    except WeightsError as err:
        print(f"error: {err}", file=sys.stderr)
        return 1
    print(f"shipped {', '.join(shipped)} into {args.weights} (manifest and probe actions updated)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
