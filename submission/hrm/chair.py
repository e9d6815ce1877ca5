"""HRM plan for PushChair-v0: push a swivel chair onto the red target and leave it at rest.

Strategy (all estimates from the observation):
- target: least-squares fit of the red sphere (known radius, centred on the floor) to the red points; kept and
  refined while better views come (more red points), the 2021 convention (the origin) only as a fallback;
- chair: non-robot, non-floor, non-target points; the cushion top is the densest horizontal layer in 0.28-0.75 m;
  the seat is centred on the column, so the layer's centre is the root's xy (re-estimated every step);
- the robot keeps its hands high (above the chair) while it goes round the chair at a safe radius to the side
  opposite the target, then lowers its lift so both hands (held side by side in front by a Cartesian servo) are
  at cushion height, and pushes: heading = direction chair -> target, lateral velocity keeps the chair centred,
  turning is done about the chair centre. The swivel seat turns its flat face onto the hand pair, so the push
  goes through the column whatever the contact point.
- slows down near the target, stops short to allow for coasting, backs off, waits for the chair to come to rest,
  and retries (re-approach and push) if it stopped too far.
"""
from __future__ import annotations

import math
from typing import Optional

import numpy as np

from ..layout import BASE_LINEAR_SPEED, BASE_YAW_RATE, DUAL_ARM_ACTION, HEIGHT_SPEED, MAX_EPISODE_STEPS
from . import chair_perception as cp
from .core import Call, Context, Plan, SubTask, cartesian_arm_action

LAYOUT = DUAL_ARM_ACTION
FINGERS = -1.0  # closed fingers make a compact pushing pad
HAND_X = 0.55  # fingertip centre ahead of the base centre (m)
HAND_Y = 0.17  # half spacing of the two hands
HAND_Z_REL = 0.30  # fingertip height above the lift height (the shoulder is at +0.42)
LIFT_HIGH = 0.9  # hands at ~1.2 m: above every chair
PUSH_BELOW_SEAT = 0.045  # push this far below the cushion top
MAX_LIFT = 1.6
ORBIT_ANGLE = 0.35  # rad: beyond this the robot goes round the chair before approaching
STANDOFF_MARGIN = 0.10
MAX_PUSH_SPEED = 0.5  # m/s; the chair stops within ~3 cm when the robot stops (measured)
STOP_DIST = 0.035  # stop pushing when the chair centre is this close to the target
SUCCESS_MARGIN = 0.09  # after settling, retry if farther than this
LAST_PUSH_STEP = MAX_EPISODE_STEPS - 22  # stop pushing so the chair is static before step 200
MAX_RETRIES = 2
PERCEIVE_EVERY = 3  # far from the target, process the cloud every 3rd step (decision time)
FRESH_NEAR = 0.3  # closer than this to the target, every step


def wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


def unit(v: np.ndarray) -> np.ndarray:
    n = float(np.linalg.norm(v))
    return v / n if n > 1e-9 else np.array([1.0, 0.0])


# ---------------------------------------------------------------- perception (per step, cached on the context)

def _scene(ctx: Context):
    """The step's non-robot, above-floor points (computed once per step)."""
    mem = ctx.memory
    if mem.get("scene_step") != ctx.step:
        mem["scene"] = cp.scene_subset(ctx.obs.xyz, ctx.obs.mask("robot"), ctx.obs.rgb)
        mem["scene_step"] = ctx.step
    return mem["scene"]


def update_target(ctx: Context) -> None:
    """Fit the red sphere; keep the fit from the view with the most red points (the target is static)."""
    mem = ctx.memory
    if mem.get("target_n", 0) < 150:  # a good view: stop refining
        xyz, rgb = _scene(ctx)
        low = np.flatnonzero(xyz[:, 2] < cp.TARGET_RADIUS + 0.03)
        red = low[cp.red_mask(rgb[low])]
        n = len(red)
        if n >= 10 and n > mem.get("target_n", 0):
            c = cp.fit_target(xyz[red])
            if c is not None:
                mem["target"], mem["target_n"] = c, n
                mem.pop("target_fallback", None)
    if "target" not in mem:
        mem["target"], mem["target_n"] = np.zeros(2), 0  # 2021 convention as a fallback
        mem["target_fallback"] = True


def perceive(ctx: Context, may_skip: bool = False, moves_with_base: bool = False) -> Optional[cp.ChairEstimate]:
    """This step's chair estimate (None if the chair is not seen); the last good one is in memory['chair'].

    To keep the decision time low, far from the target (`may_skip`) the cloud is processed only every
    PERCEIVE_EVERY steps; in between the last estimate is carried along (shifted with the base while pushing).
    """
    mem = ctx.memory
    if mem.get("chair_step") == ctx.step:
        return mem.get("chair_now")
    obs = ctx.obs
    last = mem.get("chair")
    if (may_skip and last is not None and mem.get("chair_now") is not None
            and ctx.step - mem.get("chair_fresh_step", -99) < PERCEIVE_EVERY
            and np.linalg.norm(mem["target"] - last.center) > FRESH_NEAR):
        shift = obs.base_xy - mem["chair_base_xy"] if moves_with_base else np.zeros(2)
        est = cp.ChairEstimate(center=mem["chair_fresh_center"] + shift, seat_z=last.seat_z,
                               seat_points=last.seat_points, points=last.points, source=last.source)
        mem["chair_step"], mem["chair_now"], mem["chair"] = ctx.step, est, est
        return est
    update_target(ctx)
    xyz, rgb = _scene(ctx)
    pts = cp.chair_points(xyz, rgb, mem["target"])
    est = cp.estimate_chair(pts, obs.base_xy)
    mem["chair_step"], mem["chair_now"] = ctx.step, est
    if est is not None:
        mem["chair"] = est
        mem["lost"] = 0
        mem["chair_fresh_step"], mem["chair_fresh_center"], mem["chair_base_xy"] = ctx.step, est.center.copy(), obs.base_xy.copy()
        hist = mem.setdefault("chair_hist", [])
        hist.append((ctx.step, est.center.copy()))
        del hist[:-12]
    else:
        mem["lost"] = mem.get("lost", 0) + 1
    return est


# ---------------------------------------------------------------- action helpers

def base_action(ctx: Context, v_world: np.ndarray, yaw_rate: float, a: np.ndarray) -> None:
    """World-frame linear velocity (m/s) and yaw rate (rad/s) into the ego-centric normalized base dims."""
    c, s = math.cos(ctx.obs.yaw), math.sin(ctx.obs.yaw)
    fwd = c * v_world[0] + s * v_world[1]
    left = -s * v_world[0] + c * v_world[1]
    a[LAYOUT.base_forward] = np.clip(fwd / BASE_LINEAR_SPEED, -1, 1)
    a[LAYOUT.base_left] = np.clip(left / BASE_LINEAR_SPEED, -1, 1)
    a[LAYOUT.base_yaw] = np.clip(yaw_rate / BASE_YAW_RATE, -1, 1)


def ego_action(fwd: float, left: float, yaw_rate: float, a: np.ndarray) -> None:
    a[LAYOUT.base_forward] = np.clip(fwd / BASE_LINEAR_SPEED, -1, 1)
    a[LAYOUT.base_left] = np.clip(left / BASE_LINEAR_SPEED, -1, 1)
    a[LAYOUT.base_yaw] = np.clip(yaw_rate / BASE_YAW_RATE, -1, 1)


def lift_action(ctx: Context, target: float, a: np.ndarray, gain: float = 5.0) -> float:
    err = float(np.clip(target, 0.0, MAX_LIFT)) - ctx.obs.height
    a[LAYOUT.height] = np.clip(gain * err / HEIGHT_SPEED, -1, 1)
    return err


def hand_targets(ctx: Context) -> dict:
    """World fingertip-centre targets of the two hands: side by side in front of the base, fixed in its frame.

    Only the position is servoed (an orientation target drives the Panda wrist to its limits in this pose).
    """
    obs = ctx.obs
    c, s = math.cos(obs.yaw), math.sin(obs.yaw)
    z = obs.height + HAND_Z_REL
    out = {}
    for side, sy in (("right", -1.0), ("left", 1.0)):
        x, y = HAND_X, sy * HAND_Y
        out[side] = np.array([obs.base_xy[0] + c * x - s * y, obs.base_xy[1] + s * x + c * y, z])
    return out


def arm_action(ctx: Context, a: np.ndarray) -> float:
    """Servo both hands to the pushing pose; returns the larger fingertip position error."""
    errs = []
    for side, pos in hand_targets(ctx).items():
        qdot, err = cartesian_arm_action(ctx.obs, LAYOUT, side, pos, None, max_speed=0.8, gain=6.0)
        a[LAYOUT.arm(side)] = qdot
        errs.append(err)
    a[LAYOUT.finger_dims] = FINGERS
    return max(errs)


def hold_action(ctx: Context) -> np.ndarray:
    a = ctx.zeros(FINGERS)
    arm_action(ctx, a)
    return a


def push_lift(seat_z: float) -> float:
    return float(np.clip(seat_z - PUSH_BELOW_SEAT - HAND_Z_REL, 0.0, MAX_LIFT))


# ---------------------------------------------------------------- sub-tasks

class Approach(SubTask):
    """Go round the chair (hands high) to the side opposite the target, face it, lower the hands to the seat."""

    def __init__(self, max_steps: int = 110):
        super().__init__("Approach")
        self.max_steps = max_steps

    def act(self, ctx):
        perceive(ctx, may_skip=True)
        chair = ctx.memory.get("chair")
        if chair is None:
            if self.steps > 20:
                self.failure = "chair not seen"
                return None
            a = hold_action(ctx)
            lift_action(ctx, LIFT_HIGH, a)
            ego_action(-0.1, 0.0, 0.0, a)  # back off a little to see it
            return a
        obs = ctx.obs
        P, C, T = obs.base_xy, chair.center, ctx.memory["target"]
        u = unit(T - C)
        pts_xy = chair.points[:, :2]
        r_back = max(cp.extent_along(pts_xy, C, -u), 0.25)
        r_max = max(float(np.percentile(np.linalg.norm(pts_xy - C, axis=1), 99)), 0.3)
        standoff = r_back + HAND_X + STANDOFF_MARGIN
        W = C - u * standoff
        rel = P - C
        rho = float(np.linalg.norm(rel))
        phi = math.atan2(rel[1], rel[0])
        phi_w = math.atan2(-u[1], -u[0])
        dphi = wrap(phi_w - phi)
        a = ctx.zeros(FINGERS)
        arm_err = arm_action(ctx, a)
        heading = math.atan2(C[1] - P[1], C[0] - P[0])
        e_yaw = wrap(heading - obs.yaw)
        if abs(dphi) > ORBIT_ANGLE:
            # orbit at a safe radius; with the hands high only the body has to clear the chair
            high = obs.height > LIFT_HIGH - 0.15
            rho_t = r_max + (0.45 if high else HAND_X + 0.2)
            radial = unit(rel)
            tangent = np.array([-radial[1], radial[0]]) * math.copysign(1.0, dphi)
            v_t = min(0.45, 1.0 * abs(dphi) * rho)
            v_r = float(np.clip(2.0 * (rho_t - rho), -0.3, 0.3))
            v = tangent * (v_t if high else 0.5 * v_t) + radial * v_r
            if not high:
                v = radial * max(v_r, 0.0) + tangent * (v_t if rho > rho_t - 0.05 else 0.0)
            base_action(ctx, v, float(np.clip(3.0 * e_yaw, -1.5, 1.5)), a)
            lift_action(ctx, LIFT_HIGH, a)
        else:
            d = W - P
            v = 2.5 * d
            n = float(np.linalg.norm(v))
            if n > 0.4:
                v *= 0.4 / n
            base_action(ctx, v, float(np.clip(3.0 * e_yaw, -1.5, 1.5)), a)
            h_target = push_lift(chair.seat_z) if self._hands_behind(ctx, u, C, r_back) else LIFT_HIGH
            lift_err = lift_action(ctx, h_target, a)
            ready = (np.linalg.norm(d) < 0.06 and abs(e_yaw) < 0.08 and abs(lift_err) < 0.03 and arm_err < 0.04)
            if ready:
                return None
        if self.steps >= self.max_steps:
            return None  # push from where it is
        return a

    @staticmethod
    def _hands_behind(ctx, u, C, r_back) -> bool:
        """Both fingertip centres are behind the chair's farthest point toward the robot (safe to lower)."""
        for side in ("right", "left"):
            tip = ctx.obs.tip_center(side)
            if (tip[:2] - C) @ (-u) < r_back + 0.02:
                return False
        return True


class Push(SubTask):
    """Push the chair along the line to the target, slowing down near it."""

    def __init__(self, max_steps: int = 150):
        super().__init__("Push")
        self.max_steps = max_steps

    def act(self, ctx):
        est = perceive(ctx, may_skip=self.steps > 10, moves_with_base=True)
        if ctx.step >= LAST_PUSH_STEP or self.steps >= self.max_steps:
            return None
        if est is None:
            if ctx.memory.get("lost", 0) > 8:
                self.failure = "chair lost while pushing"
                return None
            a = hold_action(ctx)
            return a
        obs = ctx.obs
        C, T = est.center, ctx.memory["target"]
        d = float(np.linalg.norm(T - C))
        if d < STOP_DIST:
            return None
        u = unit(T - C)
        e_yaw = wrap(math.atan2(u[1], u[0]) - obs.yaw)
        rel = obs.to_base_frame(np.array([C[0], C[1], 0.0]))
        cx, cy = float(rel[0]), float(rel[1])
        a = ctx.zeros(FINGERS)
        arm_action(ctx, a)
        lift_action(ctx, push_lift(est.seat_z), a)
        w = float(np.clip(2.0 * e_yaw, -0.8, 0.8))
        left = 1.5 * cy - w * cx
        speed = float(np.clip(3.0 * (d - 0.02), 0.05, MAX_PUSH_SPEED))
        align = max(0.0, 1.0 - abs(e_yaw) / 0.6) * max(0.0, 1.0 - abs(cy) / 0.3)
        fwd = speed * align
        # keep the hand pair at the seat: do not run far ahead of the chair's near side
        ego_action(fwd, float(np.clip(left, -0.25, 0.25)), w, a)
        return a


class Release(SubTask):
    """Stop, then back off a few centimetres so the hands leave the chair."""

    def __init__(self, n: int = 8):
        super().__init__("Release")
        self.n = n

    def act(self, ctx):
        perceive(ctx)
        if self.steps >= self.n:
            return None
        a = hold_action(ctx)
        ego_action(0.0 if self.steps < 2 else -0.12, 0.0, 0.0, a)
        return a


class Settle(SubTask):
    """Wait for the chair to stop; if it rests too far from the target and time remains, restart the approach."""

    def __init__(self, retry_tasks: list, max_wait: int = 25):
        super().__init__("Settle")
        self.retry_tasks = retry_tasks
        self.max_wait = max_wait

    def act(self, ctx):
        perceive(ctx)
        chair = ctx.memory.get("chair")
        if chair is None:
            return None
        hist = ctx.memory.get("chair_hist", [])
        moving = len(hist) >= 4 and np.linalg.norm(hist[-1][1] - hist[-4][1]) > 0.012
        if moving and self.steps < self.max_wait:
            return hold_action(ctx)
        d = float(np.linalg.norm(ctx.memory["target"] - chair.center))
        retries = ctx.memory.get("retries", 0)
        if d > SUCCESS_MARGIN and retries < MAX_RETRIES and ctx.step < LAST_PUSH_STEP - 40:
            ctx.memory["retries"] = retries + 1
            for t in self.retry_tasks:
                t.reset()
            self.reset()
            return hold_action(ctx)
        return None


class Hold(SubTask):
    """Stay still with the arms held until the episode ends."""

    def act(self, ctx):
        return hold_action(ctx)


def make_plan() -> Plan:
    approach, push, release = Approach(), Push(), Release()
    settle = Settle([approach, push, release])
    return Plan([Call(update_target, "FindTarget"), approach, push, release, settle, Hold("Hold")], LAYOUT,
                idle_fingers=FINGERS)
