"""A task's recipe (weights/recipes/<env>.json): its demo sets, normalised and checked, the command line that makes
each, the digest of what makes one member, and where its files lie."""
from __future__ import annotations

import hashlib
import json
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


class RecipeError(ValueError):
    """A recipe, a member of it or a setting that cannot be used as asked."""


DEMO_SET_KEYS = {"out", "episodes", "level_base", "noise"}
DEMO_SET_DEFAULTS = {"arm_dynamics": "2021", "object_draws": None, "learner": None, "beta": 0.0}
"""What a recipe's demo set may leave out: demos on the 2021 robot, on the train split's own models (else
"object_draws": [first, last] of the train split's generator schedule), driven by the HRM (else "learner": a
weights folder whose IL members drive while the HRM labels, a DAgger round, with "beta" its share of steps)."""
DEMO_SET_OBJECTS = "objects"
"""Optional: the object source whose train split makes the set (e.g. "procedural-v3"). Left out, version 1's
objects ("procedural-v1"): every recipe written before the default set became version 3 drew its demos there. Kept
out of DEMO_SET_DEFAULTS so that those recipes keep their digests."""
OBJECTS_OF_UNNAMED_SETS = "procedural-v1"


DEMO_SET_ENV = "env"
"""Optional: the env id whose task makes the set (its train objects, its HRM) when it is not the recipe's own, a task
that shares the recipe task's observations and actions (the drawer's knobs for a door member). Left out, or naming
the recipe's own task, it is the recipe's task; it is kept out of DEMO_SET_DEFAULTS so that recipes without it keep
their digests."""
DEMO_SET_TARGET_STYLES = "target_styles"
"""Optional, cabinet tasks: the handle styles a set's targets must have (levels with others are skipped), to give a
style more demos than its share of the train objects; kept out of DEMO_SET_DEFAULTS like "env"."""


def demo_sets(recipe: dict) -> list[dict]:
    """The recipe's demo sets, each {"out", "episodes", "level_base", "noise"} plus DEMO_SET_DEFAULTS: clean HRM
    demos, and DART sets (noise on the executed action) on levels of their own. A single dict is the one clean set
    in demos/<env>."""
    sets = recipe["demos"]
    if isinstance(sets, dict):
        sets = [dict(sets, out=f"demos/{recipe['env_id']}")]
    sets = [_with_named_objects(_with_sorted_styles(_without_own_env(s, recipe["env_id"]))) for s in sets]
    for s in sets:
        missing = DEMO_SET_KEYS - set(s)
        unknown = set(s) - DEMO_SET_KEYS - set(DEMO_SET_DEFAULTS) - {DEMO_SET_ENV, DEMO_SET_TARGET_STYLES, DEMO_SET_OBJECTS}
        if missing or unknown:
            raise RecipeError(f"recipe {recipe['env_id']}: a demo set lacks {sorted(missing)} / has unknown keys "
                             f"{sorted(unknown)}: {s}")
    bases = sorted((s["level_base"], s["level_base"] + s["episodes"]) for s in sets)
    if any(a[1] > b[0] for a, b in zip(bases, bases[1:])):
        raise RecipeError(f"recipe {recipe['env_id']}: demo sets share levels: {bases}")
    return [{**DEMO_SET_DEFAULTS, **s} for s in sets]


def _with_named_objects(demo_set: dict) -> dict:
    """The set with its object source checked (a procedural set by its version, which the default may not stay),
    and dropped where it names the objects a set without one uses."""
    from maniskill2021.objects import PROCEDURAL, SOURCES

    if DEMO_SET_OBJECTS not in demo_set:
        return demo_set
    objects = demo_set[DEMO_SET_OBJECTS]
    if objects not in SOURCES or objects == PROCEDURAL:
        raise RecipeError(f"demo set {demo_set.get('out')}: {DEMO_SET_OBJECTS} must name an object source with its "
                         f"version, one of {[s for s in SOURCES if s != PROCEDURAL]}; got {objects!r}")
    if objects == OBJECTS_OF_UNNAMED_SETS:
        return {k: v for k, v in demo_set.items() if k != DEMO_SET_OBJECTS}
    return demo_set


def _with_sorted_styles(demo_set: dict) -> dict:
    """The set with its handle styles in one order (as generate_demos records them): one digest per set of styles."""
    if DEMO_SET_TARGET_STYLES not in demo_set:
        return demo_set
    styles = demo_set[DEMO_SET_TARGET_STYLES]
    if not isinstance(styles, list) or not styles or not all(isinstance(x, str) for x in styles):
        raise RecipeError(f"demo set {demo_set.get('out')}: {DEMO_SET_TARGET_STYLES} must be a non-empty list of handle "
                         f"style names, got {styles!r}")
    return {**demo_set, DEMO_SET_TARGET_STYLES: sorted(set(styles))}


def _without_own_env(demo_set: dict, env_id: str) -> dict:
    """The set with its "env" checked, and dropped where it names the recipe's own task."""
    from spec2021 import shares_observations_and_actions, task_spec

    if DEMO_SET_ENV not in demo_set:
        return demo_set
    try:
        other = task_spec(demo_set[DEMO_SET_ENV]).env_id
    except ValueError as err:
        raise RecipeError(f"recipe {env_id}: demo set {demo_set.get('out')}: {err}") from None
    if other == task_spec(env_id).env_id:
        return {k: v for k, v in demo_set.items() if k != DEMO_SET_ENV}
    if not shares_observations_and_actions(other, env_id):
        raise RecipeError(f"recipe {env_id}: demo set {demo_set.get('out')} is of {other}, whose observations or "
                         f"actions differ from {env_id}'s")
    return dict(demo_set, **{DEMO_SET_ENV: other})


def demo_arguments(demo_set: dict, env_id: str) -> str:
    """tools/generate_demos.py's arguments that make one demo set of recipe task env_id (its own task's, or another's
    that the set names)."""
    args = [f"--env {demo_set.get(DEMO_SET_ENV, env_id)}", f"--out {demo_set['out']}", f"--episodes {demo_set['episodes']}",
            f"--level-base {demo_set['level_base']}", f"--noise {demo_set['noise']}",
            f"--arm-dynamics {demo_set['arm_dynamics']}",
            f"--objects {demo_set.get(DEMO_SET_OBJECTS, OBJECTS_OF_UNNAMED_SETS)}"]
    if demo_set["object_draws"]:
        first, last = demo_set["object_draws"]
        args.append(f"--object-draws {first}-{last}")
    if demo_set["learner"]:
        args.append(f"--learner {demo_set['learner']} --beta {demo_set['beta']}")
    if demo_set.get(DEMO_SET_TARGET_STYLES):
        args.append(f"--target-styles {','.join(demo_set[DEMO_SET_TARGET_STYLES])}")
    return " ".join(args)


MEMBER_SHIP = "ship"
"""Optional on a recipe member: false for a member trained only as the start ("init") of a later one, which the
task does not ship (an IL whose DT alone was chosen). Where a member goes is not what makes it: kept out of digests."""


def recipe_digest(recipe: dict, name: str) -> str:
    """sha256 of what makes one member: the task, the demo sets, and the member's entry with those of the members
    it starts from. Other members' entries do not change it, nor whether a member is shipped."""
    chain, member = [], member_from_recipe(recipe, name)
    while member is not None:
        chain.append({k: v for k, v in member.items() if k != MEMBER_SHIP})
        member = member_from_recipe(recipe, member["init"]) if member.get("init") else None
    payload = {"env_id": recipe["env_id"], "demos": demo_sets(recipe), "members": chain}
    return hashlib.sha256(json.dumps(payload, sort_keys=True).encode()).hexdigest()


def project_relative(path: Path) -> str:
    """A path inside the project as it reads from the project root (a manifest is read on other machines)."""
    path = Path(path).absolute()
    return str(path.relative_to(ROOT)) if path.is_relative_to(ROOT) else str(path)


def recipe_samples(recipe: dict) -> list[Path]:
    return [ROOT / s["out"] / "samples.h5" for s in demo_sets(recipe)]


def member_from_recipe(recipe: dict, name: str) -> dict:
    for member in recipe["members"]:
        if member["file"] == name:
            return member
    raise RecipeError(f"recipe {recipe['env_id']} has no member {name!r}; it has {[m['file'] for m in recipe['members']]}")


def shipped_members(recipe: dict) -> list[dict]:
    """The members the task ships: all of the recipe's but those marked "ship": false, each of which must be the start
    of a shipped member (else training it serves nothing)."""
    members = recipe["members"]
    shipped = [m for m in members if ships(m)]
    starts = {m.get("init") for m in shipped}
    for member in members:
        if member.get(MEMBER_SHIP, True) not in (True, False):
            raise RecipeError(f"recipe {recipe['env_id']}: {member['file']}'s {MEMBER_SHIP!r} must be true or false, "
                             f"got {member[MEMBER_SHIP]!r}")
        if not ships(member) and member["file"] not in starts:
            raise RecipeError(f"recipe {recipe['env_id']}: {member['file']} is not shipped and no shipped member starts "
                             f"from it")
    if not shipped:
        raise RecipeError(f"recipe {recipe['env_id']} ships no member")
    return shipped


def ships(member: dict) -> bool:
    return member.get(MEMBER_SHIP, True) is not False
