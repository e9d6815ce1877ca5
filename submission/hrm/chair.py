"""HRM plan for PushChair: push a swivel chair onto the red target and leave it at rest.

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
from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from spec2021 import DUAL_ARM_ACTION, ENV_STEP_HZ, MAX_EPISODE_STEPS

from . import chair_perception as cp
from .core import Call, Context, Plan, SubTask
from .motion import cartesian_arm_action, ego_base_action, lift_servo, unit_2d, world_base_action, wrap_angle
from .registry import plan_for_task

LAYOUT = DUAL_ARM_ACTION


@dataclass(frozen=True)
class ChairTuning:
    """The plan's numbers (m, rad, s, steps of 0.05 s)."""
    fingers: float = -1.0  # closed fingers make a compact pushing pad
    hand_x: float = 0.55  # fingertip centre ahead of the base centre (m)
    hand_y: float = 0.17  # half spacing of the two hands
    hand_z_rel: float = 0.30  # fingertip height above the lift height (the shoulder is at +0.42)
    lift_high: float = 0.9  # hands at ~1.2 m: above every chair
    push_below_seat: float = 0.045  # push this far below the cushion top
    max_lift: float = 1.6
    orbit_angle: float = 0.35  # rad: beyond this the robot goes round the chair before approaching
    standoff_margin: float = 0.10
    max_push_speed: float = 0.5  # m/s; the chair stops within ~3 cm when the robot stops (measured)
    # A seat pushed high above its star base tips the chair over when pushed fast (seats at 0.53 m did at
    # ~0.34 m/s, not at ~0.2 m/s): the speed limit falls with the push height.
    tall_push_speed: float = 0.3
    push_height_fast: float = 0.43  # m: up to this push height, max_push_speed
    push_height_slow: float = 0.47  # from this push height on, tall_push_speed
    tipped_drop: float = 0.25  # m: the chair's top fell this far below its height at the start
    # ... but never slower than the steps left allow: a chair short of the target fails for certain
    push_efficiency: float = 0.65  # the chair's speed over the commanded speed while pushing (measured ~0.6-0.7)
    slow_down_steps: int = 12  # steps the final approach to the target takes
    stop_dist: float = 0.035  # stop pushing when the chair centre is this close to the target
    success_margin: float = 0.09  # after settling, retry if farther than this
    max_retries: int = 2
    perceive_every: int = 3  # far from the target, process the cloud every 3rd step (decision time)
    fresh_near: float = 0.3  # closer than this to the target, every step
    # the target
    good_target_points: int = 150  # a view with this many red points is good enough: stop refining the fit
    min_target_points: int = 10
    target_band: float = 0.03  # red points are searched below the target's top + this
    chair_history: int = 12  # chair estimates kept (to tell whether it still moves)
    # Approach
    unseen_steps: int = 20  # no chair in view for this long: give up
    unseen_back_off: float = -0.1  # m/s, backwards to see more
    min_back_extent: float = 0.25  # the chair reaches at least this far toward the robot
    min_chair_radius: float = 0.3
    chair_radius_percentile: float = 99.0
    high_margin: float = 0.15  # the hands count as high within this of lift_high
    orbit_clearance_high: float = 0.45  # orbit radius beyond the chair with the hands high
    orbit_clearance_low: float = 0.2  # ... with the hands low: beyond the hands' reach
    orbit_speed: float = 0.45  # m/s, tangential
    orbit_gain: float = 1.0  # tangential speed per rad of the angle still to go, per m of radius
    radial_gain: float = 2.0
    radial_speed: float = 0.3
    low_orbit_factor: float = 0.5  # hands low: orbit slower
    orbit_radius_tolerance: float = 0.05
    yaw_gain: float = 3.0
    yaw_rate_max: float = 1.5  # rad/s
    approach_gain: float = 2.5
    approach_speed: float = 0.4  # m/s
    ready_tolerance: tuple[float, float, float, float] = (0.06, 0.08, 0.03, 0.04)  # waypoint, yaw, lift, arm
    hands_behind_margin: float = 0.02
    # Push
    push_skip_after: int = 10  # pushing longer than this, the cloud may be skipped far from the target
    lost_steps: int = 8
    push_yaw_gain: float = 2.0
    push_yaw_rate_max: float = 0.8
    lateral_gain: float = 1.5  # keeps the chair centred between the hands
    speed_gain: float = 3.0  # m/s per m of distance to the target
    speed_offset: float = 0.02
    min_push_speed: float = 0.05
    align_yaw: float = 0.6  # push at full speed only when heading and lateral offset are within these
    align_lateral: float = 0.3
    lateral_speed_max: float = 0.25
    # Release, Settle
    release_still_steps: int = 2
    release_back_speed: float = -0.12
    moving_lag: int = 3  # the chair still moves: farther than moving_distance from its estimate this many steps ago
    moving_distance: float = 0.012
    retry_time_needed: int = 40  # steps before the last push step that a retry needs
    last_push_margin: int = 22  # stop pushing this many steps before the end, so the chair is static at step 200


TUNING = ChairTuning()
LAST_PUSH_STEP = MAX_EPISODE_STEPS - TUNING.last_push_margin


@dataclass
class ChairMemory:
    """What the PushChair plan's steps share in one episode (world frame, m)."""
    scene: Optional[tuple] = None  # this step's non-robot, above-floor points and colours (cp.scene_subset)
    scene_step: Optional[int] = None  # the step `scene` was computed at
    target: Optional[np.ndarray] = None  # (2,) the red target's centre
    target_n: int = 0  # how many red points the kept target fit had
    target_fallback: bool = False  # no fit yet: the target is the 2021 default (the origin)
    chair: Optional[cp.ChairEstimate] = None  # the last good chair estimate
    chair_now: Optional[cp.ChairEstimate] = None  # this step's (None: not seen)
    chair_step: Optional[int] = None  # the step chair_now is of
    chair_fresh_step: int = -99  # the last step the cloud was processed for the chair
    chair_fresh_center: Optional[np.ndarray] = None  # its centre then
    chair_base_xy: Optional[np.ndarray] = None  # the base position then (a skipped step shifts by the base's motion)
    chair_top0: Optional[float] = None  # m: the chair's height as first seen
    chair_hist: list = field(default_factory=list)  # (step, centre) of recent estimates
    lost: int = 0  # consecutive steps without a chair estimate
    tipped: bool = False
    retries: int = 0


# ---------------------------------------------------------------- perception (per step, cached on the context)

def _scene(ctx: Context):
    """The step's non-robot, above-floor points (computed once per step)."""
    mem = ctx.memory
    if mem.scene_step != ctx.step:
        mem.scene = cp.scene_subset(ctx.obs.xyz, ctx.obs.mask("robot"), ctx.obs.rgb)
        mem.scene_step = ctx.step
    return mem.scene


def update_target(ctx: Context) -> None:
    """Fit the red sphere; keep the fit from the view with the most red points (the target is static)."""
    mem = ctx.memory
    if mem.target_n < TUNING.good_target_points:
        xyz, rgb = _scene(ctx)
        low = np.flatnonzero(xyz[:, 2] < cp.TARGET_RADIUS + TUNING.target_band)
        red = low[cp.red_mask(rgb[low])]
        red_count = len(red)
        if red_count >= TUNING.min_target_points and red_count > mem.target_n:
            center = cp.fit_target(xyz[red])
            if center is not None:
                mem.target, mem.target_n = center, red_count
                mem.target_fallback = False
    if mem.target is None:
        mem.target, mem.target_n = np.zeros(2), 0  # 2021 convention as a fallback
        mem.target_fallback = True


def perceive(ctx: Context, may_skip: bool = False, moves_with_base: bool = False) -> Optional[cp.ChairEstimate]:
    """This step's chair estimate (None if the chair is not seen); the last good one is in memory.chair.

    To keep the decision time low, far from the target (`may_skip`) the cloud is processed only every
    PERCEIVE_EVERY steps; in between the last estimate is carried along (shifted with the base while pushing).
    """
    mem = ctx.memory
    if mem.chair_step == ctx.step:
        return mem.chair_now
    obs = ctx.obs
    last = mem.chair
    if (may_skip and last is not None and mem.chair_now is not None
            and ctx.step - mem.chair_fresh_step < TUNING.perceive_every
            and np.linalg.norm(mem.target - last.center) > TUNING.fresh_near):
        shift = obs.base_xy - mem.chair_base_xy if moves_with_base else np.zeros(2)
        est = cp.ChairEstimate(center=mem.chair_fresh_center + shift, seat_z=last.seat_z,
                               seat_points=last.seat_points, points=last.points, source=last.source)
        mem.chair_step, mem.chair_now, mem.chair = ctx.step, est, est
        return est
    update_target(ctx)
    xyz, rgb = _scene(ctx)
    pts = cp.chair_points(xyz, rgb, mem.target)
    est = cp.estimate_chair(pts, obs.base_xy)
    mem.chair_step, mem.chair_now = ctx.step, est
    if est is not None:
        mem.chair = est
        mem.lost = 0
        if mem.chair_top0 is None:  # the chair's height as first seen (a percentile: not recomputed every step)
            mem.chair_top0 = cp.top_height(est.points)
        mem.chair_fresh_step, mem.chair_fresh_center, mem.chair_base_xy = ctx.step, est.center.copy(), obs.base_xy.copy()
        hist = mem.chair_hist
        hist.append((ctx.step, est.center.copy()))
        del hist[:-TUNING.chair_history]
    else:
        mem.lost = mem.lost + 1
    return est


# ---------------------------------------------------------------- action helpers

def base_action(ctx: Context, v_world: np.ndarray, yaw_rate: float, action: np.ndarray) -> None:
    world_base_action(ctx.obs, LAYOUT, action, v_world, yaw_rate)


def ego_action(fwd: float, left: float, yaw_rate: float, action: np.ndarray) -> None:
    ego_base_action(LAYOUT, action, fwd, left, yaw_rate)


def lift_action(ctx: Context, target: float, action: np.ndarray, gain: float = 5.0) -> float:
    return lift_servo(ctx.obs, LAYOUT, action, target, gain=gain, lift_range=(0.0, TUNING.max_lift))


def hand_targets(ctx: Context) -> dict:
    """World fingertip-centre targets of the two hands: side by side in front of the base, fixed in its frame.

    Only the position is servoed (an orientation target drives the Panda wrist to its limits in this pose).
    """
    obs = ctx.obs
    cos_yaw, sin_yaw = math.cos(obs.yaw), math.sin(obs.yaw)
    height = obs.height + TUNING.hand_z_rel
    out = {}
    for side, sy in (("right", -1.0), ("left", 1.0)):
        ahead, aside = TUNING.hand_x, sy * TUNING.hand_y
        out[side] = np.array([obs.base_xy[0] + cos_yaw * ahead - sin_yaw * aside, obs.base_xy[1] + sin_yaw * ahead + cos_yaw * aside, height])
    return out


def arm_action(ctx: Context, action: np.ndarray) -> float:
    """Servo both hands to the pushing pose; returns the larger fingertip position error."""
    errs = []
    for side, pos in hand_targets(ctx).items():
        qdot, err = cartesian_arm_action(ctx.obs, LAYOUT, side, pos, None, max_speed=0.8, gain=6.0)
        action[LAYOUT.arm(side)] = qdot
        errs.append(err)
    action[LAYOUT.finger_dims] = TUNING.fingers
    return max(errs)


def hold_action(ctx: Context) -> np.ndarray:
    action = ctx.zeros(TUNING.fingers)
    arm_action(ctx, action)
    return action


def turn_rate(yaw_error: float) -> float:
    return float(np.clip(TUNING.yaw_gain * yaw_error, -TUNING.yaw_rate_max, TUNING.yaw_rate_max))


def push_height(seat_z: float) -> float:
    """Where the hands push: just below the cushion top."""
    return seat_z - TUNING.push_below_seat


def push_speed_limit(seat_z: float, distance: float, steps_left: int) -> float:
    """The fastest push a chair with this cushion height takes without tipping over, raised to what reaching the
    target `distance` away in `steps_left` steps needs."""
    height = push_height(seat_z)
    t = float(np.clip((height - TUNING.push_height_fast) / (TUNING.push_height_slow - TUNING.push_height_fast), 0.0, 1.0))
    safe = TUNING.max_push_speed + t * (TUNING.tall_push_speed - TUNING.max_push_speed)
    seconds = max(steps_left - TUNING.slow_down_steps, 1) / ENV_STEP_HZ
    needed = distance / seconds / TUNING.push_efficiency
    return float(min(max(safe, needed), TUNING.max_push_speed))


def push_lift(seat_z: float) -> float:
    return float(np.clip(push_height(seat_z) - TUNING.hand_z_rel, 0.0, TUNING.max_lift))


# ---------------------------------------------------------------- sub-tasks

class Approach(SubTask):
    """Go round the chair (hands high) to the side opposite the target, face it, lower the hands to the seat."""

    def __init__(self, max_steps: int = 110):
        super().__init__("Approach")
        self.max_steps = max_steps

    def act(self, ctx):
        perceive(ctx, may_skip=True)
        chair = ctx.memory.chair
        if chair is None:
            if self.steps > TUNING.unseen_steps:
                self.failure = "chair not seen"
                return None
            action = hold_action(ctx)
            lift_action(ctx, TUNING.lift_high, action)
            ego_action(TUNING.unseen_back_off, 0.0, 0.0, action)  # back off a little to see it
            return action
        obs = ctx.obs
        base_xy, chair_xy, target_xy = obs.base_xy, chair.center, ctx.memory.target
        toward_target = unit_2d(target_xy - chair_xy)
        pts_xy = chair.points[:, :2]
        r_back = max(cp.extent_along(pts_xy, chair_xy, -toward_target), TUNING.min_back_extent)
        radii = np.linalg.norm(pts_xy - chair_xy, axis=1)
        r_max = max(float(np.percentile(radii, TUNING.chair_radius_percentile)), TUNING.min_chair_radius)
        standoff = r_back + TUNING.hand_x + TUNING.standoff_margin
        waypoint = chair_xy - toward_target * standoff
        rel = base_xy - chair_xy
        rho = float(np.linalg.norm(rel))
        phi = math.atan2(rel[1], rel[0])
        phi_w = math.atan2(-toward_target[1], -toward_target[0])
        dphi = wrap_angle(phi_w - phi)
        action = ctx.zeros(TUNING.fingers)
        arm_err = arm_action(ctx, action)
        heading = math.atan2(chair_xy[1] - base_xy[1], chair_xy[0] - base_xy[0])
        e_yaw = wrap_angle(heading - obs.yaw)
        if abs(dphi) > TUNING.orbit_angle:
            # orbit at a safe radius; with the hands high only the body has to clear the chair
            high = obs.height > TUNING.lift_high - TUNING.high_margin
            rho_t = r_max + (TUNING.orbit_clearance_high if high else TUNING.hand_x + TUNING.orbit_clearance_low)
            radial = unit_2d(rel)
            tangent = np.array([-radial[1], radial[0]]) * math.copysign(1.0, dphi)
            v_t = min(TUNING.orbit_speed, TUNING.orbit_gain * abs(dphi) * rho)
            v_r = float(np.clip(TUNING.radial_gain * (rho_t - rho), -TUNING.radial_speed, TUNING.radial_speed))
            velocity = tangent * (v_t if high else TUNING.low_orbit_factor * v_t) + radial * v_r
            if not high:
                velocity = radial * max(v_r, 0.0) + tangent * (v_t if rho > rho_t - TUNING.orbit_radius_tolerance else 0.0)
            base_action(ctx, velocity, turn_rate(e_yaw), action)
            lift_action(ctx, TUNING.lift_high, action)
        else:
            to_waypoint = waypoint - base_xy
            velocity = TUNING.approach_gain * to_waypoint
            norm = float(np.linalg.norm(velocity))
            if norm > TUNING.approach_speed:
                velocity *= TUNING.approach_speed / norm
            base_action(ctx, velocity, turn_rate(e_yaw), action)
            h_target = push_lift(chair.seat_z) if self._hands_behind(ctx, toward_target, chair_xy, r_back) else TUNING.lift_high
            lift_err = lift_action(ctx, h_target, action)
            errors = (float(np.linalg.norm(to_waypoint)), abs(e_yaw), abs(lift_err), arm_err)
            if all(error < tolerance for error, tolerance in zip(errors, TUNING.ready_tolerance)):
                return None
        if self.steps >= self.max_steps:
            return None  # push from where it is
        return action

    @staticmethod
    def _hands_behind(ctx, toward_target, chair_xy, r_back) -> bool:
        """Both fingertip centres are behind the chair's farthest point toward the robot (safe to lower)."""
        for side in ("right", "left"):
            tip = ctx.obs.tip_center(side)
            if (tip[:2] - chair_xy) @ (-toward_target) < r_back + TUNING.hands_behind_margin:
                return False
        return True


class Push(SubTask):
    """Push the chair along the line to the target, slowing down near it."""

    def __init__(self, max_steps: int = 150):
        super().__init__("Push")
        self.max_steps = max_steps
        self._start_lift = None

    def reset(self):
        super().reset()
        self._start_lift = None

    def act(self, ctx):
        est = perceive(ctx, may_skip=self.steps > TUNING.push_skip_after, moves_with_base=True)
        if ctx.step >= LAST_PUSH_STEP or self.steps >= self.max_steps:
            return None
        if est is None:
            if ctx.memory.lost > TUNING.lost_steps:
                self.failure = "chair lost while pushing"
                return None
            action = hold_action(ctx)
            return action
        obs = ctx.obs
        top = cp.top_height(est.points)
        if top < ctx.memory.chair_top0 - TUNING.tipped_drop:
            ctx.memory.tipped = True
            self.failure = f"the chair tipped over while pushed (top at {top:.2f} m, {ctx.memory.chair_top0:.2f} m at the start)"
            return None
        chair_xy, target_xy = est.center, ctx.memory.target
        distance = float(np.linalg.norm(target_xy - chair_xy))
        if distance < TUNING.stop_dist:
            return None
        toward_target = unit_2d(target_xy - chair_xy)
        e_yaw = wrap_angle(math.atan2(toward_target[1], toward_target[0]) - obs.yaw)
        rel = obs.to_base_frame(np.array([chair_xy[0], chair_xy[1], 0.0]))
        cx, cy = float(rel[0]), float(rel[1])
        action = ctx.zeros(TUNING.fingers)
        arm_action(ctx, action)
        # the hands never rise above the height the push began at: a chair that starts to tip lifts its seat
        # estimate, and hands that followed it up would tip it further
        if self._start_lift is None:
            self._start_lift = push_lift(est.seat_z)
        lift_action(ctx, min(push_lift(est.seat_z), self._start_lift), action)
        yaw_rate = float(np.clip(TUNING.push_yaw_gain * e_yaw, -TUNING.push_yaw_rate_max, TUNING.push_yaw_rate_max))
        left = TUNING.lateral_gain * cy - yaw_rate * cx
        limit = push_speed_limit(est.seat_z, distance, LAST_PUSH_STEP - ctx.step)
        speed = float(np.clip(TUNING.speed_gain * (distance - TUNING.speed_offset), TUNING.min_push_speed, limit))
        align = max(0.0, 1.0 - abs(e_yaw) / TUNING.align_yaw) * max(0.0, 1.0 - abs(cy) / TUNING.align_lateral)
        fwd = speed * align
        # keep the hand pair at the seat: do not run far ahead of the chair's near side
        ego_action(fwd, float(np.clip(left, -TUNING.lateral_speed_max, TUNING.lateral_speed_max)), yaw_rate, action)
        return action


class Release(SubTask):
    """Stop, then back off a few centimetres so the hands leave the chair."""

    def __init__(self, steps: int = 8):
        super().__init__("Release")
        self.total_steps = steps

    def act(self, ctx):
        perceive(ctx)
        if self.steps >= self.total_steps:
            return None
        action = hold_action(ctx)
        ego_action(0.0 if self.steps < TUNING.release_still_steps else TUNING.release_back_speed, 0.0, 0.0, action)
        return action


class Settle(SubTask):
    """Wait for the chair to stop; if it rests too far from the target and time remains, restart the approach."""

    def __init__(self, restart_at: Optional[type] = None, max_wait: int = 25):
        super().__init__("Settle")
        self.restart_at = restart_at or Approach  # the sub-task class the plan goes back to
        self.max_wait = max_wait

    def act(self, ctx):
        perceive(ctx)
        chair = ctx.memory.chair
        if chair is None:
            return None
        hist = ctx.memory.chair_hist
        lag = TUNING.moving_lag
        moving = len(hist) > lag and np.linalg.norm(hist[-1][1] - hist[-1 - lag][1]) > TUNING.moving_distance
        if moving and self.steps < self.max_wait:
            return hold_action(ctx)
        distance = float(np.linalg.norm(ctx.memory.target - chair.center))
        retries = ctx.memory.retries
        time_left = ctx.step < LAST_PUSH_STEP - TUNING.retry_time_needed
        if distance > TUNING.success_margin and retries < TUNING.max_retries and time_left and not ctx.memory.tipped:
            ctx.memory.retries = retries + 1
            ctx.goto(self.restart_at, f"chair rests {distance:.2f} m from the target")
            return hold_action(ctx)
        return None


class Hold(SubTask):
    """Stay still with the arms held until the episode ends."""

    def act(self, ctx):
        return hold_action(ctx)


@plan_for_task("PushChair")
def make_plan() -> Plan:
    return Plan([Call(update_target, "FindTarget"), Approach(), Push(), Release(), Settle(restart_at=Approach), Hold("Hold")],
                LAYOUT, idle_fingers=TUNING.fingers, memory=ChairMemory)
