"""HRM plan for MoveBucket-v0: squeeze the bucket between the two hands, lift it, carry it onto the platform.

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
from typing import Optional

import numpy as np

from ..layout import ARM_JOINT_SPEED, BASE_LINEAR_SPEED, BASE_YAW_RATE, DUAL_ARM_ACTION, HEIGHT_SPEED
from .core import Call, Plan, SubTask
from .bucket_perception import (PLATFORM_TOP_Z, cyan_mask, estimate_bucket, estimate_platform, solve_press_ik, tip_and_jacobian)
from .. import kinematics as kin

LAYOUT = DUAL_ARM_ACTION
SIDES = ("right", "left")
SIDE_SIGN = {"right": -1.0, "left": 1.0}

DIST = 0.6  # bucket axis ahead of the base while held (body box half length 0.15 + platform half diagonal 0.42)
GRASP_HEIGHT = 0.15  # lift height while grasping
LIFT_BY = 0.2  # bucket bottom 0.2 m up: clears the 0.1 m platform top
PRE_GAP = 0.08  # pre-grasp clearance outside the wall
SQUEEZE_DEPTH = 0.06  # squeeze targets this far inside the wall (the finger pads reach ~2 cm past the tip point)
WIDE_LATERAL = 0.4  # hands first go this far out at the grasp height, then move inward
ARM_GAIN = 6.0  # joint P gain (1/s)
ARM_MAX = 2.0  # rad/s
MAX_BASE = 0.35  # m/s while carrying
FINGERS = -1.0  # closed: one contact point per hand, exactly on the press line
INIT_Q = np.array([0.0, 0.0, 0.0, -1.5, 0.0, 3.0, 0.78])


def wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


def rot2(yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s], [s, c]])


def arm_command(q: np.ndarray, q_target: np.ndarray, gain: float = ARM_GAIN, vmax: float = ARM_MAX) -> np.ndarray:
    return np.clip(gain * (np.asarray(q_target) - q), -vmax, vmax) / ARM_JOINT_SPEED


def lift_command(h: float, h_target: float, vmax: float = 0.4, gain: float = 8.0) -> float:
    return float(np.clip(gain * (h_target - h), -vmax, vmax) / HEIGHT_SPEED)


def base_command(obs, world_vel: np.ndarray, yaw_rate: float) -> np.ndarray:
    """World-frame base velocity (m/s) and yaw rate (rad/s) -> normalized ego-centric actions."""
    ego = rot2(-obs.yaw) @ np.asarray(world_vel, dtype=np.float64)
    return np.array([ego[0] / BASE_LINEAR_SPEED, ego[1] / BASE_LINEAR_SPEED, yaw_rate / BASE_YAW_RATE])


def tips_base_frame(obs) -> dict:
    """Tip centres of both arms in the base frame (x forward, y left, z world height)."""
    out = {}
    for side in SIDES:
        p = obs.tip_center(side)
        out[side] = obs.to_base_frame(p[None])[0]
    return out


class BucketStep(SubTask):
    """Common helpers: an action with both arms driven to joint targets, fingers open.

    Once any step of the plan failed (memory["failed"]), the remaining steps are skipped (Idle still runs).
    """

    skip_after_failure = True

    def __call__(self, ctx):
        if self.skip_after_failure and ctx.memory.get("failed") and not self.done:
            self.done = True
            return None
        out = super().__call__(ctx)
        if self.failure is not None:
            ctx.memory.setdefault("failed", f"{self.name}: {self.failure}")
        return out

    def new_action(self, ctx, q_targets: Optional[dict] = None, fingers: float = FINGERS) -> np.ndarray:
        a = ctx.zeros(fingers)
        if q_targets is not None:
            for side in SIDES:
                a[LAYOUT.arm(side)] = arm_command(ctx.obs.arm_qpos(side), q_targets[side])
        return a


def perceive(ctx) -> None:
    """Freeze the bucket, ball and platform estimates and the arm joint targets."""
    obs, mem = ctx.obs, ctx.memory
    xyz, rgb = obs.scene_colors(0.005)
    bucket = estimate_bucket(xyz, rgb, obs.base_xy)
    if bucket is None:
        mem["perception_failed"] = "no bucket cluster above the platform height"
        return
    platform = estimate_platform(xyz, bucket.center, 0.3, viewer_xy=obs.base_xy)
    mem["bucket"], mem["platform"] = bucket, platform
    mem["platform_xy"] = platform.center.copy()
    mem["platform_top"] = PLATFORM_TOP_Z
    u = bucket.center - obs.base_xy
    mem["approach_yaw"] = math.atan2(u[1], u[0])
    plan_arm_targets(mem, bucket)


def plan_arm_targets(mem: dict, bucket) -> None:
    targets = {"wide": {}, "pre": {}, "grip": {}}
    errors = []
    wide_y = max(WIDE_LATERAL, bucket.outer_half_width + 0.12)
    for side in SIDES:
        s = SIDE_SIGN[side]
        wide = np.array([DIST, s * wide_y, bucket.grasp_z])
        pre = np.array([DIST, s * (bucket.half_width + PRE_GAP), bucket.grasp_z])
        grip = np.array([DIST, s * max(bucket.half_width - SQUEEZE_DEPTH, 0.04), bucket.grasp_z])
        q_wide, pe0, _ = solve_press_ik(side, GRASP_HEIGHT, wide, INIT_Q, iters=80)
        q_pre, pe, re = solve_press_ik(side, GRASP_HEIGHT, pre, q_wide, iters=50)
        q_grip, pe2, re2 = solve_press_ik(side, GRASP_HEIGHT, grip, q_pre, iters=40)
        targets["wide"][side], targets["pre"][side], targets["grip"][side] = q_wide, q_pre, q_grip
        errors.append(max(pe0, pe, pe2))
    mem["q"] = targets
    mem["ik_error"] = float(max(errors))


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
        if "bucket" not in mem:
            self.failure = mem.get("perception_failed", "no bucket estimate")
            return None
        yaw_t = mem["approach_yaw"]
        u = np.array([math.cos(yaw_t), math.sin(yaw_t)])
        base_t = mem["bucket"].center - DIST * u
        e = base_t - obs.base_xy
        v = 2.5 * e
        n = np.linalg.norm(v)
        if n > 0.4:
            v *= 0.4 / n
        eyaw = wrap(yaw_t - obs.yaw)
        stage = "pre" if self._wide_done else "wide"
        a = self.new_action(ctx, mem["q"][stage])
        a[:3] = base_command(obs, v, float(np.clip(4.0 * eyaw, -1.5, 1.5)))
        a[LAYOUT.height] = lift_command(obs.height, GRASP_HEIGHT)
        arm_err = max(np.max(np.abs(mem["q"][stage][s] - obs.arm_qpos(s))) for s in SIDES)
        settled = (np.linalg.norm(e) < 0.015 and abs(eyaw) < 0.02 and abs(obs.height - GRASP_HEIGHT) < 0.015)
        if not self._wide_done:
            if arm_err < 0.08 and abs(obs.height - GRASP_HEIGHT) < 0.03:
                self._wide_done = True
        elif (settled and arm_err < 0.05) or self.steps >= self.max_steps:
            return None
        return a


class Squeeze(BucketStep):
    """Close both arms onto the bucket (targets inside the wall); finishes when the arms stop moving."""

    def __init__(self, min_steps: int = 8, max_steps: int = 20):
        super().__init__("Squeeze")
        self.min_steps, self.max_steps = min_steps, max_steps

    def act(self, ctx):
        mem, obs = ctx.memory, ctx.obs
        a = self.new_action(ctx, mem["q"]["grip"])
        a[LAYOUT.height] = lift_command(obs.height, GRASP_HEIGHT)
        qvel = np.concatenate([obs.agent[obs.layout.arm_qvel(s)] for s in SIDES])
        if self.steps >= self.max_steps or (self.steps >= self.min_steps and np.max(np.abs(qvel)) < 0.05):
            tips = tips_base_frame(obs)
            gap = tips["left"][1] - tips["right"][1]
            mem["grip_gap"] = float(gap)
            c_base = obs.to_base_frame(np.append(mem["bucket"].center, 0.0)[None])[0]
            mem["held_offset"] = np.array([c_base[0], 0.5 * (tips["left"][1] + tips["right"][1])])
            mem["grip_height"] = obs.height
            return None
        return a


class LiftHold(BucketStep):
    """Lift while holding; fails if the hands closed on nothing (gap at the empty squeeze targets)."""

    def __init__(self, until: float = 0.1, max_steps: int = 30):
        super().__init__("Lift")
        self.until, self.max_steps = until, max_steps

    def act(self, ctx):
        mem, obs = ctx.memory, ctx.obs
        empty_gap = 2 * max(mem["bucket"].half_width - SQUEEZE_DEPTH, 0.04)
        if mem["grip_gap"] < empty_gap + 0.015:
            self.failure = f"hands closed on nothing (gap {mem['grip_gap']:.3f} m)"
            return None
        if obs.height >= mem["grip_height"] + self.until or self.steps >= self.max_steps:
            return None
        a = self.new_action(ctx, mem["q"]["grip"])
        a[LAYOUT.height] = lift_command(obs.height, mem["grip_height"] + LIFT_BY)
        return a


def held_bucket_xy(obs, mem) -> np.ndarray:
    return obs.base_xy + rot2(obs.yaw) @ mem["held_offset"]


class Carry(BucketStep):
    """Bring the held bucket over the platform centre, turning the base to face the platform."""

    def __init__(self, tol: float = 0.015, max_steps: int = 110):
        super().__init__("Carry")
        self.tol, self.max_steps = tol, max_steps

    def act(self, ctx):
        mem, obs = ctx.memory, ctx.obs
        target = mem["platform_xy"]
        e = target - held_bucket_xy(obs, mem)
        to_p = target - obs.base_xy
        yaw_t = math.atan2(to_p[1], to_p[0])
        eyaw = wrap(yaw_t - obs.yaw)
        v = 2.0 * e
        n = np.linalg.norm(v)
        if n > MAX_BASE:
            v *= MAX_BASE / n
        # until the bucket is high enough, do not move toward the platform
        high = obs.height >= mem["grip_height"] + LIFT_BY - 0.04
        if not high and np.linalg.norm(e) < 0.45:
            v *= 0.0
        wr = float(np.clip(2.5 * eyaw, -0.8, 0.8))
        a = self.new_action(ctx, mem["q"]["grip"])
        a[:3] = base_command(obs, v, wr)
        a[LAYOUT.height] = lift_command(obs.height, mem["grip_height"] + LIFT_BY)
        speed = np.linalg.norm(obs.agent[obs.layout.base_velocity])
        if (np.linalg.norm(e) < self.tol and abs(eyaw) < 0.05 and speed < 0.05 and high) or self.steps >= self.max_steps:
            if self.steps >= self.max_steps:
                mem["carry_timeout"] = float(np.linalg.norm(e))
            return None
        return a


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
        target_h = mem["grip_height"] + mem["platform_top"] - 0.015
        e = mem["platform_xy"] - held_bucket_xy(obs, mem)
        v = 2.0 * e
        a = self.new_action(ctx, mem["q"]["grip"])
        a[:3] = base_command(obs, np.clip(v, -0.1, 0.1), 0.0)
        a[LAYOUT.height] = lift_command(obs.height, target_h, vmax=0.25)
        hv = obs.agent[obs.layout.height_velocity]
        self._stall = self._stall + 1 if (abs(hv) < 0.01 and self.steps > 3) else 0
        if abs(obs.height - target_h) < 0.004 or self._stall >= 3 or self.steps >= self.max_steps:
            return None
        return a


class Release(BucketStep):
    """Open the arms to the pre-grasp pose, then back the base off a little."""

    def __init__(self, open_steps: int = 10, back_steps: int = 6):
        super().__init__("Release")
        self.open_steps, self.back_steps = open_steps, back_steps

    def act(self, ctx):
        mem, obs = ctx.memory, ctx.obs
        if self.steps >= self.open_steps + self.back_steps:
            return None
        a = self.new_action(ctx, mem["q"]["pre"])
        a[LAYOUT.height] = lift_command(obs.height, obs.height)
        if self.steps >= self.open_steps:
            a[LAYOUT.base_forward] = -0.3
        return a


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
        if mem.get("failed"):
            return mem["failed"]
        if "bucket" not in mem:
            return "no bucket estimate"
        why = []
        xyz, rgb = obs.scene_colors(0.005)
        xyz, rgb = xyz[::2], rgb[::2]
        cy = cyan_mask(rgb)
        if cy.sum() >= 5:
            ball = xyz[cy].mean(axis=0)
            if ball[2] < PLATFORM_TOP_Z + 0.03:
                why.append(f"ball out of the bucket (ball centre z {ball[2]:.2f} m)")
            elif np.linalg.norm(ball[:2] - mem["platform_xy"]) > 0.3:
                why.append("bucket not over the platform")
        near = (np.linalg.norm(xyz[:, :2] - mem["platform_xy"], axis=1) < 0.45) & (xyz[:, 2] > PLATFORM_TOP_Z + 0.01) & ~cy
        expected = mem["bucket"].rim_z + PLATFORM_TOP_Z
        if near.sum() >= 20:
            top = float(np.percentile(xyz[near, 2], 99))
            if abs(top - expected) > 0.05:
                why.append(f"bucket tilted or lying (top at {top:.2f} m, upright {expected:.2f} m)")
        else:
            why.append("no bucket points over the platform")
        if "carry_timeout" in mem:
            why.append(f"carry timed out {mem['carry_timeout']:.2f} m from the target")
        return "not a success after the release: " + ("; ".join(why) if why else "unknown (bucket not static?)")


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
    return Plan(subtasks, LAYOUT)
