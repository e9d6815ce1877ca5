"""HRM plans for OpenCabinetDrawer and OpenCabinetDoor (single right arm).

Both plans are the same grasp sequence followed by the task's opening motion:

    Perceive -> [Backoff] -> Approach -> PreGrasp -> Insert -> Close -> PullDrawer | SwingDoor -> HoldStill

Perceive freezes the front plane and the handle (and, for a door, the hinge); Approach drives the base so the
handle sits at a comfortable reach of the right arm with the hand facing the front; PreGrasp servoes the
fingertips to a point out along the front normal, Insert moves them in, Close squeezes and checks the grasp.
A failed grasp or a slip is a transition back to Backoff (open, retreat along the approach axis, re-aim at the
handle's new position, try at another depth); after `max_retries` the plan goes to HoldStill and records why.
PullDrawer backs the base along the front normal with the hand fixed in the base frame; SwingDoor drives hand
and base together along the arc about the estimated hinge, turning with the leaf, and a grasp lost in mid-swing
hands over to SweepLeaf (behind the free edge); a leaf cracked by an edge hook (a handle no grip can hold) hands
over to PushFreeEdge (the free edge pushed from the gap beside it).

This module puts the plans together; their parts are modules of their own: the numbers (cabinet_tuning), what
the sub-tasks share (cabinet_memory), where they aim (cabinet_aim), the grasp sequence (cabinet_grasp), the
drawer's and the door's opening motions (cabinet_drawer, cabinet_door, cabinet_door_push), the door's
opening modes (cabinet_door_modes), and perception (cabinet_perception).
"""
from __future__ import annotations

from typing import Callable, Optional

from spec2021 import SINGLE_ARM_ACTION

from .cabinet_aim import reaim_at_handle
from .cabinet_door import SweepLeaf, SwingDoor
from .cabinet_door_modes import reaim_for_next_door_attempt, start_door_attempts
from .cabinet_door_push import PushFreeEdge
from .cabinet_drawer import PullDrawer
from .cabinet_grasp import Approach, Backoff, Close, HoldStill, HookBehindLip, Insert, Perceive, PreGrasp
from .cabinet_memory import CabinetMemory
from .cabinet_tuning import GRASP, GraspTuning
from .core import Context, Plan, SubTask
from .registry import plan_for_task


def grasp_steps(then: Optional[Callable[[Context], None]] = None, reaim: Callable[[Context], None] = reaim_at_handle,
                tuning: GraspTuning = GRASP) -> list[SubTask]:
    return [Perceive(tuning, then), Backoff(tuning, reaim), Approach(tuning), PreGrasp(tuning), Insert(tuning),
            HookBehindLip(tuning), Close(tuning)]


@plan_for_task("OpenCabinetDrawer")
def make_drawer_plan() -> Plan:
    return Plan(grasp_steps() + [PullDrawer(), HoldStill()], SINGLE_ARM_ACTION, idle_fingers=-1.0, memory=CabinetMemory)


@plan_for_task("OpenCabinetDoor")
def make_door_plan() -> Plan:
    return Plan(grasp_steps(start_door_attempts, reaim_for_next_door_attempt) + [SwingDoor(), SweepLeaf(), PushFreeEdge(), HoldStill()],
                SINGLE_ARM_ACTION, idle_fingers=-1.0, memory=CabinetMemory)
