"""The task registry: every per-task fact of the kit, in one entry per task.

Every other per-task table (the env ids registered with gymnasium, the env classes, the object categories, the
HRM plans, the leaderboard columns, the learned policies' target frames, the default task lists of the tools)
is derived from `TASKS`. Adding a task is one `TaskSpec` here (or `register_task` from an extension) plus the
modules it names: its env class, its object generator and, if it has one, its HRM plan.

Entries name code by "module:attribute" strings, resolved only when used, so that this module imports no
simulator (a shipped entry imports it) and one broken module cannot break the other tasks.
"""
from __future__ import annotations

import importlib
import re
from dataclasses import dataclass

import numpy as np

from .layout import ActionLayout, AgentLayout

ROBOT_MASK = "robot"
CABINET_MASKS = ("handle", "target_link", ROBOT_MASK)
MOBILE_MASKS = (ROBOT_MASK,)
UNMASKED = "unmasked"  # the points in no segmentation mask: the free object of PushChair / MoveBucket


@dataclass(frozen=True)
class ColourMarker:
    """A task's coloured object found by colour alone (2021 gave it no mask): lower < rgb < upper, per channel."""
    name: str
    lower: tuple[float, float, float]
    upper: tuple[float, float, float]

    def mask(self, rgb) -> np.ndarray:
        """(N,) bool: which of the (N, 3) colours in [0, 1] are this marker's."""
        rgb = np.asarray(rgb)
        # bounds in the colours' own precision: rendered colours are k/255, and 153/255 is exactly 0.6 in float32
        dtype = rgb.dtype if rgb.dtype.kind == "f" else np.float64
        return np.all((rgb > np.asarray(self.lower, dtype)) & (rgb < np.asarray(self.upper, dtype)), axis=1)


@dataclass(frozen=True)
class TaskSpec:
    name: str  # the family name, e.g. "OpenCabinetDoor"; the env id is f"{name}-v{version}"
    arms: int  # 1: single-arm mobile Panda, 2: dual-arm
    masks: tuple[str, ...]  # the 2021 segmentation channels of the point cloud, in order
    object_category: str  # the object generator's / PartNet-Mobility loader's category
    env_class: str  # "module:Class" of the ManiSkill3 env (simulator side)
    column: str  # the leaderboard's column name
    hrm_plan: str | None = None  # "module:function" returning a fresh HRM Plan; None: no HRM for the task
    # The points the learned policies centre their target frame on, in order of preference: mask names,
    # colour-marker names of the sampler, or UNMASKED.
    target_points: tuple[str, ...] = (UNMASKED,)
    colour_markers: tuple[ColourMarker, ...] = ()
    version: int = 0

    @property
    def env_id(self) -> str:
        return f"{self.name}-v{self.version}"


TASKS: dict[str, TaskSpec] = {}


def register_task(spec: TaskSpec, replace: bool = False) -> TaskSpec:
    if spec.name in TASKS and not replace:
        raise ValueError(f"task {spec.name!r} is already registered")
    if spec.arms not in (1, 2):
        raise ValueError(f"task {spec.name!r}: arms must be 1 or 2, not {spec.arms}")
    if not spec.masks or spec.masks[-1] != ROBOT_MASK:
        raise ValueError(f"task {spec.name!r}: the last mask must be {ROBOT_MASK!r} (2021 layout), got {spec.masks}")
    TASKS[spec.name] = spec
    return spec


def unregister_task(name: str) -> None:
    TASKS.pop(name, None)


for _spec in (
    TaskSpec("OpenCabinetDoor", 1, CABINET_MASKS, "cabinet_door", "maniskill2021.tasks.cabinet:OpenCabinetDoorEnv",
             "OpenDoor", "submission.hrm.cabinet:make_door_plan", ("handle", "target_link")),
    TaskSpec("OpenCabinetDrawer", 1, CABINET_MASKS, "cabinet_drawer",
             "maniskill2021.tasks.cabinet:OpenCabinetDrawerEnv", "OpenDrawer", "submission.hrm.cabinet:make_drawer_plan",
             ("handle", "target_link")),
    TaskSpec("PushChair", 2, MOBILE_MASKS, "chair", "maniskill2021.tasks.push_chair:PushChairEnv", "PushChair",
             "submission.hrm.chair:make_plan", (UNMASKED,),
             (ColourMarker("red_target", (0.6, -1.0, -1.0), (2.0, 0.25, 0.25)),)),
    TaskSpec("MoveBucket", 2, MOBILE_MASKS, "bucket", "maniskill2021.tasks.move_bucket:MoveBucketEnv", "MoveBucket",
             "submission.hrm.bucket:make_plan", ("cyan_ball", UNMASKED),
             (ColourMarker("cyan_ball", (-1.0, 0.6, 0.6), (0.35, 2.0, 2.0)),)),
):
    register_task(_spec)

_VERSION_SUFFIX = re.compile(r"-v(\d+)$")


def task_spec(name_or_env_id: str) -> TaskSpec:
    """'OpenCabinetDoor-v0' or 'OpenCabinetDoor' -> its TaskSpec; anything else is a ValueError naming the ids."""
    text = str(name_or_env_id)
    match = _VERSION_SUFFIX.search(text)
    spec = TASKS.get(_VERSION_SUFFIX.sub("", text))
    if spec is None or (match and int(match.group(1)) != spec.version):
        raise ValueError(f"unknown task {name_or_env_id!r}; expected one of {list(env_ids())}")
    return spec


def task_name(name_or_env_id: str) -> str:
    return task_spec(name_or_env_id).name


def env_ids() -> tuple[str, ...]:
    """Every registered env id, in registry order."""
    return tuple(spec.env_id for spec in TASKS.values())


def leaderboard_order() -> tuple[str, ...]:
    """The 2021 leaderboard listed its tasks alphabetically by env id."""
    return tuple(sorted(env_ids()))


def task_masks(name_or_env_id: str) -> tuple[str, ...]:
    return task_spec(name_or_env_id).masks


def action_layout(name_or_env_id: str) -> ActionLayout:
    return ActionLayout(task_spec(name_or_env_id).arms)


def agent_layout(name_or_env_id: str) -> AgentLayout:
    return AgentLayout(task_spec(name_or_env_id).arms)


def colour_marker(task: str, name: str) -> ColourMarker:
    for marker in task_spec(task).colour_markers:
        if marker.name == name:
            return marker
    raise ValueError(f"{task_spec(task).name} has no colour marker {name!r}")


def resolve(reference: str):
    """'package.module:attribute' -> the attribute, with an error that names the reference when it fails."""
    module_name, _, attribute = reference.partition(":")
    try:
        return getattr(importlib.import_module(module_name), attribute)
    except (ImportError, AttributeError) as err:
        raise ImportError(f"{reference} is not available: {err}") from err
