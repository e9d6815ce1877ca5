"""HRM plans for OpenCabinetDrawer and OpenCabinetDoor (single right arm).

Both plans are the same grasp sequence followed by the task's opening motion:

    Perceive -> [Backoff] -> Approach -> PreGrasp -> Insert -> Close -> PullDrawer | SwingDoor -> HoldStill

Perceive freezes the front plane and the handle (and, for a door, the hinge); Approach drives the base so the
handle sits at a comfortable reach of the right arm with the hand facing the front; PreGrasp servoes the
fingertips to a point out along the front normal, Insert moves them in, Close squeezes and checks the grasp.
A failed grasp or a slip is a transition back to Backoff (open, retreat along the approach axis, re-aim at the
handle's new position, try at another depth); after `max_retries` the plan goes to HoldStill and records why.
PullDrawer backs the base along the front normal with the hand fixed in the base frame; SwingDoor drives hand
and base together along the arc about the estimated hinge, turning with the leaf.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, Optional

import numpy as np

from spec2021 import SINGLE_ARM_ACTION

from ..kinematics import world_to_ego
from ..observation import Observation
from . import cabinet_perception as cp
from . import grasp_candidates as gc
from .core import Context, Plan, SubTask
from .motion import arm_servo, base_servo, hand_rotation_error, lift_servo, rot_2d, rot_z, signed_angle
from .registry import plan_for_task

SIDE = "right"


@dataclass(frozen=True)
class GraspTuning:
    """The grasp sequence's numbers (m, rad, steps of 0.05 s)."""
    reach: tuple[float, float, float] = (0.62, -0.78, 0.42)  # comfortable fingertip centre, base frame (z: above lift)
    shoulder_z: float = 0.42
    lift_range: tuple[float, float] = (0.0, 1.5)
    pre_grasp: float = 0.10  # pre-grasp point out along the front normal
    approach_extra: float = 0.04  # while the base drives, the hand waits this much farther out
    approach_max_drop: float = 0.35  # how far below the shoulder the waiting hand may reach for a low handle
    pad_length: float = 0.0195  # the finger pads span [tip, tip + pad_length] along the approach axis
    knob_size: tuple[float, float] = (0.06, 1.4)  # a handle shorter than this and this squat is a knob
    bar_radius: tuple[float, float] = (0.004, 0.015)  # a bar's radius from its thin extent, within these bounds
    pad_clearance: float = 0.002
    depth_range: tuple[float, float] = (-0.006, 0.008)  # grasp depth behind the handle's outer surface
    retry_depths: tuple[float, ...] = (0.0, -0.006, 0.008, 0.0)  # extra insertion per grasp attempt
    max_retries: int = 3
    finger_closed: float = 0.002  # a finger qpos below this means the hand closed on nothing
    slip_finger_fraction: float = 0.75  # while pulling: fingers below this fraction of finger_closed slipped
    creep_speed: float = 0.4  # normalized forward speed while the handle is not yet visible
    creep_steps: int = 30
    approach_tolerance: tuple[float, float, float, float] = (0.02, 0.02, 0.02, 0.04)  # base xy, yaw, lift, arm
    approach_steps: int = 70
    pregrasp_tolerance: tuple[float, float] = (0.012, 0.08)  # position, orientation
    pregrasp_steps: int = 35
    insert_speed: float = 0.35  # m/s, fingertip
    insert_tolerance: float = 0.006
    insert_steps: int = 25
    insert_settle: tuple[float, int, int] = (0.0015, 3, 4)  # stalled: moved < eps for n steps, after m steps
    close_steps: int = 7
    backoff_distance: float = 0.08
    backoff_steps: tuple[int, int] = (3, 12)  # at least, at most
    backoff_tolerance: float = 0.02
    # Flush pulls: handle points behind the front face by more than this mean a pocket, not a handle to close on;
    # the closed fingertips go this far into the pocket, then across behind the lip by half the hole plus hook_reach.
    recess_margin: float = 0.004
    hook_insert: float = 0.009
    hook_reach: float = 0.018
    hook_press: float = 0.03  # while pulling, the hook's target stays this far past the lip: it presses on it
    hook_tolerance: float = 0.004
    # a hole's narrow side leaves the closed fingers a few millimetres and is measured to about a centimetre from
    # the start pose: each retry shifts the insertion across it (along the hook direction)
    hook_retry_offsets: tuple[float, ...] = (0.0, -0.009, 0.009, -0.018)
    hook_steps: int = 15


@dataclass(frozen=True)
class DrawerTuning:
    pull_speed: float = 0.6  # normalized base speed
    pull_ramp: tuple[float, float] = (0.15, 0.05)  # start speed, increase per step
    slip_gap: float = 0.06  # hand moved this much more than the drawer front: the grasp slipped
    stall_window: int = 6
    stall_progress: float = 0.008  # less opening than this over the window: at the limit
    stall_min_opening: float = 0.08
    min_steps: int = 10
    max_steps: int = 90


@dataclass(frozen=True)
class DoorTuning:
    lead: float = 0.15  # rad ahead of the measured angle
    max_lead_distance: float = 0.09  # m along the arc
    slow_from: float = 1.2  # rad: the limit (1.4-2.0 rad) is near, lead less
    slow_lead_factor: float = 0.6
    goal: float = 3.0  # rad: at or beyond any upper limit (kitchen cabinets swing to 3.0); the swing ends when the door stalls at its limit
    goal_margin: float = 0.02
    slip_radius: float = 0.08  # the tip left the hinge circle by this much: the grasp slipped
    stall_window: int = 8
    stall_progress: float = 0.02
    stall_min_angle: float = 1.2
    min_steps: int = 12
    max_steps: int = 130
    base_gain: float = 4.0
    plausible_angle: tuple[float, float] = (-0.2, 3.2)  # a measured leaf angle outside this is not trusted
    # sweeping a leaf open from behind once the grasp came off it (SweepLeaf)
    sweep_from: float = 1.0  # rad: from this opening on, a lost grasp is followed by the sweep instead of a re-grasp
    sweep_radius: float = 0.7  # push this far out along the leaf, as a fraction of its width
    sweep_clearance: float = 0.1  # m: round the free edge this far beyond it and off its front face
    sweep_behind: float = 0.06  # m: off the back face before pushing
    sweep_press: float = 0.02  # m: the push target lies this far inside the leaf
    sweep_release_steps: int = 5
    sweep_waypoint_steps: int = 12
    sweep_reached: float = 0.03  # m
    regrasp_match: float = 0.08  # a re-seen handle this close to the predicted one replaces it


GRASP = GraspTuning()
DRAWER = DrawerTuning()
DOOR = DoorTuning()


@dataclass
class CabinetMemory:
    """What the cabinet plans' sub-tasks share in one episode (world frame, m, rad). Perceive fills the grasp
    geometry; a retry changes the attempt's fields; the door plan adds the leaf's geometry and its rest copies."""
    # the front and the handle, as perceived
    normal: Optional[np.ndarray] = None  # the front's horizontal unit normal, toward the robot (turned with a leaf)
    lateral: Optional[np.ndarray] = None  # the in-plane horizontal axis, up x normal
    handle: Optional[cp.HandleEstimate] = None
    hook: Optional[np.ndarray] = None  # a flush pull: the direction the closed fingers hook across its hole; else None
    # this attempt's grasp
    grasp: Optional[np.ndarray] = None  # fingertip-centre target
    rot: Optional[np.ndarray] = None  # hand rotation (columns x, y, z: approach z = -normal)
    yaw_t: float = 0.0  # base yaw facing the front
    base_xy: Optional[np.ndarray] = None  # base stance that puts the grasp at the comfortable reach
    lift: float = 0.0  # lift height for it
    retries: int = 0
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
    sweep_from: Optional[float] = None  # the angle at which a lost grasp handed over to SweepLeaf; None: no sweep
    # the door's rest geometry (at the first grasp), which a re-aim turns about the hinge
    normal0: Optional[np.ndarray] = None
    lateral0: Optional[np.ndarray] = None
    rot0: Optional[np.ndarray] = None
    yaw0: float = 0.0
    grasp0: Optional[np.ndarray] = None
    hook0: Optional[np.ndarray] = None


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
    est = memory.handle
    across = est.extent_t if memory.hook @ cp.UP < 0.5 else est.extent_z
    return 0.5 * across + tuning.hook_reach


def grasp_target(est: cp.HandleEstimate, normal: np.ndarray, memory: CabinetMemory, tuning: GraspTuning = GRASP) -> np.ndarray:
    """Fingertip centre for a grasp: around the bar, or inside a flush pull's pocket."""
    depth = tuning.hook_insert if memory.hook is not None else grasp_depth(est, tuning)
    return est.center - depth * normal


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


def reaim_at_door_handle(ctx: Context, tuning: GraspTuning = GRASP, door_tuning: DoorTuning = DOOR) -> None:
    """Re-aim at the handle of the partly open leaf: rotate the rest geometry about the hinge."""
    obs, memory = ctx.obs, ctx.memory
    door, sign = memory.door, memory.door_sign
    theta = cp.door_angle(door_link_points(obs), None, door, memory.normal0)
    low, high = door_tuning.plausible_angle
    if theta is None or not (low < theta < high):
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


# ------------------------------------------------------------------------------------------ grasp steps


def grasp_point(memory: CabinetMemory) -> np.ndarray:
    """The grasp target of this attempt: deeper or shallower for a handle, shifted across a flush pull's hole."""
    point = memory.grasp - memory.extra_depth * memory.normal
    if memory.hook is not None:
        point = point + memory.extra_offset * memory.hook
    return point


def hold_base_and_lift(ctx: Context, action: np.ndarray) -> tuple[float, float, float]:
    """Keep the base at its grasp stance and the lift at the grasp height; returns their errors."""
    obs, memory = ctx.obs, ctx.memory
    xy_error, yaw_error = base_servo(obs, ctx.layout, action, memory.base_xy, memory.yaw_t)
    return xy_error, yaw_error, lift_servo(obs, ctx.layout, action, memory.lift)


def retry_grasp(ctx: Context, task: SubTask, why: str, tuning: GraspTuning = GRASP) -> np.ndarray:
    """Open and go back to Backoff for another attempt at another depth, or give up after max_retries."""
    memory = ctx.memory
    memory.retries = memory.retries + 1
    if memory.retries > tuning.max_retries:
        task.failure = f"gave up after {tuning.max_retries} retries ({why})"
        ctx.goto(HoldStill, task.failure)
    else:
        memory.extra_depth = tuning.retry_depths[min(memory.retries, len(tuning.retry_depths) - 1)]
        memory.extra_offset = tuning.hook_retry_offsets[min(memory.retries, len(tuning.hook_retry_offsets) - 1)]
        ctx.goto(Backoff, f"retry {memory.retries}: {why}")
    return ctx.zeros(finger_command(memory))


class GraspStep(SubTask):
    def __init__(self, tuning: GraspTuning = GRASP, name: Optional[str] = None):
        super().__init__(name)
        self.tuning = tuning


class Perceive(GraspStep):
    """Freeze the grasp geometry once the handle is in view; creep forward until it is."""

    def __init__(self, tuning: GraspTuning = GRASP, then: Optional[Callable[[Context], None]] = None):
        super().__init__(tuning)
        self.then = then

    def act(self, ctx):
        if perceive(ctx.obs, ctx.memory, self.tuning):
            if self.then is not None:
                self.then(ctx)
            return None
        if self.steps >= self.tuning.creep_steps:
            self.failure = "no handle points visible"
            ctx.goto(HoldStill, self.failure)
            return None
        action = ctx.zeros(1.0)
        action[ctx.layout.base_forward] = self.tuning.creep_speed
        return action


class Backoff(GraspStep):
    """Only after a failed attempt: open, pull the hand back along its approach axis, then re-aim."""

    def __init__(self, tuning: GraspTuning = GRASP, reaim: Callable[[Context], None] = reaim_at_handle):
        super().__init__(tuning)
        self.reaim = reaim

    def reset(self):
        super().reset()
        self.target = None

    def act(self, ctx):
        if not ctx.memory.retries:
            return None  # the first attempt needs no back-off
        obs = ctx.obs
        if self.target is None:
            hand = obs.hand_pose(SIDE)
            self.target = (obs.tip_center(SIDE) - self.tuning.backoff_distance * hand[:3, 2], hand[:3, :3].copy())
        action = ctx.zeros(finger_command(ctx.memory))
        error = arm_servo(obs, ctx.layout, action, SIDE, *self.target)
        least, most = self.tuning.backoff_steps
        if self.steps >= least and (error < self.tuning.backoff_tolerance or self.steps >= most):
            self.reaim(ctx)
            aim_at_next_grasp(ctx, self.tuning)
            return self.finish_after(action)
        return action


class Approach(GraspStep):
    """Base to the grasp stance, lift to the grasp height, the hand waiting out in front of the handle."""

    def act(self, ctx):
        obs, memory, tuning = ctx.obs, ctx.memory, self.tuning
        action = ctx.zeros(finger_command(ctx.memory))
        xy_error, yaw_error, lift_error = hold_base_and_lift(ctx, action)
        waiting = np.asarray(tuning.reach) - np.array([tuning.pre_grasp + tuning.approach_extra, 0.0, 0.0])
        world = obs.base_transform()[:3, :3] @ waiting
        drop = float(np.clip(memory.grasp[2] - (memory.lift + tuning.shoulder_z), -tuning.approach_max_drop, 0.0))
        target = np.r_[obs.base_xy + world[:2], obs.height + tuning.shoulder_z + drop]
        arm_error = arm_servo(obs, ctx.layout, action, SIDE, target, rot_z(obs.yaw - memory.yaw_t) @ memory.rot)
        errors = (xy_error, abs(yaw_error), abs(lift_error), arm_error)
        if all(value < tol for value, tol in zip(errors, tuning.approach_tolerance)) or self.steps > tuning.approach_steps:
            return self.finish_after(action)
        return action


class PreGrasp(GraspStep):
    """Fingertips to the pre-grasp point out along the front normal, hand in the grasp orientation."""

    def act(self, ctx):
        memory, tuning = ctx.memory, self.tuning
        action = ctx.zeros(finger_command(ctx.memory))
        hold_base_and_lift(ctx, action)
        error = arm_servo(ctx.obs, ctx.layout, action, SIDE, grasp_point(memory) + tuning.pre_grasp * memory.normal, memory.rot)
        position_tol, rotation_tol = tuning.pregrasp_tolerance
        aligned = error < position_tol and hand_rotation_error(ctx.obs, SIDE, memory.rot) < rotation_tol
        if aligned or self.steps >= tuning.pregrasp_steps:
            return self.finish_after(action)
        return action


class Insert(GraspStep):
    """Move in to the grasp point; stop there, or where the fingertips stall against the front."""

    def reset(self):
        super().reset()
        self.previous_tip = None
        self.still_steps = 0

    def tip_settled(self, obs: Observation) -> bool:
        eps, steps, _ = self.tuning.insert_settle
        tip = obs.tip_center(SIDE)
        moved = self.previous_tip is None or np.linalg.norm(tip - self.previous_tip) >= eps
        self.still_steps = 0 if moved else self.still_steps + 1
        self.previous_tip = tip
        return self.still_steps >= steps

    def act(self, ctx):
        obs, memory, tuning = ctx.obs, ctx.memory, self.tuning
        action = ctx.zeros(finger_command(ctx.memory))
        hold_base_and_lift(ctx, action)
        error = arm_servo(obs, ctx.layout, action, SIDE, grasp_point(memory), memory.rot, max_speed=tuning.insert_speed)
        stalled = self.steps >= tuning.insert_settle[2] and self.tip_settled(obs)
        if error < tuning.insert_tolerance or stalled or self.steps >= tuning.insert_steps:
            memory.hold_target = obs.tip_center(SIDE)
            return self.finish_after(action)
        return action


class HookBehindLip(GraspStep):
    """Flush pulls only: from inside the pocket, move the closed fingertips across, behind the panel's lip."""

    def reset(self):
        super().reset()
        self.target = None

    def act(self, ctx):
        obs, memory, tuning = ctx.obs, ctx.memory, self.tuning
        if memory.hook is None:
            return None
        if self.target is None:
            self.target = memory.hold_target + hook_travel(memory, tuning) * memory.hook
        action = ctx.zeros(-1.0)
        hold_base_and_lift(ctx, action)
        error = arm_servo(obs, ctx.layout, action, SIDE, self.target, memory.rot, max_speed=tuning.insert_speed)
        if error < tuning.hook_tolerance or self.steps >= tuning.hook_steps:
            memory.hold_target = obs.tip_center(SIDE)
            return self.finish_after(action)
        return action


class Close(GraspStep):
    """Squeeze in place; a hand that closed on nothing is a retry. (A hooked flush pull has nothing to close on.)"""

    def act(self, ctx):
        memory = ctx.memory
        if memory.hook is not None:
            return None
        action = ctx.zeros(1.0)
        action[ctx.layout.fingers(SIDE)] = -1.0
        hold_base_and_lift(ctx, action)
        arm_servo(ctx.obs, ctx.layout, action, SIDE, memory.hold_target, memory.rot)
        if self.steps + 1 >= self.tuning.close_steps:
            if np.min(ctx.obs.finger_qpos(SIDE)) < self.tuning.finger_closed:
                return retry_grasp(ctx, self, "closed on nothing", self.tuning)
            return self.finish_after(action)
        return action


def slipped(obs: Observation, memory: CabinetMemory, tuning: GraspTuning = GRASP) -> bool:
    """Fingers closed past the handle: the grasp was lost (a hook keeps its fingers closed, so only the motion
    checks of the opening steps can tell it slipped)."""
    if memory.hook is not None:
        return False
    return bool(np.min(obs.finger_qpos(SIDE)) < tuning.finger_closed * tuning.slip_finger_fraction)


# ------------------------------------------------------------------------------------------- drawer


class OpeningMotion(SubTask):
    """The motion that opens the part once it is grasped: `start` holds what it froze at its first step,
    `history` the measured opening of every step (to detect the part stopping at its limit)."""

    def __init__(self, tuning, grasp: GraspTuning = GRASP):
        super().__init__()
        self.tuning, self.grasp = tuning, grasp

    def reset(self):
        super().reset()
        self.start: dict = {}
        self.history: list[float] = []


class PullDrawer(OpeningMotion):
    """Back the base away along the front normal, the hand fixed in the base frame, until the drawer stops."""

    def __init__(self, tuning: DrawerTuning = DRAWER, grasp: GraspTuning = GRASP):
        super().__init__(tuning, grasp)

    def begin(self, obs: Observation, memory: CabinetMemory) -> None:
        base_tf = obs.base_transform()
        self.start = {"tip_b": base_tf[:3, :3].T @ (obs.tip_center(SIDE) - base_tf[:3, 3]),
                      "rot_b": base_tf[:3, :3].T @ memory.rot, "tip": obs.tip_center(SIDE),
                      "front": cp.front_depth(door_link_points(obs), None, memory.normal) or 0.0,
                      "line_xy": obs.base_xy.copy()}

    def act(self, ctx):
        obs, memory, layout, tuning = ctx.obs, ctx.memory, ctx.layout, self.tuning
        normal = memory.normal
        action = ctx.zeros(1.0)
        action[layout.fingers(SIDE)] = -1.0
        if not self.start:
            self.begin(obs, memory)
        start = self.start
        step = self.steps + 1
        speed = min(tuning.pull_speed, tuning.pull_ramp[0] + tuning.pull_ramp[1] * step)
        # keep the base on the pull line through its start, facing the front, and back it away along n
        offset = obs.base_xy - start["line_xy"]
        lateral = offset - (offset @ normal[:2]) * normal[:2]
        base_servo(obs, layout, action, obs.base_xy - lateral, memory.yaw_t)
        forward, left = world_to_ego(speed * 0.5 * normal[:2], obs.yaw)
        action[layout.base_forward] += forward / 0.5
        action[layout.base_left] += left / 0.5
        base_tf = obs.base_transform()
        # a hook pulls by pressing into the lip (friction), so its target stays past where it stopped
        press = self.grasp.hook_press * memory.hook if memory.hook is not None else 0.0
        arm_servo(obs, layout, action, SIDE, base_tf[:3, :3] @ start["tip_b"] + base_tf[:3, 3] + press, base_tf[:3, :3] @ start["rot_b"])
        front = cp.front_depth(door_link_points(obs), None, normal)
        opening = (front - start["front"]) if front is not None else None
        hand_travel = float((obs.tip_center(SIDE) - start["tip"]) @ normal)
        self.history.append(opening if opening is not None else hand_travel)
        memory.opening = self.history[-1]
        if slipped(obs, memory, self.grasp) or (opening is not None and hand_travel - opening > tuning.slip_gap):
            if opening is not None and opening > 0.0:
                memory.grasp = memory.grasp + opening * normal
            return retry_grasp(ctx, self, slip_reason(memory), self.grasp)
        history, window = self.history, tuning.stall_window
        at_limit = (step > tuning.min_steps and len(history) > window and history[-1] - history[-1 - window] < tuning.stall_progress
                    and history[-1] > tuning.stall_min_opening)
        if at_limit or step > tuning.max_steps:
            # why the pull ended: reported by the evaluator only if the episode then fails
            self.failure = (f"the drawer stopped at {history[-1]:.3f} m (taken for its limit)" if at_limit
                            else f"out of pull steps at {history[-1]:.3f} m")
            return None
        return np.clip(action, -1, 1)


# --------------------------------------------------------------------------------------------- door


class SwingDoor(OpeningMotion):
    """Drive hand and base together along the arc about the hinge, turning with the leaf."""

    def __init__(self, tuning: DoorTuning = DOOR, grasp: GraspTuning = GRASP):
        super().__init__(tuning, grasp)

    def act(self, ctx):
        obs, memory, layout, tuning = ctx.obs, ctx.memory, ctx.layout, self.tuning
        door, sign = memory.door, memory.door_sign
        hinge = door.hinge
        action = ctx.zeros(1.0)
        action[layout.fingers(SIDE)] = -1.0
        tip = obs.tip_center(SIDE)
        if not self.start:
            self.start = {"rel": tip[:2] - hinge, "z": tip[2], "rot": memory.rot, "yaw": memory.yaw_t,
                          "theta": memory.theta_grasp}
        start = self.start
        radius0 = float(np.linalg.norm(start["rel"]))
        radius = float(np.linalg.norm(tip[:2] - hinge))
        swung = sign * signed_angle(start["rel"], tip[:2] - hinge)  # opening since the grasp
        theta = start["theta"] + swung
        self.history.append(theta)
        memory.opening = theta
        lead = min(tuning.lead, tuning.max_lead_distance / max(radius0, 0.1))
        if theta > tuning.slow_from:  # the limit is near: do not slam into it
            lead *= tuning.slow_lead_factor
        command = min(swung + lead, tuning.goal - start["theta"])
        target_xy = hinge + rot_2d(sign * command) @ start["rel"] * (0.5 * (radius0 + radius) / max(radius0, 1e-6))
        base_yaw = start["yaw"] + sign * command
        base_xy = target_xy - (rot_z(base_yaw) @ np.asarray(self.grasp.reach))[:2]
        base_servo(obs, layout, action, base_xy, base_yaw, gain=tuning.base_gain, yaw_gain=tuning.base_gain)
        lift_servo(obs, layout, action, memory.lift)
        press = 0.0 if memory.hook is None else self.grasp.hook_press * rot_z(sign * swung) @ memory.hook
        arm_servo(obs, layout, action, SIDE, np.r_[target_xy, start["z"]] + press, rot_z(sign * command) @ start["rot"])
        if slipped(obs, memory, self.grasp) or abs(radius - radius0) > tuning.slip_radius:
            history, window = self.history, tuning.stall_window
            halted = len(history) > window and history[-1] - history[-1 - window] < tuning.stall_progress
            if theta > tuning.slow_from and halted:  # torn off at the limit, the leaf stopped: let go, stay still
                memory.finger_hold = 1.0
                self.failure = f"the grasp came off at {theta:.2f} rad, the leaf stopped there: let go"
                return None
            if theta >= tuning.sweep_from:  # open wide enough to push it on from behind: no grip needed
                memory.sweep_from = theta
                ctx.goto(SweepLeaf, f"{slip_reason(memory)} at {theta:.2f} rad: sweep it open from behind")
                return ctx.zeros(1.0)
            return retry_grasp(ctx, self, slip_reason(memory), self.grasp)
        memory.theta_pull = theta
        history, window = self.history, tuning.stall_window
        step = self.steps + 1
        stalled = (step > tuning.min_steps and len(history) > window and history[-1] - history[-1 - window] < tuning.stall_progress
                   and theta > tuning.stall_min_angle)
        if theta >= tuning.goal - tuning.goal_margin or stalled or step > tuning.max_steps:
            # why the swing ended: reported by the evaluator only if the episode then fails
            self.failure = (f"the leaf stopped at {theta:.2f} rad (taken for its limit)" if stalled
                            else f"swung to {theta:.2f} rad, the goal" if step <= tuning.max_steps
                            else f"out of swing steps at {theta:.2f} rad")
            return None
        return np.clip(action, -1, 1)


def slip_reason(memory: CabinetMemory) -> str:
    return "the hook slipped out of the pull while pulling" if memory.hook is not None else "slipped while pulling"


class SweepLeaf(SubTask):
    """Only after the grasp came off a leaf already open wide: let go, bring the closed hand round the free edge
    to behind the leaf, and push the leaf's back face on along its arc, hand and base together.

    From about 60 degrees on, the back face of the leaf faces the space in front of the doorway, which the hand
    reaches in its grasp orientation (fingers toward the cabinet); the push needs no grip."""

    def __init__(self, tuning: DoorTuning = DOOR, grasp: GraspTuning = GRASP):
        super().__init__()
        self.tuning, self.grasp = tuning, grasp

    def reset(self):
        super().reset()
        self.stage, self.stage_steps, self.theta, self.history = "release", 0, None, []

    def leaf_angle(self, ctx) -> float:
        memory, tuning = ctx.memory, self.tuning
        theta = cp.door_angle(door_link_points(ctx.obs), None, memory.door, memory.normal0)
        low, high = tuning.plausible_angle
        if theta is not None and low < theta < high:
            self.theta = theta
        return self.theta if self.theta is not None else memory.sweep_from

    def leaf_point(self, memory: CabinetMemory, theta: float, radius: float, behind: float) -> np.ndarray:
        """A point `radius` from the hinge along the leaf at `theta`, `behind` metres off its back face."""
        door, sign = memory.door, memory.door_sign
        turn = rot_2d(sign * theta)
        along = turn @ (-door.hinge_sign * memory.lateral0[:2])
        out = turn @ memory.normal0[:2]
        return door.hinge + radius * along - behind * out

    def act(self, ctx):
        obs, memory, layout, tuning = ctx.obs, ctx.memory, ctx.layout, self.tuning
        if memory.sweep_from is None:
            return None  # the swing ended by itself
        theta = self.leaf_angle(ctx)
        self.history.append(theta)
        width = memory.door.width
        action = ctx.zeros(-1.0)
        lift_servo(obs, layout, action, memory.lift)
        z = memory.grasp0[2]
        if self.stage == "release":  # open and pull the hand straight back off the handle
            action[layout.fingers(SIDE)] = 1.0
            hand = obs.hand_pose(SIDE)
            arm_servo(obs, layout, action, SIDE, obs.tip_center(SIDE) - 0.05 * hand[:3, 2], hand[:3, :3])
            waypoints = []
        else:
            beyond = width + tuning.sweep_clearance
            waypoints = {"round": [self.leaf_point(memory, theta, beyond, -tuning.sweep_clearance),
                                   self.leaf_point(memory, theta, beyond, tuning.sweep_behind)],
                         "behind": [self.leaf_point(memory, theta, tuning.sweep_radius * width, tuning.sweep_behind)],
                         "push": [self.leaf_point(memory, min(theta + tuning.lead, tuning.goal), tuning.sweep_radius * width,
                                                  -tuning.sweep_press)]}[self.stage]
        error = np.inf
        if waypoints:
            target = waypoints[min(self.stage_steps // tuning.sweep_waypoint_steps, len(waypoints) - 1)]
            base_xy = target - (rot_z(memory.yaw0) @ np.asarray(self.grasp.reach))[:2]
            base_servo(obs, layout, action, base_xy, memory.yaw0, gain=tuning.base_gain, yaw_gain=tuning.base_gain)
            error = arm_servo(obs, layout, action, SIDE, np.r_[target, z], memory.rot0)
        self.stage_steps += 1
        if self.stage == "release":
            stage_done = self.stage_steps >= tuning.sweep_release_steps
        elif self.stage == "round":  # its last waypoint reached, or both waypoints' time spent
            stage_done = self.stage_steps >= 2 * tuning.sweep_waypoint_steps or (
                self.stage_steps > tuning.sweep_waypoint_steps and error < tuning.sweep_reached)
        elif self.stage == "behind":
            stage_done = self.stage_steps >= tuning.sweep_waypoint_steps or error < tuning.sweep_reached
        else:
            stage_done = False
        if stage_done:
            self.stage = {"release": "round", "round": "behind", "behind": "push"}[self.stage]
            self.stage_steps = 0
        window = tuning.stall_window
        stalled = self.stage == "push" and self.stage_steps > tuning.min_steps and len(self.history) > window and (
            self.history[-1] - self.history[-1 - window] < tuning.stall_progress)
        if theta >= tuning.goal - tuning.goal_margin or stalled:
            self.failure = f"swept the leaf from {memory.sweep_from:.2f} to {theta:.2f} rad, where it stopped"
            memory.finger_hold = -1.0
            return None
        return np.clip(action, -1, 1)


class HoldStill(SubTask):
    """Keep still until the episode ends (fingers closed on the handle, or open after letting go)."""

    def act(self, ctx):
        return ctx.zeros(ctx.memory.finger_hold)


def grasp_steps(then: Optional[Callable[[Context], None]] = None, reaim: Callable[[Context], None] = reaim_at_handle,
                tuning: GraspTuning = GRASP) -> list[SubTask]:
    return [Perceive(tuning, then), Backoff(tuning, reaim), Approach(tuning), PreGrasp(tuning), Insert(tuning),
            HookBehindLip(tuning), Close(tuning)]


@plan_for_task("OpenCabinetDrawer")
def make_drawer_plan() -> Plan:
    return Plan(grasp_steps() + [PullDrawer(), HoldStill()], SINGLE_ARM_ACTION, idle_fingers=-1.0, memory=CabinetMemory)


@plan_for_task("OpenCabinetDoor")
def make_door_plan() -> Plan:
    return Plan(grasp_steps(estimate_door_geometry, reaim_at_door_handle) + [SwingDoor(), SweepLeaf(), HoldStill()],
                SINGLE_ARM_ACTION, idle_fingers=-1.0, memory=CabinetMemory)
