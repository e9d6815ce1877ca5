"""The drawer's opening motion: back the base along the front normal, the hand fixed in the base frame."""
from __future__ import annotations

import numpy as np

from spec2021 import BASE_LINEAR_SPEED

from ..kinematics import world_to_ego
from ..observation import Observation
from . import cabinet_perception as cp
from .cabinet_aim import door_link_points
from .cabinet_grasp import OpeningMotion, retry_grasp, slip_reason, slipped, stopped_moving
from .cabinet_memory import CabinetMemory
from .cabinet_tuning import DRAWER, GRASP, SIDE, DrawerTuning, GraspTuning
from .motion import arm_servo, base_servo

# ------------------------------------------------------------------------------------------- drawer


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
        # speed is a fraction of the base's top speed: m/s out along n, then back to the command's scale
        forward, left = world_to_ego(speed * BASE_LINEAR_SPEED * normal[:2], obs.yaw)
        action[layout.base_forward] += forward / BASE_LINEAR_SPEED
        action[layout.base_left] += left / BASE_LINEAR_SPEED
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
        history = self.history
        at_limit = step > tuning.min_steps and stopped_moving(history, tuning) and history[-1] > tuning.stall_min_opening
        if at_limit or step > tuning.max_steps:
            # why the pull ended: reported by the evaluator only if the episode then fails
            self.failure = (f"the drawer stopped at {history[-1]:.3f} m (taken for its limit)" if at_limit
                            else f"out of pull steps at {history[-1]:.3f} m")
            return None
        return np.clip(action, -1, 1)
