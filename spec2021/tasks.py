"""The task registry: the 2021 facts of each task, one entry per task, and the names every layer keys on.

Every per-task table of the kit (the env ids registered with gymnasium, the leaderboard columns, the learned
policies' target frames, the default task lists of the tools, the tests' parametrization) is derived from
`TASKS`. This layer names nothing above it: the layers that implement a task register themselves under its
name (the env class with `maniskill2021.tasks.task_env`, the object generator of its category with
`maniskill2021.objects.generators.register_category`, the HRM plan with `submission.hrm.plan_for_task`; see
spec2021.plugins for how each layer finds its modules). Adding a task is one `TaskSpec` here (or
`register_task` from an extension) plus those three modules.

Pure Python and numpy: a shipped entry imports it without the simulator.
"""
from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

from .layout import ActionLayout, AgentLayout
from .registry import Registry, RegistryError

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
        inside = np.ones(len(rgb), bool)
        for channel, (low, high) in enumerate(zip(np.asarray(self.lower, dtype), np.asarray(self.upper, dtype))):
            colour = rgb[:, channel]  # a channel at a time: no (N, 3) temporaries to reduce
            inside &= (colour > low) & (colour < high)
        return inside


@dataclass(frozen=True)
class TaskSpec:
    name: str  # the family name, e.g. "OpenCabinetDoor"; the env id is f"{name}-v{version}"
    arms: int  # 1: single-arm mobile Panda, 2: dual-arm
    masks: tuple[str, ...]  # the 2021 segmentation channels of the point cloud, in order
    object_category: str  # the object generator's / PartNet-Mobility loader's category
    column: str  # the leaderboard's column name
    # The points the learned policies centre their target frame on, in order of preference: mask names,
    # colour-marker names of the sampler, or UNMASKED.
    target_points: tuple[str, ...] = (UNMASKED,)
    colour_markers: tuple[ColourMarker, ...] = ()
    version: int = 0

    @property
    def env_id(self) -> str:
        return f"{self.name}-v{self.version}"


TASKS: Registry[TaskSpec] = Registry("task", idempotent=False)


def register_task(spec: TaskSpec, replace: bool = False) -> TaskSpec:
    if spec.arms not in (1, 2):
        raise ValueError(f"task {spec.name!r}: arms must be 1 or 2, not {spec.arms}")
    if not spec.masks or spec.masks[-1] != ROBOT_MASK:
        raise ValueError(f"task {spec.name!r}: the last mask must be {ROBOT_MASK!r} (2021 layout), got {spec.masks}")
    return TASKS.register(spec.name, spec, replace)


def unregister_task(name: str) -> None:
    TASKS.unregister(name)


for _spec in (
    TaskSpec("OpenCabinetDoor", 1, CABINET_MASKS, "cabinet_door", "OpenDoor", ("handle", "target_link")),
    TaskSpec("OpenCabinetDrawer", 1, CABINET_MASKS, "cabinet_drawer", "OpenDrawer", ("handle", "target_link")),
    TaskSpec("PushChair", 2, MOBILE_MASKS, "chair", "PushChair", (UNMASKED,),
             (ColourMarker("red_target", (0.6, -1.0, -1.0), (2.0, 0.25, 0.25)),)),
    TaskSpec("MoveBucket", 2, MOBILE_MASKS, "bucket", "MoveBucket", ("cyan_ball", UNMASKED),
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
        raise RegistryError(f"unknown task {name_or_env_id!r}; expected one of {list(env_ids())}")
    return spec


def task_name(name_or_env_id: str) -> str:
    return task_spec(name_or_env_id).name


def shares_observations_and_actions(a: str, b: str) -> bool:
    """Whether a policy of task a reads task b's observations and writes its actions unchanged (the same arms,
    masks, target points and colour markers): e.g. the door and the drawer, so one may learn from the other's demos."""
    sa, sb = task_spec(a), task_spec(b)
    return (sa.arms, sa.masks, sa.target_points, sa.colour_markers) == (sb.arms, sb.masks, sb.target_points, sb.colour_markers)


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
