"""What the cabinet plans' sub-tasks share in one episode."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from . import cabinet_perception as cp

SWEEP = "sweep"  # the opening mode of SweepLeaf


@dataclass
class CabinetMemory:
    """What the cabinet plans' sub-tasks share in one episode (world frame, m, rad). Perceive fills the grasp
    geometry; a retry changes the attempt's fields; the door plan adds the leaf's geometry and its rest copies."""
    # the front and the handle, as perceived
    normal: Optional[np.ndarray] = None  # the front's horizontal unit normal, toward the robot (turned with a leaf)
    lateral: Optional[np.ndarray] = None  # the in-plane horizontal axis, up x normal
    handle: Optional[cp.HandleEstimate] = None
    hook: Optional[np.ndarray] = None  # a hook (flush pull or edge): the direction the closed fingers press across; else None
    # an edge hook (a handle the fingers cannot pinch): the closed fingertips go in this far from the handle's centre
    # against the hook direction (beside the handle), to hook_depth behind its outer surface; 0 / None: a flush pull
    hook_offset: float = 0.0
    hook_depth: Optional[float] = None
    standoff: Optional[float] = None  # how far the handle's outer surface stands off the face around it (m)
    # this attempt's grasp
    grasp: Optional[np.ndarray] = None  # fingertip-centre target
    rot: Optional[np.ndarray] = None  # hand rotation (columns x, y, z: approach z = -normal)
    yaw_t: float = 0.0  # base yaw facing the front
    base_xy: Optional[np.ndarray] = None  # base stance that puts the grasp at the comfortable reach
    lift: float = 0.0  # lift height for it
    retries: int = 0
    # how each attempt at the part went, in order: "<opening mode>: <how it ended>" (see record_attempt)
    attempts: list = field(default_factory=list)
    extra_depth: float = 0.0  # m further in (or out) than the grasp, this attempt
    extra_offset: float = 0.0  # m across a flush pull's hole, this attempt
    tried: set = field(default_factory=set)  # keys of the grasp candidates tried (grasp_candidates.GraspCandidate.key)
    hold_target: Optional[np.ndarray] = None  # where the fingertips stopped going in: held while closing
    opening: Optional[float] = None  # the opening measured at the last step (m for a drawer, rad for a door)
    finger_hold: float = -1.0  # HoldStill's finger command: closed on the handle, or open after letting go
    # doors
    door: Optional[cp.DoorEstimate] = None
    door_sign: float = 1.0  # the sign of the rotation about +z that opens the leaf
    theta_grasp: float = 0.0  # the leaf's angle when this grasp was made
    theta_pull: float = 0.0  # the leaf's angle at the last step of the swing
    sweep_from: Optional[float] = None  # the angle at which the opening handed over to a sweep; None: no sweep
    sweep_mode: str = SWEEP  # which: "sweep" (SweepLeaf, behind the leaf) or "edge push" (PushFreeEdge)
    # the door's rest geometry (at the first grasp), which a re-aim turns about the hinge
    normal0: Optional[np.ndarray] = None
    lateral0: Optional[np.ndarray] = None
    rot0: Optional[np.ndarray] = None
    yaw0: float = 0.0
    grasp0: Optional[np.ndarray] = None
    hook0: Optional[np.ndarray] = None
    center0: Optional[np.ndarray] = None  # the handle's centre at rest (at its outer surface)

    def opening_mode(self) -> str:
        return opening_mode(self)


def is_edge_hook(memory: CabinetMemory) -> bool:
    """The current attempt presses closed fingers on the far side of a handle, or on the leaf's edge (an edge hook)."""
    return memory.hook_offset > 0


def opening_mode(memory: CabinetMemory) -> str:
    """How the current attempt opens the part: a grip on the handle, closed fingers hooked behind a flush pull's
    lip, closed fingers pressed on the far side of a handle they cannot pinch (an edge hook), or, once the opening
    handed over, the sweep from behind the leaf or the push on its free edge from the gap beside it."""
    if memory.sweep_from is not None:
        return memory.sweep_mode
    if memory.hook is None:
        return "grip"
    return "edge hook" if is_edge_hook(memory) else "hook"


def record_attempt(memory: CabinetMemory, outcome: str, mode: str | None = None) -> None:
    memory.attempts.append(f"{mode or opening_mode(memory)}: {outcome}")


def last_outcome(memory: CabinetMemory) -> str:
    """How the last attempt ended (its entry in `attempts` without the mode); "" before any."""
    return memory.attempts[-1].split(": ", 1)[1] if memory.attempts else ""


def attempts_text(memory: CabinetMemory) -> str:
    return "; ".join(memory.attempts)
