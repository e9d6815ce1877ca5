"""Which way the door plan's attempts open the leaf, from the handle's geometry and from what the attempts so far
ran into: a grip on the handle, or, where a grip cannot hold, an edge hook (closed fingers pressed on the far side
of the handle, or on the leaf's free edge beside a handle along it, pulling by friction along the arc). Once the
leaf is open far enough, any hold lost hands over to the sweep from behind its free edge (`cabinet_door`)."""
from __future__ import annotations

from .cabinet_aim import estimate_door_geometry, hook_the_edge, reaim_at_door_handle, set_base_target
from .cabinet_memory import CabinetMemory, last_outcome, opening_mode
from .cabinet_tuning import GRASP, GraspTuning
from .core import Context

GRIP_FAILURES_BEFORE_HOOK = 2
"""Grip attempts that closed on nothing or slipped before the leaf opened, after which the edge hook is tried:
one failed grip may be a miss (the next grasp candidate fixes it), two on the same handle are the handle."""


def grip_failures(memory: CabinetMemory) -> int:
    return sum(1 for a in memory.attempts if a.startswith("grip: ") and ("closed on nothing" in a or "slipped" in a))


def handle_width(memory: CabinetMemory) -> float:
    """The handle's extent across the fingers' opening (lateral for a vertical handle, else vertical)."""
    est = memory.handle
    return float(est.extent_t if est.vertical else est.extent_z)


def too_wide_to_pinch(memory: CabinetMemory, tuning: GraspTuning = GRASP) -> bool:
    """The handle is wider, across the fingers' opening, than the open hand: no grip can close round it."""
    return handle_width(memory) > tuning.max_pinch_width


def too_shallow_to_pinch(memory: CabinetMemory, tuning: GraspTuning = GRASP) -> bool:
    return memory.standoff is not None and memory.standoff < tuning.pinch_min_standoff


def next_door_mode(memory: CabinetMemory, tuning: GraspTuning = GRASP) -> str:
    """The mode of the next attempt after a failed one: "grip" or "edge hook" (a flush pull keeps its hook)."""
    mode = opening_mode(memory)
    if mode != "grip":
        return mode
    if last_outcome(memory) == "closed on nothing" and too_shallow_to_pinch(memory, tuning):
        return "edge hook"
    if too_wide_to_pinch(memory, tuning) or grip_failures(memory) >= GRIP_FAILURES_BEFORE_HOOK:
        return "edge hook"
    return "grip"


def start_door_attempts(ctx: Context, tuning: GraspTuning = GRASP) -> None:
    """Once the handle is seen: the leaf's geometry, and the first attempt's mode (an edge hook where no grip can
    close round the handle)."""
    estimate_door_geometry(ctx)
    memory = ctx.memory
    if opening_mode(memory) == "grip" and too_wide_to_pinch(memory, tuning):
        hook_the_edge(memory, tuning)
        memory.grasp = memory.grasp0.copy()
        set_base_target(memory, memory.grasp, tuning)
        ctx.log.append(f"step {ctx.step}: the handle is {handle_width(memory):.3f} m across, wider than the open hand: "
                       "hook its far side")


def reaim_for_next_door_attempt(ctx: Context, tuning: GraspTuning = GRASP) -> None:
    """After a back-off: switch the opening mode where the failures call for it, then re-aim at the handle of
    the partly open leaf."""
    memory = ctx.memory
    if opening_mode(memory) == "grip" and next_door_mode(memory, tuning) == "edge hook":
        hook_the_edge(memory, tuning)
        ctx.log.append(f"step {ctx.step}: next attempts hook the handle's far side ({last_outcome(memory)})")
    reaim_at_door_handle(ctx, tuning)

