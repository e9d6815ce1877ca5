"""HRM plans for OpenCabinetDrawer-v0 and OpenCabinetDoor-v0 (single right arm).

Both plans share one grasp state machine (`CabinetGrasp`): estimate the front plane and the handle at step 0,
drive the base so the handle sits at a comfortable reach of the right arm, Cartesian-servo the fingertips to a
pre-grasp point in front of the handle (approach axis into the cabinet, fingers opening across the handle's
thin direction), move in, close and verify. The drawer plan then backs the base away along the front normal
while the arm holds its pose relative to the base; the door plan drives hand and base together along the arc
about the estimated hinge, rotating with the leaf. Slips are detected from the link points and the finger
opening, and the grasp is retried from the handle's new position.
"""
from __future__ import annotations

import math
from typing import Optional

import numpy as np

from ..layout import SINGLE_ARM_ACTION, ActionLayout
from ..observation import Observation
from . import cabinet_perception as cp
from .core import Context, Plan, SubTask, cartesian_arm_action

SIDE = "right"
# Comfortable fingertip-centre position in the base frame (z relative to the lift height), approach along +x.
REACH = np.array([0.62, -0.78, 0.42])
SHOULDER_Z = 0.42
LIFT_RANGE = (0.0, 1.5)
PRE_GRASP = 0.10  # pre-grasp distance out along the front normal
# The finger pads span [tip, tip + PAD_LENGTH] along the approach axis (the agent's "tip" is their palm end).
PAD_LENGTH = 0.0195
RETRY_DEPTHS = (0.0, -0.006, 0.008, 0.0)  # extra insertion per grasp attempt
FINGER_CLOSED = 0.002  # a finger qpos below this means it closed on nothing


def wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


def rot_z(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def base_command(obs: Observation, layout: ActionLayout, a: np.ndarray, target_xy, target_yaw: float,
                 gain: float = 3.0, yaw_gain: float = 3.0, max_cmd: float = 1.0, ff_xy=None) -> tuple[float, float]:
    """Add a P command (ego frame) steering the base to (target_xy, target_yaw); returns (xy error, yaw error)."""
    e = np.asarray(target_xy, dtype=np.float64) - obs.base_xy
    c, s = math.cos(obs.yaw), math.sin(obs.yaw)
    v = gain * e
    if ff_xy is not None:
        v = v + np.asarray(ff_xy)
    ex, ey = c * v[0] + s * v[1], -s * v[0] + c * v[1]
    a[layout.base_forward] = np.clip(ex / 0.5, -max_cmd, max_cmd)
    a[layout.base_left] = np.clip(ey / 0.5, -max_cmd, max_cmd)
    eyaw = wrap(target_yaw - obs.yaw)
    a[layout.base_yaw] = np.clip(yaw_gain * eyaw / 3.14, -1.0, 1.0)
    return float(np.linalg.norm(e)), float(eyaw)


def lift_command(obs: Observation, layout: ActionLayout, a: np.ndarray, target: float, gain: float = 4.0) -> float:
    e = target - obs.height
    a[layout.height] = np.clip(gain * e / 0.5, -1.0, 1.0)
    return float(e)


def arm_to(obs: Observation, layout: ActionLayout, a: np.ndarray, target, rot=None, max_speed: float = 0.5) -> float:
    arm, err = cartesian_arm_action(obs, layout, SIDE, np.asarray(target, dtype=np.float64), rot, max_speed=max_speed)
    a[layout.arm(SIDE)] = arm
    return err


def rot_error(obs: Observation, rot: np.ndarray) -> float:
    r = rot @ obs.hand_pose(SIDE)[:3, :3].T
    return float(math.acos(max(-1.0, min(1.0, (np.trace(r) - 1) / 2))))


def door_link_points(obs: Observation) -> np.ndarray:
    m = obs.mask("target_link") & ~obs.mask("handle")
    return obs.xyz[m]


# ----------------------------------------------------------------------------------------- perception


def perceive(obs: Observation, memory: dict) -> bool:
    """Freeze the front normal, handle and grasp geometry. False when the handle is not visible."""
    handle = obs.points("handle")
    link = obs.points("target_link")
    if len(handle) < 3:
        return False
    n = cp.front_normal(door_link_points(obs), handle, obs.base_xy)
    est = cp.estimate_handle(handle, n)
    t = cp.lateral_axis(n)
    opening_axis = t if est.vertical else cp.UP
    grasp = est.center - grasp_depth(est) * n
    yaw_t = math.atan2(-n[1], -n[0])
    hand_ref = rot_z(yaw_t - obs.yaw) @ obs.hand_pose(SIDE)[:3, :3]  # the current hand turned to face the front
    memory.update(n=n, t=t, handle=est, grasp=grasp, yaw_t=yaw_t,
                  rot=cp.grasp_rotation(n, opening_axis, reference=hand_ref),
                  front0=cp.front_depth(door_link_points(obs), None, n), link_n0=len(link))
    set_base_target(memory, grasp)
    return True


def grasp_depth(est: cp.HandleEstimate) -> float:
    """Tip depth behind the handle's outer surface that centres the pads on the bar (thin extent = its thickness)."""
    thin, long = min(est.extent_t, est.extent_z), max(est.extent_t, est.extent_z)
    if long < 0.06 and long < 1.4 * thin:  # a knob: its cap thickness is unseen from the front, pinch its rim
        return 0.0
    radius = float(np.clip(thin / 2, 0.004, 0.015))
    return float(np.clip(radius - PAD_LENGTH / 2 + 0.002, -0.006, 0.008))


def set_base_target(memory: dict, grasp: np.ndarray, back: float = 0.0) -> None:
    yaw_t = memory["yaw_t"]
    r = rot_z(yaw_t)
    memory["base_xy"] = grasp[:2] - (r @ REACH)[:2] + back * memory["n"][:2]
    memory["lift"] = float(np.clip(grasp[2] - SHOULDER_Z, *LIFT_RANGE))


# ------------------------------------------------------------------------------------- grasp machine


class CabinetGrasp(SubTask):
    """Perceive, approach, grasp (with retries), then `pull` (task-specific), then hold still."""

    MAX_RETRIES = 3

    def __init__(self, name: Optional[str] = None):
        super().__init__(name)
        self.reset()

    def reset(self):
        super().reset()
        self.phase = "perceive"
        self.phase_steps = 0
        self.retries = 0
        self.extra_depth = 0.0
        self.hold_target = None
        self.pull_state: dict = {}
        self._prev_tip = None
        self._still = 0
        self.finger_hold = -1.0

    def goto(self, phase: str) -> None:
        self.phase, self.phase_steps = phase, 0
        self._still = 0
        self._prev_tip = None

    # -- helpers
    def _settled_tip(self, obs: Observation, eps: float = 0.0015, n: int = 3) -> bool:
        tip = obs.tip_center(SIDE)
        if self._prev_tip is not None and np.linalg.norm(tip - self._prev_tip) < eps:
            self._still += 1
        else:
            self._still = 0
        self._prev_tip = tip
        return self._still >= n

    def grasp_point(self, m: dict) -> np.ndarray:
        return m["grasp"] - self.extra_depth * m["n"]

    def act(self, ctx: Context):
        obs, m, L = ctx.obs, ctx.memory, ctx.layout
        a = L.zeros(1.0)
        self.phase_steps += 1
        m["phase"] = self.phase
        if self.phase == "perceive":
            if perceive(obs, m):
                self.after_perceive(ctx)
                self.goto("approach")
            else:  # handle not seen: creep forward
                if self.phase_steps > 30:
                    self.failure = "no handle points visible"
                    return None
                a[L.base_forward] = 0.4
                return a
        if self.phase == "approach":
            exy, eyaw = base_command(obs, L, a, m["base_xy"], m["yaw_t"])
            elift = lift_command(obs, L, a, m["lift"])
            rel = REACH - np.array([PRE_GRASP + 0.04, 0.0, 0.0])
            world = obs.base_transform()[:3, :3] @ rel
            dz = float(np.clip(m["grasp"][2] - (m["lift"] + SHOULDER_Z), -0.35, 0.0))
            target = np.r_[obs.base_xy + world[:2], obs.height + SHOULDER_Z + dz]
            earm = arm_to(obs, L, a, target, rot_z(obs.yaw - m["yaw_t"]) @ m["rot"])
            if (exy < 0.02 and abs(eyaw) < 0.02 and abs(elift) < 0.02 and earm < 0.04) or self.phase_steps > 70:
                self.goto("pregrasp")
            return a
        if self.phase == "pregrasp":
            base_command(obs, L, a, m["base_xy"], m["yaw_t"])
            lift_command(obs, L, a, m["lift"])
            target = self.grasp_point(m) + PRE_GRASP * m["n"]
            err = arm_to(obs, L, a, target, m["rot"])
            if (err < 0.012 and rot_error(obs, m["rot"]) < 0.08) or self.phase_steps > 35:
                self.goto("insert")
            return a
        if self.phase == "insert":
            base_command(obs, L, a, m["base_xy"], m["yaw_t"])
            lift_command(obs, L, a, m["lift"])
            err = arm_to(obs, L, a, self.grasp_point(m), m["rot"], max_speed=0.35)
            stalled = self.phase_steps > 4 and self._settled_tip(obs)
            if err < 0.006 or stalled or self.phase_steps > 25:
                self.hold_target = obs.tip_center(SIDE)
                self.goto("close")
            return a
        if self.phase == "close":
            a[L.fingers(SIDE)] = -1.0
            base_command(obs, L, a, m["base_xy"], m["yaw_t"])
            lift_command(obs, L, a, m["lift"])
            arm_to(obs, L, a, self.hold_target, m["rot"])
            if self.phase_steps >= 7:
                fq = obs.finger_qpos(SIDE)
                if np.min(fq) < FINGER_CLOSED:
                    return self.retry(ctx, "closed on nothing")
                self.pull_state = {}
                self.goto("pull")
            return a
        if self.phase == "pull":
            out = self.pull(ctx, a)
            if out is None:
                self.goto("hold")
            else:
                return out
        if self.phase == "release":
            out = self.release(ctx, a)
            if out is not None:
                return out
            self.goto("hold")
        if self.phase == "hold":
            return L.zeros(self.finger_hold)
        return a

    def after_perceive(self, ctx: Context) -> None:
        pass


    def retry(self, ctx: Context, why: str):
        """Open, go back to the pre-grasp of the (re-estimated) handle and try again."""
        self.retries += 1
        ctx.log.append(f"retry {self.retries}: {why}")
        if self.retries > self.MAX_RETRIES:
            self.failure = f"gave up after {self.MAX_RETRIES} retries ({why})"
            self.goto("hold")
            return ctx.layout.zeros(1.0)
        self.on_retry(ctx, why)
        self.goto("backoff")
        return self.backoff_action(ctx)

    def on_retry(self, ctx: Context, why: str) -> None:
        self.extra_depth = RETRY_DEPTHS[min(self.retries, len(RETRY_DEPTHS) - 1)]

    def backoff_action(self, ctx):
        a = ctx.layout.zeros(1.0)
        return a

    # task-specific
    def pull(self, ctx: Context, a: np.ndarray):
        raise NotImplementedError

    def release(self, ctx: Context, a: np.ndarray):
        return None


class GraspMachine(CabinetGrasp):
    """Adds the back-off phase (open, retreat along the normal) used by retries."""

    def act(self, ctx: Context):
        if self.phase == "backoff":
            obs, m, L = ctx.obs, ctx.memory, ctx.layout
            self.phase_steps += 1
            m["phase"] = self.phase
            a = L.zeros(1.0)
            if "backoff_target" not in self.pull_state:
                hand = obs.hand_pose(SIDE)
                self.pull_state["backoff_target"] = obs.tip_center(SIDE) - 0.08 * hand[:3, 2]
                self.pull_state["backoff_rot"] = hand[:3, :3].copy()
            base_command(obs, L, a, obs.base_xy, obs.yaw)
            a[L.base_forward], a[L.base_left], a[L.base_yaw] = 0.0, 0.0, 0.0
            err = arm_to(obs, L, a, self.pull_state["backoff_target"], self.pull_state["backoff_rot"])
            if self.phase_steps >= 4 and (err < 0.02 or self.phase_steps > 12):
                self.reperceive(ctx)
                self.goto("approach")
            return a
        return super().act(ctx)

    def reperceive(self, ctx: Context) -> None:
        obs, m = ctx.obs, ctx.memory
        handle = obs.points("handle")
        if len(handle) >= 3:
            est = cp.estimate_handle(handle, m["n"])
            m["handle"] = est
            m["grasp"] = est.center - grasp_depth(est) * m["n"]
        set_base_target(m, m["grasp"])


# ------------------------------------------------------------------------------------------- drawer


class DrawerOpen(GraspMachine):
    PULL_SPEED = 0.6  # normalized base speed while pulling

    def pull(self, ctx: Context, a: np.ndarray):
        obs, m, L = ctx.obs, ctx.memory, ctx.layout
        st = self.pull_state
        n = m["n"]
        a[L.fingers(SIDE)] = -1.0
        base_tf = obs.base_transform()
        if "tip_b" not in st:
            st["tip_b"] = base_tf[:3, :3].T @ (obs.tip_center(SIDE) - base_tf[:3, 3])
            st["rot_b"] = base_tf[:3, :3].T @ m["rot"]
            st["tip0"] = obs.tip_center(SIDE)
            st["front0"] = cp.front_depth(door_link_points(obs), None, n) or 0.0
            st["hist"] = []
            st["line_xy"] = obs.base_xy.copy()
        k = self.phase_steps
        speed = min(self.PULL_SPEED, 0.15 + 0.05 * k)
        # keep the base on the pull line through its start, facing the front
        line = st["line_xy"]
        off = obs.base_xy - line
        lateral = off - (off @ n[:2]) * n[:2]
        base_command(obs, L, a, obs.base_xy - lateral, m["yaw_t"])
        c, s = math.cos(obs.yaw), math.sin(obs.yaw)
        # backward along n (ego-frame), plus the lateral correction already in a
        v = speed * 0.5 * n[:2]
        a[L.base_forward] += (c * v[0] + s * v[1]) / 0.5
        a[L.base_left] += (-s * v[0] + c * v[1]) / 0.5
        target = base_tf[:3, :3] @ st["tip_b"] + base_tf[:3, 3]
        arm_to(obs, L, a, target, base_tf[:3, :3] @ st["rot_b"])
        front = cp.front_depth(door_link_points(obs), None, n)
        opening = (front - st["front0"]) if front is not None else None
        tip_disp = float((obs.tip_center(SIDE) - st["tip0"]) @ n)
        st["hist"].append(opening if opening is not None else tip_disp)
        m["opening"] = st["hist"][-1]
        fq = obs.finger_qpos(SIDE)
        if np.min(fq) < FINGER_CLOSED * 0.75 or (opening is not None and tip_disp - opening > 0.06):
            if opening is not None and opening > 0.0:
                m["grasp"] = m["grasp"] + opening * n
            return self.retry(ctx, "slipped while pulling")
        h = st["hist"]
        if k > 10 and len(h) > 6 and h[-1] - h[-7] < 0.008 and h[-1] > 0.08:
            return None  # the drawer stopped: at its limit
        if k > 90:
            return None
        return np.clip(a, -1, 1)



# --------------------------------------------------------------------------------------------- door


def signed_angle(a: np.ndarray, b: np.ndarray) -> float:
    """Angle from 2-D vector a to b (counter-clockwise positive)."""
    return math.atan2(a[0] * b[1] - a[1] * b[0], a[0] * b[0] + a[1] * b[1])


def rot2(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s], [s, c]])


class DoorOpen(GraspMachine):
    """Grasp the handle, then drive hand and base together along the arc about the hinge."""

    LEAD = 0.15  # rad ahead of the measured angle
    MAX_LEAD_DIST = 0.09  # m along the arc
    SLOW_FROM = 1.2
    GOAL = 2.05  # rad: beyond any upper limit; the pull ends when the door stalls at its limit

    def after_perceive(self, ctx):
        m = ctx.memory
        door = cp.estimate_door(door_link_points(ctx.obs), m["handle"].center, m["n"])
        m["door"] = door
        u = -door.hinge_sign * m["t"][:2]  # hinge -> free edge at rest
        # opening swings u toward +n: the sign of the rotation about +z
        m["door_sign"] = 1.0 if (u[0] * m["n"][1] - u[1] * m["n"][0]) > 0 else -1.0
        m["theta_grasp"] = 0.0
        self.after_perceive_rest(m)

    def pull(self, ctx: Context, a: np.ndarray):
        obs, m, L = ctx.obs, ctx.memory, ctx.layout
        st = self.pull_state
        door, sgn = m["door"], m["door_sign"]
        hinge = door.hinge
        a[L.fingers(SIDE)] = -1.0
        tip = obs.tip_center(SIDE)
        if "rel0" not in st:
            st["rel0"] = tip[:2] - hinge
            st["z"] = tip[2]
            st["rot0"] = m["rot"]
            st["yaw0"] = m["yaw_t"]
            st["theta0"] = m["theta_grasp"]
            st["hist"] = []
        rel0 = st["rel0"]
        r0 = float(np.linalg.norm(rel0))
        rel = tip[:2] - hinge
        r = float(np.linalg.norm(rel))
        dtheta = sgn * signed_angle(rel0, rel)  # opening since the grasp
        theta = st["theta0"] + dtheta
        st["hist"].append(theta)
        m["opening"] = theta
        lead = min(self.LEAD, self.MAX_LEAD_DIST / max(r0, 0.1))
        if theta > self.SLOW_FROM:  # the limit (1.4-2.0 rad) is near: do not slam into it
            lead *= 0.6
        d_cmd = min(dtheta + lead, self.GOAL - st["theta0"])
        rz = rot2(sgn * d_cmd)
        radius = 0.5 * (r0 + r)
        target_xy = hinge + rz @ rel0 * (radius / max(r0, 1e-6))
        target = np.r_[target_xy, st["z"]]
        rot = rot_z(sgn * d_cmd) @ st["rot0"]
        yaw_b = st["yaw0"] + sgn * d_cmd
        base_xy = target_xy - (rot_z(yaw_b) @ REACH)[:2]
        base_command(obs, L, a, base_xy, yaw_b, gain=4.0, yaw_gain=4.0)
        lift_command(obs, L, a, m["lift"])
        arm_to(obs, L, a, target, rot)
        # slip: fingers shut, or the tip far off the circle
        fq = obs.finger_qpos(SIDE)
        if np.min(fq) < FINGER_CLOSED * 0.75 or abs(r - r0) > 0.08:
            if theta > self.SLOW_FROM:  # torn off at (or near) the limit: let go and stay still
                self.finger_hold = 1.0
                return None
            return self.retry(ctx, "slipped while pulling")
        h = st["hist"]
        k = self.phase_steps
        m["theta_pull"] = theta
        if theta >= self.GOAL - 0.02:
            return None
        if k > 12 and len(h) > 8 and h[-1] - h[-9] < 0.02 and theta > 1.2:
            return None  # stalled at the limit
        if k > 130:
            return None
        return np.clip(a, -1, 1)



    def after_perceive_rest(self, m: dict) -> None:
        m.update(n0=m["n"].copy(), rot0=m["rot"].copy(), yaw0=m["yaw_t"], grasp0=m["grasp"].copy())

    def reperceive(self, ctx: Context) -> None:
        """Re-aim at the handle of the partly open leaf: rotate the rest geometry about the hinge."""
        obs, m = ctx.obs, ctx.memory
        door, sgn = m["door"], m["door_sign"]
        theta = cp.door_angle(door_link_points(obs), None, door, m["n0"])
        if theta is None or not (-0.2 < theta < 2.2):
            theta = m.get("theta_pull", 0.0)
        theta = max(theta, 0.0)
        r3 = rot_z(sgn * theta)
        hinge3 = np.r_[door.hinge, 0.0]
        m["n"] = r3 @ m["n0"]
        m["t"] = cp.lateral_axis(m["n"])
        m["rot"] = r3 @ m["rot0"]
        m["yaw_t"] = m["yaw0"] + sgn * theta
        m["grasp"] = hinge3 + r3 @ (m["grasp0"] - hinge3)
        m["grasp"][2] = m["grasp0"][2]
        m["theta_grasp"] = theta
        handle = obs.points("handle")
        if len(handle) >= 3:
            est = cp.estimate_handle(handle, m["n"])
            cand = est.center - grasp_depth(est) * m["n"]
            if np.linalg.norm(cand - m["grasp"]) < 0.08:
                m["grasp"] = cand
        set_base_target(m, m["grasp"])


def make_drawer_plan() -> Plan:
    return Plan([DrawerOpen("drawer")], SINGLE_ARM_ACTION, idle_fingers=-1.0)


def make_door_plan() -> Plan:
    return Plan([DoorOpen("door")], SINGLE_ARM_ACTION, idle_fingers=-1.0)
