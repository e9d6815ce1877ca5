"""Every shipped member is what its recipe (weights/recipes/<env>.json) makes: scripts/train_weights.sh ENV
rebuilds exactly the members weights/manifest.json ships for ENV."""
import copy
import json
from pathlib import Path

import pytest

from spec2021 import TASKS, task_spec
from submission.learned.checkpoints import WEIGHTS_DIR, read_manifest
from submission.learned.recipes import RecipeError, demo_arguments, demo_sets, recipe_digest, shipped_members

ROOT = Path(__file__).resolve().parents[1]
RECIPES = ROOT / "weights" / "recipes"
SHIPPED = read_manifest(WEIGHTS_DIR)["members"]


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
    assert task in {spec.name for spec in TASKS.values()}
    shipped = {e["file"] for e in read_manifest(WEIGHTS_DIR)["members"] if e["task"] == task}
    assert {m["file"] for m in shipped_members(recipe_of(task))} == shipped


def test_recipe_demo_sets_default_to_the_task_folder_and_may_not_share_levels():
    from submission.learned.recipes import DEMO_SET_DEFAULTS, recipe_samples

    one = {"env_id": "OpenCabinetDoor-v0", "demos": {"episodes": 250, "level_base": 5000, "noise": 0.0}}
    assert demo_sets(one) == [{"episodes": 250, "level_base": 5000, "noise": 0.0, "out": "demos/OpenCabinetDoor-v0",
                               **DEMO_SET_DEFAULTS}]
    clean = {"out": "demos/a", "episodes": 250, "level_base": 5000, "noise": 0.0}
    dart = {"out": "demos/b", "episodes": 250, "level_base": 8000, "noise": 0.05}
    two = {"env_id": "OpenCabinetDoor-v0", "demos": [clean, dart]}
    assert [p.relative_to(ROOT).as_posix() for p in recipe_samples(two)] == ["demos/a/samples.h5", "demos/b/samples.h5"]
    with pytest.raises(RecipeError, match="share levels"):
        demo_sets({"env_id": "OpenCabinetDoor-v0", "demos": [clean, dict(dart, level_base=5200)]})
    with pytest.raises(RecipeError, match="lacks"):
        demo_sets({"env_id": "OpenCabinetDoor-v0", "demos": [{"out": "demos/a", "episodes": 3}]})


def test_every_shipped_recipe_names_its_demo_sets_and_members():
    for path in sorted((ROOT / "weights" / "recipes").glob("*.json")):
        recipe = json.loads(path.read_text())
        assert path.stem == recipe["env_id"]
        assert demo_sets(recipe)
        assert shipped_members(recipe)  # each member not shipped is a shipped member's start
        members = recipe["members"]
        assert members and {m["kind"] for m in members} <= {"il", "dt"}
        kinds_before = {}
        for member in members:  # an IL alone, or a DT that starts from an IL listed before it
            if member["kind"] == "dt":
                assert kinds_before.get(member["init"]) == "il", f"{path.name}: {member['file']} starts from no IL before it"
            kinds_before[member["file"]] = member["kind"]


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
    assert demo_arguments(first, RECIPE["env_id"]) == ("--env PushChair-v0 --out demos/a --episodes 10 --level-base 5000 "
                                                       "--noise 0.0 --arm-dynamics 2021 --objects procedural-v1")
    assert demo_arguments(second, RECIPE["env_id"]).endswith("--arm-dynamics 2021 --objects procedural-v1 "
                                                             "--object-draws 30-299")
    with pytest.raises(RecipeError, match="unknown keys"):
        demo_sets(changed(("demos", 0, "colour"), "red"))


def test_a_demo_set_names_its_objects_by_version_and_unnamed_sets_are_version_1s():
    """Recipes written before the default set moved to version 3 drew their demos on version 1: left out, a set's
    objects are those, and naming them is the same recipe (the same digest)."""
    digest = recipe_digest(RECIPE, "a_dt.pt")
    assert recipe_digest(changed(("demos", 0, "objects"), "procedural-v1"), "a_dt.pt") == digest
    on_v3 = changed(("demos", 0, "objects"), "procedural-v3")
    assert recipe_digest(on_v3, "a_dt.pt") != digest
    assert "--objects procedural-v3" in demo_arguments(demo_sets(on_v3)[0], RECIPE["env_id"])
    for bad in ("procedural", "procedural-v9", "shapenet"):  # the default may move on: a recipe names a version
        with pytest.raises(RecipeError, match="with its version"):
            demo_sets(changed(("demos", 0, "objects"), bad))
    with pytest.raises(RecipeError, match="share levels"):
        demo_sets(changed(("demos", 1, "level_base"), 5005))
    with pytest.raises(RecipeError, match="no member"):
        recipe_digest(RECIPE, "c_il.pt")


def test_a_demo_set_may_be_of_another_task_with_the_same_observations_and_actions():
    door = {"env_id": "OpenCabinetDoor-v0",
            "demos": [{"out": "demos/door", "episodes": 10, "level_base": 5000, "noise": 0.0},
                      {"out": "demos/drawer", "episodes": 10, "level_base": 7000, "noise": 0.0, "env": "OpenCabinetDrawer"}],
            "members": [{"file": "d_il.pt", "kind": "il"}]}
    own, drawer = demo_sets(door)
    assert demo_arguments(own, door["env_id"]).startswith("--env OpenCabinetDoor-v0 --out demos/door ")
    assert demo_arguments(drawer, door["env_id"]).startswith("--env OpenCabinetDrawer-v0 --out demos/drawer ")
    digest = recipe_digest(door, "d_il.pt")
    assert recipe_digest(dict(door, demos=door["demos"][:1]), "d_il.pt") != digest
    # naming the recipe's own task is the same recipe as leaving it out
    named = copy.deepcopy(door)
    named["demos"][0]["env"] = "OpenCabinetDoor-v0"
    assert recipe_digest(named, "d_il.pt") == digest
    for env, error in (("PushChair-v0", "observations or actions differ"), ("OpenFridge-v0", "unknown task")):
        bad = copy.deepcopy(door)
        bad["demos"][1]["env"] = env
        with pytest.raises(RecipeError, match=error):
            demo_sets(bad)


def test_a_demo_set_may_keep_only_targets_of_some_handle_styles():
    door = {"env_id": "OpenCabinetDoor-v0",
            "demos": [{"out": "demos/knobs", "episodes": 40, "level_base": 7200, "noise": 0.0,
                       "env": "OpenCabinetDrawer-v0", "target_styles": ["knob"]}],
            "members": [{"file": "d_il.pt", "kind": "il"}]}
    (knobs,) = demo_sets(door)
    assert demo_arguments(knobs, door["env_id"]).endswith("--arm-dynamics 2021 --objects procedural-v1 --target-styles knob")
    every_style = copy.deepcopy(door)
    del every_style["demos"][0]["target_styles"]
    assert recipe_digest(every_style, "d_il.pt") != recipe_digest(door, "d_il.pt")
    assert "--target-styles" not in demo_arguments(demo_sets(every_style)[0], door["env_id"])
    reordered = copy.deepcopy(door)
    reordered["demos"][0]["target_styles"] = ["knob", "bar_h", "knob"]
    door["demos"][0]["target_styles"] = ["bar_h", "knob"]
    assert recipe_digest(reordered, "d_il.pt") == recipe_digest(door, "d_il.pt")
    assert demo_arguments(demo_sets(reordered)[0], door["env_id"]).endswith("--target-styles bar_h,knob")
    for bad in ("knob", ["knob", 3], []):
        reordered["demos"][0]["target_styles"] = bad
        with pytest.raises(RecipeError, match="must be a non-empty list of handle style names"):
            demo_sets(reordered)


def test_a_member_trained_only_as_a_start_is_not_shipped_and_its_flag_leaves_every_digest_alone():
    il_only_as_start = changed(("members", 0, "ship"), False)
    assert [m["file"] for m in shipped_members(il_only_as_start)] == ["a_dt.pt", "b_il.pt"]
    assert [m["file"] for m in shipped_members(RECIPE)] == ["a_il.pt", "a_dt.pt", "b_il.pt"]
    for name in ("a_il.pt", "a_dt.pt"):
        assert recipe_digest(il_only_as_start, name) == recipe_digest(RECIPE, name)
    with pytest.raises(RecipeError, match="b_il.pt is not shipped and no shipped member starts from it"):
        shipped_members(changed(("members", 2, "ship"), False))
    with pytest.raises(RecipeError, match="must be true or false"):
        shipped_members(changed(("members", 0, "ship"), "no"))
    nothing = changed(("members",), [dict(RECIPE["members"][0], ship=False)])
    with pytest.raises(RecipeError, match="not shipped and no shipped member starts from it"):
        shipped_members(nothing)
