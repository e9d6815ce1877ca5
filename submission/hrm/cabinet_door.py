"""The door's opening motions: swing hand and base along the arc about the hinge, and, once a grasp is lost in
mid-swing, sweep the leaf open from behind its free edge."""
from __future__ import annotations

from dataclasses import replace

import numpy as np

from .cabinet_aim import leaf_angle_seen
from .cabinet_door_push import EDGE_PUSH, PushFreeEdge, start_edge_push
from .cabinet_grasp import OpeningMotion, StagedLeafMotion, reach_from_rest_stance, retry_grasp, slip_reason, slipped, stopped_moving
from .cabinet_memory import SWEEP, CabinetMemory, attempts_text, is_edge_hook, record_attempt
from .cabinet_tuning import DOOR, GRASP, SIDE, DoorTuning, GraspTuning
from .motion import arm_servo, base_servo, lift_servo, rot_2d, rot_z, signed_angle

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
                          "theta": memory.theta_grasp, "tip": tip[:2].copy(), "hinge_checked": memory.hook is not None}
        start = self.start
        if not start["hinge_checked"]:
            hinge = self.correct_hinge_depth(memory, tip[:2])
        radius0 = float(np.linalg.norm(start["rel"]))
        radius = float(np.linalg.norm(tip[:2] - hinge))
        swung = sign * signed_angle(start["rel"], tip[:2] - hinge)  # opening since the grasp
        theta = start["theta"] + swung
        self.history.append(theta)
        memory.opening = theta
        lead = min(tuning.lead, tuning.max_lead_distance / max(radius0, 0.1))
        if tuning.slow_from < theta < tuning.slow_until:  # the limit may be near: do not slam into it
            lead *= tuning.slow_lead_factor
        elif theta >= tuning.slow_until:  # past the limits the slow phase guards: catch up, as far as the arm reaches
            lead = min(lead * tuning.far_lead_factor, tuning.far_max_lead_distance / max(radius0, 0.1))
        lead *= turn_lag_factor(swung - sign * hand_turn(obs, start["rot"]), tuning)
        if is_edge_hook(memory):  # pulled by friction alone: the pull along the arc must stay inside its cone
            lead *= tuning.edge_hook_lead_factor
        command = min(swung + lead, tuning.goal - start["theta"])
        target_xy = hinge + rot_2d(sign * command) @ start["rel"] * (0.5 * (radius0 + radius) / max(radius0, 1e-6))
        base_yaw = start["yaw"] + sign * command
        base_xy = target_xy - (rot_z(base_yaw) @ np.asarray(self.grasp.reach))[:2]
        base_servo(obs, layout, action, base_xy, base_yaw, gain=tuning.base_gain, yaw_gain=tuning.base_gain)
        lift_servo(obs, layout, action, memory.lift)
        press = 0.0 if memory.hook is None else hook_press(memory, self.grasp) * rot_z(sign * swung) @ memory.hook
        arm_servo(obs, layout, action, SIDE, np.r_[target_xy, start["z"]] + press, rot_z(sign * command) @ start["rot"])
        leaf = leaf_angle_seen(obs, memory, tuning) if memory.hook is not None else None  # hooked: no fingers to feel it
        lost_hook = hook_came_off(leaf, theta, tuning)
        if lost_hook is not None:
            theta = lost_hook  # where the leaf is: the sweep and the re-aim start from there
        if slipped(obs, memory, self.grasp) or abs(radius - radius0) > tuning.slip_radius or lost_hook is not None:
            if theta > tuning.slow_from and stopped_moving(self.history, tuning):  # torn off at the limit, the leaf stopped: let go, stay still
                memory.finger_hold = 1.0
                self.failure = f"the grasp came off at {theta:.2f} rad, the leaf stopped there: let go"
                return None
            if theta >= tuning.sweep_from:  # open wide enough to push it on from behind: no grip needed
                record_attempt(memory, f"{slip_reason(memory)} at {theta:.2f} rad, handed over to the sweep")
                memory.sweep_from = theta
                ctx.goto(SweepLeaf, f"{slip_reason(memory)} at {theta:.2f} rad: sweep it open from behind")
                return ctx.zeros(1.0)
            return retry_grasp(ctx, self, slip_reason(memory), self.grasp)
        cracked = leaf if is_edge_hook(memory) else None
        if cracked is not None and cracked >= tuning.edge_push_from:  # the leaf moved: a push is faster than the hook
            record_attempt(memory, f"cracked the leaf to {cracked:.2f} rad, handed over to the {EDGE_PUSH}")
            start_edge_push(memory, cracked)
            ctx.goto(PushFreeEdge, f"the edge hook cracked the leaf to {cracked:.2f} rad: push its free edge open")
            return ctx.zeros(-1.0)
        memory.theta_pull = theta
        step = self.steps + 1
        stalled = step > tuning.min_steps and stopped_moving(self.history, tuning) and theta > tuning.stall_min_angle
        if theta >= tuning.goal - tuning.goal_margin or stalled or step > tuning.max_steps:
            # why the swing ended: reported by the evaluator only if the episode then fails
            self.failure = (f"the leaf stopped at {theta:.2f} rad (taken for its limit)" if stalled
                            else f"swung to {theta:.2f} rad, the goal" if step <= tuning.max_steps
                            else f"out of swing steps at {theta:.2f} rad")
            return None
        return np.clip(action, -1, 1)


    def correct_hinge_depth(self, memory: CabinetMemory, tip_xy: np.ndarray) -> np.ndarray:
        """Once a gripped leaf has turned far enough to tell, move the hinge to the depth its handle's path says
        (the leaf's thickness, unseen while it is closed, puts the axis anywhere up to ~10 cm behind the face) and
        carry on about it; the hinge as used from now on."""
        start, door, tuning = self.start, memory.door, self.tuning
        moved = float(np.linalg.norm(tip_xy - start["tip"]))
        if moved < tuning.hinge_fit_travel:
            return door.hinge
        start["hinge_checked"] = True
        behind = hinge_depth_from_path(door.hinge, memory.normal0, start["tip"], tip_xy)
        if behind is None or not tuning.hinge_fit_min < abs(behind) <= tuning.hinge_fit_max:
            return door.hinge
        memory.door = replace(door, hinge=door.hinge - behind * memory.normal0[:2])
        start["rel"] = start["tip"] - memory.door.hinge
        return memory.door.hinge


def hinge_depth_from_path(hinge: np.ndarray, normal: np.ndarray, tip0: np.ndarray, tip: np.ndarray) -> float | None:
    """How far behind `hinge` (along -normal) lies the axis about which a gripped handle went from tip0 to tip
    (both on one circle about it; the hinge's lateral place, from the leaf's edge, is taken as right)."""
    a, b = tip - hinge, tip0 - hinge
    denominator = 2.0 * float((a - b) @ normal[:2])
    if abs(denominator) < 1e-6:
        return None
    return float((b @ b - a @ a) / denominator)


def hand_turn(obs, rot0: np.ndarray) -> float:
    """How far the hand's approach axis has turned about the vertical since it was at `rot0` (rad)."""
    return signed_angle(rot0[:2, 2], obs.hand_pose(SIDE)[:2, 2])


def turn_lag_factor(lag: float, tuning: DoorTuning = DOOR) -> float:
    """The share of the swing's lead kept while the hand's turn lags the leaf's by `lag` rad."""
    return float(np.clip((tuning.turn_lag_stop - lag) / (tuning.turn_lag_stop - tuning.turn_lag_ok), 0.0, 1.0))


def hook_press(memory: CabinetMemory, grasp: GraspTuning = GRASP) -> float:
    return grasp.edge_hook_press if is_edge_hook(memory) else grasp.hook_press


def hook_came_off(leaf: float | None, hand_angle: float, tuning: DoorTuning = DOOR) -> float | None:
    """A hooked leaf (its seen angle `leaf`; None: gripped, or not seen) that stays behind the hand (the hand's
    angle about the hinge) by more than hook_lag: the leaf's angle; else None (gripped, or still on the hook)."""
    return leaf if leaf is not None and hand_angle - leaf > tuning.hook_lag else None


class SweepLeaf(StagedLeafMotion):
    """Only after the grasp came off a leaf already open (DoorTuning.sweep_from): let go, bring the closed hand
    round the free edge to behind the leaf, and push the leaf's back face on along its arc, hand and base together.

    Once the leaf is open a little over 20 degrees, the gap behind its free edge takes the closed hand in its grasp
    orientation (fingers toward the cabinet); the push needs no grip."""

    first_stage = "release"

    def leaf_angle(self, ctx) -> float:
        memory = ctx.memory
        theta = leaf_angle_seen(ctx.obs, memory, self.tuning)
        if theta is not None:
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
        if memory.sweep_from is None or memory.sweep_mode != SWEEP:
            return None  # the swing ended by itself, or handed over to the edge push
        theta = self.leaf_angle(ctx)
        self.history.append(theta)
        width = memory.door.width
        action = ctx.zeros(-1.0)
        lift_servo(obs, layout, action, memory.lift)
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
                         "push": [self.leaf_point(memory, min(theta + tuning.sweep_lead, tuning.goal), tuning.sweep_radius * width,
                                                  -tuning.sweep_press)]}[self.stage]
        error = np.inf
        if waypoints:
            target = waypoints[min(self.stage_steps // tuning.sweep_waypoint_steps, len(waypoints) - 1)]
            error = reach_from_rest_stance(obs, layout, action, memory, target, memory.rot0, tuning.base_gain, self.grasp)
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
        stalled = self.stage == "push" and self.stage_steps > tuning.min_steps and stopped_moving(self.history, tuning)
        if theta >= tuning.goal - tuning.goal_margin or stalled:
            record_attempt(memory, f"from {memory.sweep_from:.2f} to {theta:.2f} rad", mode=SWEEP)
            self.failure = (f"swept the leaf from {memory.sweep_from:.2f} to {theta:.2f} rad, where it stopped; "
                            f"attempts: {attempts_text(memory)}")
            memory.finger_hold = -1.0
            return None
        return np.clip(action, -1, 1)
