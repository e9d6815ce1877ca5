"""Where the cabinet plans aim: the handle and front as observed, the grasp target and base stance of an attempt,
the next grasp candidate, and a door's hinge and leaf geometry."""
from __future__ import annotations

import math

import numpy as np

from ..observation import Observation
from . import cabinet_perception as cp
from . import grasp_candidates as gc
from .cabinet_memory import CabinetMemory, is_edge_hook
from .cabinet_tuning import DOOR, GRASP, SIDE, DoorTuning, GraspTuning
from .core import Context
from .motion import rot_z

# ----------------------------------------------------------------------------------------- perception


def door_link_points(obs: Observation) -> np.ndarray:
    return obs.xyz[obs.mask("target_link") & ~obs.mask("handle")]


def grasp_depth(est: cp.HandleEstimate, tuning: GraspTuning = GRASP) -> float:
    """Tip depth behind the handle's outer surface that centres the pads on the bar (thin extent = its thickness)."""
    thin, long = min(est.extent_t, est.extent_z), max(est.extent_t, est.extent_z)
    knob_length, knob_aspect = tuning.knob_size
    if long < knob_length and long < knob_aspect * thin:  # a knob: its cap thickness is unseen from the front, pinch its rim
        return 0.0
    radius = float(np.clip(thin / 2, *tuning.bar_radius))
    return float(np.clip(radius - tuning.pad_length / 2 + tuning.pad_clearance, *tuning.depth_range))


def hook_direction(est: cp.HandleEstimate, lateral: np.ndarray) -> np.ndarray:
    """Across a flush pull's hole, toward where its pocket reaches behind the lip: up for a horizontal hole; for a
    vertical one (a door's) toward the hinge, set once the door's geometry is known (`estimate_door_geometry`)."""
    return cp.UP.copy() if not est.vertical else lateral.copy()


def hook_travel(memory: CabinetMemory, tuning: GraspTuning = GRASP) -> float:
    """How far the closed fingertips move across once in: behind a flush pull's lip, or, for an edge hook, from
    beside the handle into its far side (blocked there, the arm's servo presses on it)."""
    if is_edge_hook(memory):
        return tuning.edge_hook_travel
    est = memory.handle
    across = est.extent_t if memory.hook @ cp.UP < 0.5 else est.extent_z
    return 0.5 * across + tuning.hook_reach


def grasp_target(est: cp.HandleEstimate, normal: np.ndarray, memory: CabinetMemory, tuning: GraspTuning = GRASP) -> np.ndarray:
    """Fingertip centre for a grasp: around the bar, inside a flush pull's pocket, or beside a handle to hook."""
    if memory.hook is None:
        return est.center - grasp_depth(est, tuning) * normal
    depth = tuning.hook_insert if memory.hook_depth is None else memory.hook_depth
    return est.center - depth * normal - memory.hook_offset * memory.hook


def handle_standoff(obs: Observation, est: cp.HandleEstimate, normal: np.ndarray) -> float | None:
    """How far the handle's outer surface stands off the face around it (None where the face is not seen)."""
    face = cp.local_front_depth(door_link_points(obs), est.center, normal)
    return None if face is None else float(est.outer_depth - face)


def edge_hook_depth(standoff: float | None, tuning: GraspTuning = GRASP) -> float:
    """How deep behind the handle's outer surface the closed fingertips press on its side: near the face."""
    if standoff is None:
        return tuning.edge_hook_depth[0]
    return float(np.clip(standoff - tuning.edge_hook_face_clearance, *tuning.edge_hook_depth))


def finger_command(memory: CabinetMemory) -> float:
    """Open to grasp a handle; closed, as one slab, to hook a flush pull."""
    return -1.0 if memory.hook is not None else 1.0


def set_base_target(memory: CabinetMemory, grasp: np.ndarray, tuning: GraspTuning = GRASP) -> None:
    """Where the base stands (and the lift height) to have the grasp point at the comfortable reach."""
    memory.base_xy = grasp[:2] - (rot_z(memory.yaw_t) @ np.asarray(tuning.reach))[:2]
    memory.lift = float(np.clip(grasp[2] - tuning.shoulder_z, *tuning.lift_range))


def observe_handle(obs: Observation, normal: np.ndarray, tuning: GraspTuning = GRASP) -> tuple[cp.HandleEstimate, bool]:
    """The handle seen along `normal`, and whether it is a flush pull (its points lie behind the front face: a
    pocket seen through a hole). A flush pull's estimate is its hole in the face (the cameras, looking down into
    the pocket, see only its lower part), at the depth of the pocket's front."""
    est = cp.estimate_handle(obs.points("handle"), normal)
    link = door_link_points(obs)
    face = cp.local_front_depth(link, est.center, normal)
    if face is None or est.outer_depth >= face - tuning.recess_margin:
        return est, False
    hole = cp.estimate_hole(link, est, normal, face)
    if hole is None:
        return est, True
    center, width, height = hole
    center = center + (est.outer_depth - face) * normal
    return cp.HandleEstimate(center, est.outer_depth, width, height, cp.is_vertical(height, width), est.n_points), True


def perceive(obs: Observation, memory: CabinetMemory, tuning: GraspTuning = GRASP) -> bool:
    """Freeze the front normal, handle and grasp geometry. False when the handle is not visible."""
    handle = obs.points("handle")
    if len(handle) < 3:
        return False
    normal = cp.front_normal(door_link_points(obs), handle, obs.base_xy)
    est, hooking = observe_handle(obs, normal, tuning)
    lateral = cp.lateral_axis(normal)
    # a grasp opens across the handle; a hook's closed fingers lie along the hole (their width, not their
    # stacked thickness, has to pass the hole's narrow side)
    opening_axis = lateral if est.vertical != hooking else cp.UP
    memory.hook = hook_direction(est, lateral) if hooking else None
    grasp = grasp_target(est, normal, memory, tuning)
    yaw_t = math.atan2(-normal[1], -normal[0])
    hand_ref = rot_z(yaw_t - obs.yaw) @ obs.hand_pose(SIDE)[:3, :3]  # the current hand turned to face the front
    memory.normal, memory.lateral, memory.handle, memory.grasp, memory.yaw_t = normal, lateral, est, grasp, yaw_t
    memory.rot = cp.grasp_rotation(normal, opening_axis, reference=hand_ref)
    memory.tried = set()
    if not hooking:  # the first grasp is the handle's middle: its candidate counts as tried
        first = nearest_candidate(handle_candidates(obs, normal, est.center), est.center, opening_axis, normal)
        if first is not None:
            memory.tried.add(first.key())
    set_base_target(memory, grasp, tuning)
    return True


def handle_candidates(obs: Observation, normal: np.ndarray, near: np.ndarray) -> list:
    """The ranked grasps of the handle as seen now (grasp_candidates), the face depth taken around `near`."""
    face = cp.local_front_depth(door_link_points(obs), near, normal)
    return gc.grasp_candidates(obs.points("handle"), normal, face)


def nearest_candidate(candidates: list, center: np.ndarray, opening_axis: np.ndarray, normal: np.ndarray):
    """The candidate nearest to the grasp at `center` (in the face plane) whose fingers open along
    `opening_axis`, or None."""
    def in_plane(c) -> float:
        offset = c.center - center
        return float(np.linalg.norm(offset - (offset @ normal) * normal))
    same_axis = [c for c in candidates if abs(float(c.opening_axis @ opening_axis)) > 0.7]
    return min(same_axis, key=in_plane) if same_axis else None


def aim_at_next_grasp(ctx: Context, tuning: GraspTuning = GRASP) -> None:
    """After a grasp closed on nothing or slipped, and the re-aim: the best grasp of the handle as seen now that was
    not tried yet (another part, the other orientation, a long part's end), at the usual depth. Once every
    candidate was tried, the re-aimed grasp stays, at the retry's other depth. Flush pulls keep their own search."""
    obs, memory = ctx.obs, ctx.memory
    if memory.hook is not None or len(obs.points("handle")) < 3:
        return
    normal = memory.normal
    remaining = gc.untried(handle_candidates(obs, normal, memory.grasp), memory.tried)
    if not remaining:
        return
    choice = remaining[0]
    memory.tried.add(choice.key())
    memory.extra_depth = 0.0
    memory.grasp = choice.center - grasp_depth(memory.handle, tuning) * normal
    memory.rot = cp.grasp_rotation(normal, choice.opening_axis, reference=memory.rot)
    set_base_target(memory, memory.grasp, tuning)
    ctx.log.append(f"step {ctx.step}: next grasp: {choice.kind} of a {choice.length:.2f} m part "
                   f"standing off {choice.standoff:.3f} m")


def reaim_at_handle(ctx: Context, tuning: GraspTuning = GRASP) -> None:
    """After a back-off: the handle where it is seen now (the drawer may have moved), same front normal."""
    obs, memory = ctx.obs, ctx.memory
    if len(obs.points("handle")) >= 3:
        est, _ = observe_handle(obs, memory.normal, tuning)
        memory.handle = est
        memory.grasp = grasp_target(est, memory.normal, memory, tuning)
    set_base_target(memory, memory.grasp, tuning)


def estimate_door_geometry(ctx: Context) -> None:
    """Hinge edge and swing direction from the leaf at rest, and the rest geometry the re-aim rotates."""
    memory = ctx.memory
    door = cp.estimate_door(door_link_points(ctx.obs), memory.handle.center, memory.normal)
    memory.door = door
    hinge_to_edge = -door.hinge_sign * memory.lateral[:2]  # hinge -> free edge at rest
    # opening swings the free edge toward +n: the sign of the rotation about +z
    cross = hinge_to_edge[0] * memory.normal[1] - hinge_to_edge[1] * memory.normal[0]
    memory.door_sign = 1.0 if cross > 0 else -1.0
    memory.theta_grasp = 0.0
    if memory.hook is not None and memory.handle.vertical:  # a door's flush pull hooks toward the hinge
        memory.hook = door.hinge_sign * memory.lateral
    memory.normal0, memory.lateral0, memory.rot0 = memory.normal.copy(), memory.lateral.copy(), memory.rot.copy()
    memory.yaw0, memory.grasp0 = memory.yaw_t, memory.grasp.copy()
    memory.hook0 = None if memory.hook is None else memory.hook.copy()
    memory.center0 = memory.handle.center.copy()
    memory.standoff = handle_standoff(ctx.obs, memory.handle, memory.normal)


def leaf_angle_seen(obs: Observation, memory: CabinetMemory, tuning: DoorTuning = DOOR) -> float | None:
    """The leaf's opening angle from its points, or None where they do not give a plausible one."""
    theta = cp.door_angle(door_link_points(obs), None, memory.door, memory.normal0)
    low, high = tuning.plausible_angle
    return theta if theta is not None and low < theta < high else None


def hook_the_edge(memory: CabinetMemory, tuning: GraspTuning = GRASP) -> None:
    """The door's next attempts hook the handle's far side with closed fingers (an edge hook): the rest geometry's
    grasp moves beside the handle, on its free-edge side, pressing toward the hinge; the re-aim then turns it with
    the leaf. For a handle the fingers cannot pinch (they closed on nothing): a strip or lip on the leaf's face
    pulled by the fingers' friction, with the pull along the arc."""
    door = memory.door
    memory.hook0 = door.hinge_sign * memory.lateral0
    memory.hook_offset = 0.5 * memory.handle.extent_t + tuning.edge_hook_side
    memory.hook_depth = edge_hook_depth(memory.standoff, tuning)
    to_free_edge = float((door.free_edge - memory.center0[:2]) @ -memory.hook0[:2])
    if to_free_edge - 0.5 * memory.handle.extent_t < tuning.edge_hook_edge_reach:
        # the handle runs along the free edge: press on the leaf's edge face beside it, deeper than the face
        memory.hook_offset = to_free_edge + tuning.edge_hook_side
        memory.hook_depth = (memory.standoff or 0.0) + tuning.edge_hook_leaf_depth
    memory.grasp0 = memory.center0 - memory.hook_depth * memory.normal0 - memory.hook_offset * memory.hook0
    memory.hook = memory.hook0.copy()


def reaim_at_door_handle(ctx: Context, tuning: GraspTuning = GRASP, door_tuning: DoorTuning = DOOR) -> None:
    """Re-aim at the handle of the partly open leaf: rotate the rest geometry about the hinge."""
    obs, memory = ctx.obs, ctx.memory
    door, sign = memory.door, memory.door_sign
    theta = leaf_angle_seen(obs, memory, door_tuning)
    if theta is None:
        theta = memory.theta_pull
    theta = max(theta, 0.0)
    turn = rot_z(sign * theta)
    hinge = np.r_[door.hinge, 0.0]
    memory.normal = turn @ memory.normal0
    memory.lateral = cp.lateral_axis(memory.normal)
    memory.rot = turn @ memory.rot0
    memory.yaw_t = memory.yaw0 + sign * theta
    if memory.hook0 is not None:
        memory.hook = turn @ memory.hook0
    memory.grasp = hinge + turn @ (memory.grasp0 - hinge)
    memory.grasp[2] = memory.grasp0[2]
    memory.theta_grasp = theta
    if len(obs.points("handle")) >= 3:
        est, _ = observe_handle(obs, memory.normal, tuning)
        candidate = grasp_target(est, memory.normal, memory, tuning)
        if np.linalg.norm(candidate - memory.grasp) < door_tuning.regrasp_match:
            memory.grasp = candidate
    set_base_target(memory, memory.grasp, tuning)
