#!/usr/bin/env python
r"""Train one member of a task's recipe (weights/recipes/<env>.json): the frame-mixing chunk IL net, or the DT
member that starts from it. Writes the checkpoint and its manifest entry (with the member's settings, typed, so
it can be retrained from the entry alone), loss curves and a resumable training state under --run-dir.

    python tools/train_policy.py --recipe weights/recipes/ENV_ID.json --member door_v3_il_s0.pt \
        --run-dir runs/door_v3_il_s0 --resume
(--data defaults to the samples of the recipe's demo sets.)
Ablations override settings and write elsewhere:
    python tools/train_policy.py ... --set chunk=1 --set arm_space=joint --name door_joint.pt --out-dir runs/ablation
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

from maniskill2021 import cli
from submission.learned.recipes import ROOT, RecipeError, demo_arguments, demo_sets, recipe_samples
from submission.learned.trainer import train


def main(argv=None) -> int:
    p = cli.parser(__doc__)
    p.add_argument("--recipe", type=Path, required=True, help="the task's recipe, weights/recipes/<env>.json")
    p.add_argument("--member", help="file name of the member in the recipe")
    p.add_argument("--demo-sets", action="store_true",
                   help="print tools/generate_demos.py's arguments for each demo set of the recipe (one per line) and exit")
    p.add_argument("--data", type=Path, nargs="+", default=None,
                   help="samples.h5 file(s) of the recipe's task, or of tasks sharing its observations and actions "
                        "(default: those of the recipe's demo sets)")
    p.add_argument("--out-dir", type=Path, default=ROOT / "weights",
                   help="weights folder the member and its manifest entry go into (default: the kit's weights/)")
    p.add_argument("--run-dir", type=Path, default=None, help="default runs/<member stem>")
    p.add_argument("--name", default=None, help="write the checkpoint under this file name (ablations)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override one setting of the member (recorded in the manifest entry)")
    p.add_argument("--resume", action="store_true", help="continue from RUN_DIR/training_state.pt")
    p.add_argument("--stop-after", type=float, default=None, metavar="SECONDS",
                   help="end this run at the first checkpoint after SECONDS (continue later with --resume)")
    p.add_argument("--export", action="store_true",
                   help="write the best state so far of RUN_DIR/training_state.pt as the member, without training")
    p.add_argument("--device", default="auto", help="torch device: auto (CUDA when present, else CPU), cpu, cuda")
    args = p.parse_args(argv)
    recipe = json.loads(args.recipe.read_text())
    if args.demo_sets:
        try:
            for s in demo_sets(recipe):
                print(demo_arguments(s, recipe["env_id"]))
        except RecipeError as err:
            print(f"error: {err}", file=sys.stderr)
            return 2
        return 0
    if not args.member:
        p.error("--member is required")
    args.data = args.data or recipe_samples(recipe)
    run_dir = args.run_dir or ROOT / "runs" / Path(args.name or args.member).stem
    try:
        entry = train(args.recipe, args.member, args.data, args.out_dir, run_dir, args.resume, args.overrides,
                      args.device, args.name, args.stop_after, args.export)
    except RecipeError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    return 0 if entry is not None else 3  # 3: stopped early, resumable


if __name__ == "__main__":
    sys.exit(main())
