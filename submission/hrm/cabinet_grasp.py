"""The grasp sequence both cabinet plans share: Perceive -> [Backoff] -> Approach -> PreGrasp -> Insert ->
[HookBehindLip] -> Close, and the retry that a failed grasp or a slip goes back to."""
from __future__ import annotations

from typing import Callable, Optional

import numpy as np

from ..observation import Observation
from .cabinet_aim import aim_at_next_grasp, finger_command, hook_travel, perceive, reaim_at_handle
from .cabinet_memory import CabinetMemory, attempts_text, is_edge_hook, record_attempt
from .cabinet_tuning import DOOR, GRASP, SIDE, DoorTuning, DrawerTuning, GraspTuning
from .core import Context, SubTask
from .motion import arm_servo, base_servo, hand_rotation_error, lift_servo, rot_z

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
    record_attempt(memory, why)
    if memory.retries > tuning.max_retries:
        task.failure = f"gave up after {tuning.max_retries} retries ({why}); attempts: {attempts_text(memory)}"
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
    """Base to the grasp stance, lift to the grasp height, the hand waiting out in front of the handle. A base or lift
    stopped short of its target (by the object, or a lift's end) goes on from where it stands: the arm takes up the rest."""

    def reset(self):
        super().reset()
        self.base_track: list[np.ndarray] = []

    def act(self, ctx):
        obs, memory, tuning = ctx.obs, ctx.memory, self.tuning
        action = ctx.zeros(finger_command(ctx.memory))
        xy_error, yaw_error, lift_error = hold_base_and_lift(ctx, action)
        self.base_track.append(np.r_[obs.base_xy, obs.height])
        waiting = np.asarray(tuning.reach) - np.array([tuning.pre_grasp + tuning.approach_extra, 0.0, 0.0])
        world = obs.base_transform()[:3, :3] @ waiting
        drop = float(np.clip(memory.grasp[2] - (memory.lift + tuning.shoulder_z), -tuning.approach_max_drop, 0.0))
        target = np.r_[obs.base_xy + world[:2], obs.height + tuning.shoulder_z + drop]
        arm_error = arm_servo(obs, ctx.layout, action, SIDE, target, rot_z(obs.yaw - memory.yaw_t) @ memory.rot)
        errors = (xy_error, abs(yaw_error), abs(lift_error), arm_error)
        base_ok, yaw_ok, lift_ok, arm_ok = (value < tol for value, tol in zip(errors, tuning.approach_tolerance))
        settled = base_ok and yaw_ok and lift_ok and arm_ok
        held_short = yaw_ok and arm_ok and self.blocked(xy_error, lift_error)
        if settled or held_short or self.steps > tuning.approach_steps:
            return self.finish_after(action)
        return action

    def blocked(self, xy_error: float, lift_error: float) -> bool:
        """Base and lift short of their targets by at most approach_blocked_gap, and both still over the last
        approach_blocked_window steps."""
        tuning, track = self.tuning, self.base_track
        window = tuning.approach_blocked_window
        return (len(track) > window and max(xy_error, abs(lift_error)) < tuning.approach_blocked_gap
                and float(np.linalg.norm(track[-1] - track[-1 - window])) < tuning.approach_blocked_move)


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


def slip_reason(memory: CabinetMemory) -> str:
    if memory.hook is None:
        return "slipped while pulling"
    return "the edge hook came off while pulling" if is_edge_hook(memory) else "the hook slipped out of the pull while pulling"


def stopped_moving(history: list, tuning) -> bool:
    """The measured opening gained less than tuning.stall_progress over the last tuning.stall_window steps."""
    window = tuning.stall_window
    return len(history) > window and history[-1] - history[-1 - window] < tuning.stall_progress


def reach_from_rest_stance(obs: Observation, layout, action: np.ndarray, memory: CabinetMemory, target_xy: np.ndarray,
                           rotation: np.ndarray, base_gain: float, tuning: GraspTuning = GRASP) -> float:
    """Base facing the closed front (memory.yaw0) where it puts `target_xy` at the comfortable reach, fingertips
    servoed there at the first grasp's height; returns the fingertips' distance from it."""
    base_xy = target_xy - (rot_z(memory.yaw0) @ np.asarray(tuning.reach))[:2]
    base_servo(obs, layout, action, base_xy, memory.yaw0, gain=base_gain, yaw_gain=base_gain)
    return arm_servo(obs, layout, action, SIDE, np.r_[target_xy, memory.grasp0[2]], rotation)


class StagedLeafMotion(SubTask):
    """A motion on the leaf without a grip, in stages (`stage`, steps spent in it), from `first_stage`; `theta` the
    leaf angle it last took, `history` the angle of every step (to detect the leaf stopping)."""

    first_stage = ""

    def __init__(self, tuning: DoorTuning = DOOR, grasp: GraspTuning = GRASP):
        super().__init__()
        self.tuning, self.grasp = tuning, grasp

    def reset(self):
        super().reset()
        self.stage, self.stage_steps, self.theta, self.history = self.first_stage, 0, None, []


class OpeningMotion(SubTask):
    """The motion that opens the part once it is grasped: `start` holds what it froze at its first step,
    `history` the measured opening of every step (to detect the part stopping at its limit). Door and drawer
    subclasses supply their kind's tuning: no default here."""

    def __init__(self, tuning: DoorTuning | DrawerTuning, grasp: GraspTuning = GRASP):
        super().__init__()
        self.tuning, self.grasp = tuning, grasp

    def reset(self):
        super().reset()
        self.start: dict = {}
        self.history: list[float] = []


class HoldStill(SubTask):
    """Keep still until the episode ends (fingers closed on the handle, or open after letting go)."""

    def act(self, ctx):
        return ctx.zeros(ctx.memory.finger_hold)
