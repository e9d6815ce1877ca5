"""Opening a leaf that an edge hook has cracked, with no hold on it: first the hooked hand's side, pressed on the
free edge, pulls it out along the edge's path well ahead of the leaf (a friction pull the hook's own careful lead
makes too slow to open a tall door in time); from edge_push_gap_from on, the hand turns upright (its 20 cm side
vertical), goes out beside the free edge, in beside it to half the edge's depth (the way the 2021 winner went into
the gap), and pushes the edge toward the hinge ahead of it. The hand points into the cabinet all the way and is
never aimed in front of the edge as it is now: a target at the edge's place ahead lies in front of a lagging leaf,
and the hand would go round it; a push from behind the leaf's middle (SweepLeaf) cannot avoid reaching across a
leaf open less than about a radian."""
from __future__ import annotations

import math

import numpy as np

from . import cabinet_perception as cp
from .cabinet_aim import leaf_angle_seen
from .cabinet_grasp import StagedLeafMotion, reach_from_rest_stance, stopped_moving
from .cabinet_memory import CabinetMemory, attempts_text, record_attempt
from .cabinet_tuning import DOOR, SIDE, DoorTuning
from .motion import lift_servo

EDGE_PUSH = "edge push"


def rest_frame_point(memory: CabinetMemory, along: float, out: float) -> np.ndarray:
    """The world xy of a point `along` metres from the hinge toward the free edge of the closed leaf and `out`
    metres in front of the hinge (along the closed front's normal)."""
    door = memory.door
    return door.hinge + along * (-door.hinge_sign * memory.lateral0[:2]) + out * memory.normal0[:2]


def edge_path_point(memory: CabinetMemory, theta: float, beside: float, out: float) -> np.ndarray:
    """A point `beside` metres beyond the free edge of the leaf turned to `theta` (along the closed leaf, away from
    the hinge) and `out` metres in front of it (along the closed front's normal)."""
    width = memory.door.width
    return rest_frame_point(memory, width * math.cos(theta) + beside, width * math.sin(theta) + out)


def gap_depth(memory: CabinetMemory, theta: float, tuning: DoorTuning = DOOR) -> float:
    """How far in front of the hinge the fingertips go into the gap behind the free edge of a leaf open `theta`."""
    return tuning.edge_push_depth_share * memory.door.width * math.sin(theta)


def hand_angle_on_edge_path(memory: CabinetMemory, tip_xy: np.ndarray, tuning: DoorTuning = DOOR) -> float:
    """The leaf's angle if the fingertips are at the gap depth of the push (gap_depth) for it."""
    door = memory.door
    out = float((tip_xy - door.hinge) @ memory.normal0[:2])
    share = tuning.edge_push_depth_share * max(door.width, 1e-6)
    return math.asin(float(np.clip(out / share, -1.0, 1.0)))


def upright_hand(memory: CabinetMemory) -> np.ndarray:
    """The hand pointing into the cabinet with its fingers opening up and down: the hand's long side (20 cm along
    the fingers' opening) upright, so that it fits into the gap beside the free edge without reaching over the leaf."""
    return cp.grasp_rotation(memory.normal0, cp.UP, reference=memory.rot0)


def start_edge_push(memory: CabinetMemory, theta: float) -> None:
    """Hand the opening over to PushFreeEdge at the leaf's angle `theta`."""
    memory.sweep_from = theta
    memory.sweep_mode = EDGE_PUSH


class PushFreeEdge(StagedLeafMotion):
    """Only after an edge hook cracked the leaf (start_edge_push): pull the edge out with the hooked hand's side,
    then go beside the free edge in front of it, in beside it into the gap, and push the edge on toward the hinge
    until the leaf stops or is open."""

    first_stage = "pull"

    def leaf_angle(self, ctx) -> float:
        """The leaf's angle as seen, held while the hand goes round and in (nothing drives the leaf then, and the
        hand in front of it spoils the measurement) and taken at most edge_push_angle_step from the last while
        pulling or pushing; where the leaf is not seen, the angle of the edge's path the pushing hand has reached."""
        memory, tuning = ctx.memory, self.tuning
        if self.theta is not None and self.stage in ("beside", "in"):
            return self.theta
        theta = leaf_angle_seen(ctx.obs, memory, tuning)
        if theta is None and self.stage == "push":
            theta = hand_angle_on_edge_path(memory, ctx.obs.tip_center(SIDE)[:2], tuning)
        if theta is not None:
            last = memory.sweep_from if self.theta is None else self.theta
            self.theta = float(np.clip(theta, last - tuning.edge_push_angle_step, last + tuning.edge_push_angle_step))
        return self.theta if self.theta is not None else memory.sweep_from

    def target(self, memory: CabinetMemory, theta: float) -> np.ndarray:
        tuning, width = self.tuning, memory.door.width
        ahead = min(theta + tuning.edge_push_lead, tuning.goal)
        if self.stage == "pull":
            # the hand's side on the edge's side, toward the hinge and out along the edge's path ahead of it: pressed
            # on the edge, it pulls a nearly closed leaf out by friction
            return edge_path_point(memory, ahead, -tuning.edge_push_press, -tuning.edge_pull_below)
        if self.stage == "beside":
            return edge_path_point(memory, theta, tuning.edge_push_clearance, tuning.edge_push_front)
        if self.stage == "in":
            return rest_frame_point(memory, width * math.cos(theta) + tuning.edge_push_clearance,
                                    gap_depth(memory, theta, tuning))
        # toward the hinge, ahead of the edge, half way between the cabinet's front and the edge as it is now (the
        # way the 2021 winner went into the gap): the side of the hand pushes the edge on, and the target never
        # lies in front of the leaf (the edge's place ahead does, while the leaf lags: the hand would go round it)
        return rest_frame_point(memory, width * math.cos(ahead) - tuning.edge_push_press, gap_depth(memory, theta, tuning))

    def stage_done(self, theta: float, error: float) -> bool:
        tuning = self.tuning
        if self.stage == "pull":  # open enough for the hand to go into the gap
            return theta >= tuning.edge_push_gap_from
        if self.stage == "push":
            return False
        return self.stage_steps >= tuning.sweep_waypoint_steps or error < tuning.sweep_reached

    def act(self, ctx):
        obs, memory, layout, tuning = ctx.obs, ctx.memory, ctx.layout, self.tuning
        if memory.sweep_mode != EDGE_PUSH:
            return None  # no hand-over to this push
        theta = self.leaf_angle(ctx)
        self.history.append(theta)
        action = ctx.zeros(-1.0)
        lift_servo(obs, layout, action, memory.lift)
        rotation = memory.rot0 if self.stage == "pull" else upright_hand(memory)
        error = reach_from_rest_stance(obs, layout, action, memory, self.target(memory, theta), rotation, tuning.base_gain,
                                       self.grasp)
        self.stage_steps += 1
        if self.stage_done(theta, error):
            self.stage = {"pull": "beside", "beside": "in", "in": "push"}[self.stage]
            self.stage_steps = 0
        stalled = self.stage in ("pull", "push") and self.stage_steps > tuning.min_steps and stopped_moving(self.history, tuning)
        if theta >= tuning.goal - tuning.goal_margin or stalled:
            record_attempt(memory, f"from {memory.sweep_from:.2f} to {theta:.2f} rad", mode=EDGE_PUSH)
            self.failure = (f"pushed the leaf's free edge from {memory.sweep_from:.2f} to {theta:.2f} rad, where it "
                            f"stopped; attempts: {attempts_text(memory)}")
            memory.finger_hold = -1.0
            return None
        return np.clip(action, -1, 1)
