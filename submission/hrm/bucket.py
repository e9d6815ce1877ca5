"""HRM plan for MoveBucket: squeeze the bucket between the two hands, lift it, carry it onto the platform.

Strategy (all estimates from the observation):
1. Perceive (step 0): bucket centre / rim height / lateral half width from the tall non-robot cluster, the ball
   (cyan), the platform centre from the flat patch at the platform-top height. IK (in the base frame) gives the
   joint targets of an open pre-grasp pose and of a squeeze pose for both arms: hands beside the bucket at
   about mid height, approach axes pointing at the bucket axis, finger opening horizontal.
2. Approach: face the bucket, put its centre DIST ahead of the base, lower the lift, open the arms.
3. Squeeze: drive both arms to the squeeze pose (targets inside the wall, so the joint P hold presses).
4. Lift with the lift joint while holding; check that the hands did not close on nothing (retry once).
5. Carry: holonomic base servo that brings the held bucket over the platform centre while turning the base
   toward the platform (so the body stays off the platform).
6. Lower onto the platform, open the arms, back off a little and stay still.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional

import numpy as np

from spec2021 import DUAL_ARM_ACTION

from .bucket_perception import (
    PLATFORM_TOP_Z,
    cyan_mask,
    estimate_bucket,
    estimate_platform,
    solve_press_ik,
)
from .core import Call, Plan, SubTask
from .motion import joint_servo, lift_servo, rot_2d, world_base_action, wrap_angle
from .registry import plan_for_task

LAYOUT = DUAL_ARM_ACTION


@dataclass(frozen=True)
class BucketTuning:
    """The plan's numbers (m, rad, s, steps of 0.05 s)."""
    dist: float = 0.6  # bucket axis ahead of the base while held (body box half length 0.15 + platform half diagonal 0.42)
    grasp_height: float = 0.15  # lift height while grasping
    lift_by: float = 0.2  # bucket bottom 0.2 m up: clears the 0.1 m platform top
    pre_gap: float = 0.08  # pre-grasp clearance outside the wall
    squeeze_depth: float = 0.06  # squeeze targets this far inside the wall (the finger pads reach ~2 cm past the tip point)
    wide_lateral: float = 0.4  # hands first go this far out at the grasp height, then move inward
    arm_gain: float = 6.0  # joint P gain (1/s)
    arm_max: float = 2.0  # rad/s
    max_base: float = 0.35  # m/s while carrying
    fingers: float = -1.0  # closed: one contact point per hand, exactly on the press line
    init_q: tuple[float, ...] = (0.0, 0.0, 0.0, -1.5, 0.0, 3.0, 0.78)
    wide_clearance: float = 0.12  # the wide pose clears the bucket's outer wall by this
    # Approach
    approach_gain: float = 2.5
    approach_speed: float = 0.4  # m/s
    approach_yaw_gain: float = 4.0
    approach_yaw_rate_max: float = 1.5  # rad/s
    settled_tolerance: tuple[float, float, float] = (0.015, 0.02, 0.015)  # base xy, yaw, lift
    wide_reached: tuple[float, float] = (0.08, 0.03)  # arm joints (rad), lift (m): the hands are out wide
    pre_reached: float = 0.05  # arm joints (rad): the hands are at the pre-grasp pose
    # Squeeze, Lift
    arms_still: float = 0.05  # rad/s: the squeeze is done when no arm joint moves faster
    min_empty_gap: float = 0.04  # the gap of hands that closed on nothing is at least this
    empty_gap_margin: float = 0.015
    # Carry, Lower
    carry_gain: float = 2.0
    carry_high_margin: float = 0.04  # the bucket counts as lifted within this of lift_by
    carry_hold_back: float = 0.45  # not yet lifted: stay put while the bucket is this close to the platform
    carry_yaw_gain: float = 2.5
    carry_yaw_rate_max: float = 0.8
    carry_yaw_tolerance: float = 0.05
    carry_still: float = 0.05  # m/s: the base has stopped
    lower_below_top: float = 0.015  # lower the lift until the bucket bottom is this far below the platform top
    lower_gain: float = 2.0
    lower_speed: float = 0.1  # m/s per axis while lowering
    lower_lift_speed: float = 0.25
    lower_stalled: tuple[float, int, int] = (0.01, 3, 3)  # lift speed below this for n steps, after m steps
    lower_tolerance: float = 0.004
    release_back_speed: float = -0.3  # normalized


TUNING = BucketTuning()
SIDES = ("right", "left")
SIDE_SIGN = {"right": -1.0, "left": 1.0}



def arm_command(ctx, action: np.ndarray, side: str, q_target: np.ndarray) -> None:
    joint_servo(LAYOUT, action, side, ctx.obs.arm_qpos(side), q_target, TUNING.arm_gain, TUNING.arm_max)


def base_command(obs, action: np.ndarray, world_vel: np.ndarray, yaw_rate: float) -> None:
    world_base_action(obs, LAYOUT, action, np.asarray(world_vel, dtype=np.float64), yaw_rate)


def lift_command(obs, action: np.ndarray, target: float, max_speed: float = 0.4) -> None:
    lift_servo(obs, LAYOUT, action, target, gain=8.0, max_speed=max_speed)


def tips_base_frame(obs) -> dict:
    """Tip centres of both arms in the base frame (x forward, y left, z world height)."""
    out = {}
    for side in SIDES:
        tip = obs.tip_center(side)
        out[side] = obs.to_base_frame(tip[None])[0]
    return out


@dataclass
class BucketMemory:
    """What the MoveBucket plan's steps share in one episode (world frame, m, rad; base-frame where named)."""
    bucket: Optional[object] = None  # bucket_perception's estimate, frozen by Perceive
    platform: Optional[object] = None
    platform_xy: Optional[np.ndarray] = None  # the target platform's centre
    platform_top: float = PLATFORM_TOP_Z
    approach_yaw: float = 0.0  # base yaw facing the bucket
    q: Optional[dict] = None  # arm joint targets per stage ("wide", "pre", "grip") and side
    ik_error: float = 0.0  # m: the worst position error of those targets
    perception_failed: Optional[str] = None  # why Perceive froze no estimate
    grip_gap: Optional[float] = None  # m between the fingertips once squeezed (an empty grip closes further)
    held_offset: Optional[np.ndarray] = None  # (2,) the bucket's centre in the base frame while held
    grip_height: Optional[float] = None  # the lift height at the grip
    carry_timeout: Optional[float] = None  # m from the target when the carry ran out of steps; None: it arrived


class BucketStep(SubTask):
    """Common helpers: an action with both arms driven to joint targets, fingers open.

    Once any step of the plan failed (the plan's failure), the remaining steps are skipped (Idle still runs).
    """

    skip_after_failure = True

    def __call__(self, ctx):
        if self.skip_after_failure and ctx.plan is not None and ctx.plan.failure and not self.done:
            self.done = True
            return None
        return super().__call__(ctx)

    def new_action(self, ctx, q_targets: Optional[dict] = None, fingers: float = TUNING.fingers) -> np.ndarray:
        action = ctx.zeros(fingers)
        if q_targets is not None:
            for side in SIDES:
                arm_command(ctx, action, side, q_targets[side])
        return action


def perceive(ctx) -> None:
    """Freeze the bucket, ball and platform estimates and the arm joint targets."""
    obs, mem = ctx.obs, ctx.memory
    xyz, rgb = obs.scene_colors(0.005)
    bucket = estimate_bucket(xyz, rgb, obs.base_xy)
    if bucket is None:
        mem.perception_failed = "no bucket cluster above the platform height"
        return
    platform = estimate_platform(xyz, bucket.center, 0.3, viewer_xy=obs.base_xy)
    mem.bucket, mem.platform = bucket, platform
    mem.platform_xy = platform.center.copy()
    mem.platform_top = PLATFORM_TOP_Z
    toward = bucket.center - obs.base_xy
    mem.approach_yaw = math.atan2(toward[1], toward[0])
    plan_arm_targets(mem, bucket)


def plan_arm_targets(mem: BucketMemory, bucket) -> None:
    targets = {"wide": {}, "pre": {}, "grip": {}}
    errors = []
    wide_y = max(TUNING.wide_lateral, bucket.outer_half_width + TUNING.wide_clearance)
    for side in SIDES:
        sign = SIDE_SIGN[side]
        wide = np.array([TUNING.dist, sign * wide_y, bucket.grasp_z])
        pre = np.array([TUNING.dist, sign * (bucket.half_width + TUNING.pre_gap), bucket.grasp_z])
        grip = np.array([TUNING.dist, sign * max(bucket.half_width - TUNING.squeeze_depth, TUNING.min_empty_gap), bucket.grasp_z])
        q_wide, pe0, _ = solve_press_ik(side, TUNING.grasp_height, wide, TUNING.init_q, iters=80)
        q_pre, pe, re = solve_press_ik(side, TUNING.grasp_height, pre, q_wide, iters=50)
        q_grip, pe2, re2 = solve_press_ik(side, TUNING.grasp_height, grip, q_pre, iters=40)
        targets["wide"][side], targets["pre"][side], targets["grip"][side] = q_wide, q_pre, q_grip
        errors.append(max(pe0, pe, pe2))
    mem.q = targets
    mem.ik_error = float(max(errors))


class Approach(BucketStep):
    """Face the bucket, put it DIST ahead, lower the lift, open the arms into the pre-grasp pose."""

    def __init__(self, max_steps: int = 55):
        super().__init__("Approach")
        self.max_steps = max_steps
        self._wide_done = False

    def reset(self):
        super().reset()
        self._wide_done = False

    def act(self, ctx):
        mem, obs = ctx.memory, ctx.obs
        if mem.bucket is None:
            self.failure = mem.perception_failed or "no bucket estimate"
            return None
        yaw_t = mem.approach_yaw
        toward = np.array([math.cos(yaw_t), math.sin(yaw_t)])
        base_t = mem.bucket.center - TUNING.dist * toward
        error = base_t - obs.base_xy
        velocity = TUNING.approach_gain * error
        speed = np.linalg.norm(velocity)
        if speed > TUNING.approach_speed:
            velocity *= TUNING.approach_speed / speed
        eyaw = wrap_angle(yaw_t - obs.yaw)
        stage = "pre" if self._wide_done else "wide"
        action = self.new_action(ctx, mem.q[stage])
        yaw_rate = float(np.clip(TUNING.approach_yaw_gain * eyaw, -TUNING.approach_yaw_rate_max, TUNING.approach_yaw_rate_max))
        base_command(obs, action, velocity, yaw_rate)
        lift_command(obs, action, TUNING.grasp_height)
        arm_err = max(np.max(np.abs(mem.q[stage][side] - obs.arm_qpos(side))) for side in SIDES)
        lift_error = abs(obs.height - TUNING.grasp_height)
        xy_tolerance, yaw_tolerance, lift_tolerance = TUNING.settled_tolerance
        settled = np.linalg.norm(error) < xy_tolerance and abs(eyaw) < yaw_tolerance and lift_error < lift_tolerance
        if not self._wide_done:
            if arm_err < TUNING.wide_reached[0] and lift_error < TUNING.wide_reached[1]:
                self._wide_done = True
        elif (settled and arm_err < TUNING.pre_reached) or self.steps >= self.max_steps:
            return None
        return action


class Squeeze(BucketStep):
    """Close both arms onto the bucket (targets inside the wall); finishes when the arms stop moving."""

    def __init__(self, min_steps: int = 8, max_steps: int = 20):
        super().__init__("Squeeze")
        self.min_steps, self.max_steps = min_steps, max_steps

    def act(self, ctx):
        mem, obs = ctx.memory, ctx.obs
        action = self.new_action(ctx, mem.q["grip"])
        lift_command(obs, action, TUNING.grasp_height)
        qvel = np.concatenate([obs.agent[obs.layout.arm_qvel(side)] for side in SIDES])
        if self.steps >= self.max_steps or (self.steps >= self.min_steps and np.max(np.abs(qvel)) < TUNING.arms_still):
            tips = tips_base_frame(obs)
            gap = tips["left"][1] - tips["right"][1]
            mem.grip_gap = float(gap)
            c_base = obs.to_base_frame(np.append(mem.bucket.center, 0.0)[None])[0]
            mem.held_offset = np.array([c_base[0], 0.5 * (tips["left"][1] + tips["right"][1])])
            mem.grip_height = obs.height
            return None
        return action


class LiftHold(BucketStep):
    """Lift while holding; fails if the hands closed on nothing (gap at the empty squeeze targets)."""

    def __init__(self, until: float = 0.1, max_steps: int = 30):
        super().__init__("Lift")
        self.until, self.max_steps = until, max_steps

    def act(self, ctx):
        mem, obs = ctx.memory, ctx.obs
        empty_gap = 2 * max(mem.bucket.half_width - TUNING.squeeze_depth, TUNING.min_empty_gap)
        if mem.grip_gap < empty_gap + TUNING.empty_gap_margin:
            self.failure = f"hands closed on nothing (gap {mem.grip_gap:.3f} m)"
            return None
        if obs.height >= mem.grip_height + self.until or self.steps >= self.max_steps:
            return None
        action = self.new_action(ctx, mem.q["grip"])
        lift_command(obs, action, mem.grip_height + TUNING.lift_by)
        return action


def held_bucket_xy(obs, mem) -> np.ndarray:
    return obs.base_xy + rot_2d(obs.yaw) @ mem.held_offset


class Carry(BucketStep):
    """Bring the held bucket over the platform centre, turning the base to face the platform."""

    def __init__(self, tol: float = 0.015, max_steps: int = 110):
        super().__init__("Carry")
        self.tol, self.max_steps = tol, max_steps

    def act(self, ctx):
        mem, obs = ctx.memory, ctx.obs
        target = mem.platform_xy
        error = target - held_bucket_xy(obs, mem)
        to_p = target - obs.base_xy
        yaw_t = math.atan2(to_p[1], to_p[0])
        eyaw = wrap_angle(yaw_t - obs.yaw)
        velocity = TUNING.carry_gain * error
        speed = np.linalg.norm(velocity)
        if speed > TUNING.max_base:
            velocity *= TUNING.max_base / speed
        # until the bucket is high enough, do not move toward the platform
        high = obs.height >= mem.grip_height + TUNING.lift_by - TUNING.carry_high_margin
        if not high and np.linalg.norm(error) < TUNING.carry_hold_back:
            velocity *= 0.0
        yaw_rate = float(np.clip(TUNING.carry_yaw_gain * eyaw, -TUNING.carry_yaw_rate_max, TUNING.carry_yaw_rate_max))
        action = self.new_action(ctx, mem.q["grip"])
        base_command(obs, action, velocity, yaw_rate)
        lift_command(obs, action, mem.grip_height + TUNING.lift_by)
        base_speed = np.linalg.norm(obs.agent[obs.layout.base_velocity])
        arrived = (np.linalg.norm(error) < self.tol and abs(eyaw) < TUNING.carry_yaw_tolerance
                   and base_speed < TUNING.carry_still and high)
        if arrived or self.steps >= self.max_steps:
            if self.steps >= self.max_steps:
                mem.carry_timeout = float(np.linalg.norm(error))
            return None
        return action


class Lower(BucketStep):
    """Lower the lift until the bucket sits on the platform (bottom at the platform top)."""

    def __init__(self, max_steps: int = 25):
        super().__init__("Lower")
        self.max_steps = max_steps
        self._stall = 0

    def reset(self):
        super().reset()
        self._stall = 0

    def act(self, ctx):
        mem, obs = ctx.memory, ctx.obs
        target_h = mem.grip_height + mem.platform_top - TUNING.lower_below_top
        error = mem.platform_xy - held_bucket_xy(obs, mem)
        velocity = TUNING.lower_gain * error
        action = self.new_action(ctx, mem.q["grip"])
        base_command(obs, action, np.clip(velocity, -TUNING.lower_speed, TUNING.lower_speed), 0.0)
        lift_command(obs, action, target_h, max_speed=TUNING.lower_lift_speed)
        lift_speed = obs.agent[obs.layout.height_velocity]
        still_below, still_steps, after_steps = TUNING.lower_stalled
        self._stall = self._stall + 1 if (abs(lift_speed) < still_below and self.steps > after_steps) else 0
        if abs(obs.height - target_h) < TUNING.lower_tolerance or self._stall >= still_steps or self.steps >= self.max_steps:
            return None
        return action


class Release(BucketStep):
    """Open the arms to the pre-grasp pose, then back the base off a little."""

    def __init__(self, open_steps: int = 10, back_steps: int = 6):
        super().__init__("Release")
        self.open_steps, self.back_steps = open_steps, back_steps

    def act(self, ctx):
        mem, obs = ctx.memory, ctx.obs
        if self.steps >= self.open_steps + self.back_steps:
            return None
        action = self.new_action(ctx, mem.q["pre"])
        lift_command(obs, action, obs.height)
        if self.steps >= self.open_steps:
            action[LAYOUT.base_forward] = TUNING.release_back_speed
        return action


class Idle(BucketStep):
    skip_after_failure = False

    def __init__(self):
        super().__init__("Idle")

    def act(self, ctx):
        # a success ends the episode 10 static steps after it starts; still running 25 steps in: record why (once)
        if self.steps == 25 and self.failure is None:
            self.failure = self.diagnose(ctx)
        return ctx.zeros(1.0)

    @staticmethod
    def diagnose(ctx) -> str:
        """One subsampled look at the cloud after the release: where are the ball and the bucket top."""
        mem, obs = ctx.memory, ctx.obs
        if ctx.plan is not None and ctx.plan.failure:
            return ctx.plan.failure
        if mem.bucket is None:
            return "no bucket estimate"
        why = []
        xyz, rgb = obs.scene_colors(0.005)
        xyz, rgb = xyz[::2], rgb[::2]
        cy = cyan_mask(rgb)
        if cy.sum() >= 5:
            ball = xyz[cy].mean(axis=0)
            if ball[2] < PLATFORM_TOP_Z + 0.03:
                why.append(f"ball out of the bucket (ball centre z {ball[2]:.2f} m)")
            elif np.linalg.norm(ball[:2] - mem.platform_xy) > 0.3:
                why.append("bucket not over the platform")
        near = (np.linalg.norm(xyz[:, :2] - mem.platform_xy, axis=1) < 0.45) & (xyz[:, 2] > PLATFORM_TOP_Z + 0.01) & ~cy
        expected = mem.bucket.rim_z + PLATFORM_TOP_Z
        if near.sum() >= 20:
            top = float(np.percentile(xyz[near, 2], 99))
            if abs(top - expected) > 0.05:
                why.append(f"bucket tilted or lying (top at {top:.2f} m, upright {expected:.2f} m)")
        else:
            why.append("no bucket points over the platform")
        if mem.carry_timeout is not None:
            why.append(f"carry timed out {mem.carry_timeout:.2f} m from the target")
        return "not a success after the release: " + ("; ".join(why) if why else "unknown (bucket not static?)")


@plan_for_task("MoveBucket")
def make_plan() -> Plan:
    subtasks = [
        Call(perceive, "Perceive"),
        Approach(),
        Squeeze(),
        LiftHold(),
        Carry(),
        Lower(),
        Release(),
        Idle(),
    ]
    return Plan(subtasks, LAYOUT, memory=BucketMemory)
