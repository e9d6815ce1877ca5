"""Every shipped member is what its recipe (weights/recipes/<env>.json) makes: scripts/train_weights.sh ENV
rebuilds exactly the members weights/manifest.json ships for ENV."""
import copy
import json
from pathlib import Path

import pytest

from spec2021 import task_spec
from submission.learned.checkpoints import WEIGHTS_DIR, read_manifest
from tools.train_policy import demo_arguments, demo_sets, recipe_digest

ROOT = Path(__file__).resolve().parents[1]
RECIPES = ROOT / "weights" / "recipes"
# The first recipe's MoveBucket members (single-step nets, no recipe entry) ship until the chunk members of
# weights/recipes/MoveBucket-v0.json replace them; every other member must match its recipe.
FIRST_RECIPE_MEMBERS = {"movebucket_il_s0.pt", "movebucket_dt_s0.pt"}

SHIPPED = [e for e in read_manifest(WEIGHTS_DIR)["members"] if e["file"] not in FIRST_RECIPE_MEMBERS]


def recipe_of(task: str) -> dict:
    return json.loads((RECIPES / f"{task_spec(task).env_id}.json").read_text())


@pytest.mark.parametrize("entry", SHIPPED, ids=[e["file"] for e in SHIPPED])
def test_a_shipped_member_is_its_recipe_entry(entry):
    assert entry["recipe"]["path"] == f"weights/recipes/{task_spec(entry['task']).env_id}.json"
    assert entry["recipe"]["member"] == entry["file"], "a member ships under its recipe name"
    recipe = recipe_of(entry["task"])
    assert entry["recipe"]["sha256"] == recipe_digest(recipe, entry["file"]), (
        f"{entry['file']}: the recipe entry changed since it was trained (retrain it, or restore the recipe)")
    assert entry["overrides"] == [], "a member trained with --set overrides is an ablation, not the recipe's member"
    assert entry["code"]["commit"], "the code commit it was trained at"
    assert entry["demo_arm_dynamics"] == {s["arm_dynamics"] for s in demo_sets(recipe)}.pop()


@pytest.mark.parametrize("task", sorted({e["task"] for e in SHIPPED}))
def test_a_recipe_lists_exactly_the_shipped_members(task):
    shipped = {e["file"] for e in read_manifest(WEIGHTS_DIR)["members"] if e["task"] == task}
    assert {m["file"] for m in recipe_of(task)["members"]} == shipped


RECIPE = {"env_id": "PushChair-v0",
          "demos": [{"out": "demos/a", "episodes": 10, "level_base": 5000, "noise": 0.0},
                    {"out": "demos/b", "episodes": 10, "level_base": 8000, "noise": 0.05, "object_draws": [30, 299]}],
          "members": [{"file": "a_il.pt", "kind": "il", "settings": {"iters": 10}},
                      {"file": "a_dt.pt", "kind": "dt", "init": "a_il.pt", "settings": {"iters": 5}},
                      {"file": "b_il.pt", "kind": "il", "settings": {"iters": 20}}]}


def changed(path: tuple, value) -> dict:
    recipe = copy.deepcopy(RECIPE)
    node = recipe
    for key in path[:-1]:
        node = node[key]
    node[path[-1]] = value
    return recipe


def test_a_members_digest_covers_its_demos_its_entry_and_the_members_it_starts_from():
    dt = recipe_digest(RECIPE, "a_dt.pt")
    assert recipe_digest(changed(("members", 2, "settings", "iters"), 30), "a_dt.pt") == dt  # another member
    assert recipe_digest(changed(("members", 1, "settings", "iters"), 6), "a_dt.pt") != dt
    assert recipe_digest(changed(("members", 0, "settings", "iters"), 11), "a_dt.pt") != dt  # the IL it starts from
    assert recipe_digest(changed(("demos", 1, "noise"), 0.1), "a_dt.pt") != dt
    # a key left at its default is the same recipe as the key written out
    assert recipe_digest(changed(("demos", 0, "arm_dynamics"), "2021"), "a_dt.pt") == dt
    assert recipe_digest(changed(("demos", 0, "arm_dynamics"), "mani_skill3"), "a_dt.pt") != dt


def test_demo_sets_become_generate_demos_arguments_and_bad_sets_are_refused():
    first, second = demo_sets(RECIPE)
    assert demo_arguments(first) == "--out demos/a --episodes 10 --level-base 5000 --noise 0.0 --arm-dynamics 2021"
    assert demo_arguments(second).endswith("--noise 0.05 --arm-dynamics 2021 --object-draws 30-299")
    with pytest.raises(SystemExit, match="unknown keys"):
        demo_sets(changed(("demos", 0, "objects"), "partnet"))
    with pytest.raises(SystemExit, match="share levels"):
        demo_sets(changed(("demos", 1, "level_base"), 5005))
    with pytest.raises(SystemExit, match="no member"):
        recipe_digest(RECIPE, "c_il.pt")
