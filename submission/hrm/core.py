"""The HRM sub-task library: a plan is an ordered list of sub-tasks; the first unfinished one acts each step.

Sub-tasks read the step's `Observation` and a shared `Memory` (estimates frozen by earlier sub-tasks), and
return a full normalized action, or None once finished. `Plan.act` then moves on to the next sub-task in the
same step, so a finished sub-task costs no idle step.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Optional

import numpy as np

from .. import kinematics as kin
from ..layout import ARM_JOINT_SPEED, ActionLayout
from ..observation import Observation

ActionFn = Callable[["Context"], np.ndarray]
ErrorFn = Callable[["Context"], np.ndarray]


@dataclass
class Context:
    obs: Observation
    layout: ActionLayout
    memory: dict
    step: int
    log: list = field(default_factory=list)

    def zeros(self, fingers: float = 1.0) -> np.ndarray:
        return self.layout.zeros(fingers)


class SubTask:
    """Base class: `act` returns an action, or None when the sub-task is finished."""

    def __init__(self, name: Optional[str] = None):
        self.name = name or type(self).__name__
        self.steps = 0
        self.done = False
        self.failure: Optional[str] = None  # set when it gives up; the plan stops and records it

    def reset(self) -> None:
        self.steps, self.done, self.failure = 0, False, None

    def __call__(self, ctx: Context) -> Optional[np.ndarray]:
        if self.done:
            return None
        action = self.act(ctx)
        if action is None:
            self.done = True
        else:
            self.steps += 1
        return action

    def act(self, ctx: Context) -> Optional[np.ndarray]:
        raise NotImplementedError


class MoveSteps(SubTask):
    """A fixed action (or a per-step function of the context) for N steps."""

    def __init__(self, n: int, action: np.ndarray | ActionFn, name: Optional[str] = None):
        super().__init__(name)
        self.n = n
        self.action = action

    def act(self, ctx):
        if self.steps >= self.n:
            return None
        a = self.action(ctx) if callable(self.action) else np.array(self.action, dtype=np.float32)
        return a


class Call(SubTask):
    """Run a function once (perception, freezing an estimate); takes no env step."""

    def __init__(self, fn: Callable[[Context], None], name: Optional[str] = None):
        super().__init__(name or getattr(fn, "__name__", "Call"))
        self.fn = fn

    def act(self, ctx):
        self.fn(ctx)
        return None


class MoveTo(SubTask):
    """Drive one action dimension at a time until each error is under its threshold.

    `error_fn` returns errors per axis, `dims` the action index of each axis, `signs` how a positive action
    changes the error (-1: a positive command reduces a positive error). Full speed above 4x threshold,
    half speed below; an axis is finished at its threshold, when its error changes sign (overshoot), or
    when it stalls (less than `stall_fraction` of its threshold of progress for `stall_steps` steps).
    """

    def __init__(self, error_fn: ErrorFn, dims, thresholds, signs=None, speed: float = 1.0,
                 base_action: Optional[ActionFn] = None, max_steps: int = 60, stall_steps: int = 5,
                 stall_fraction: float = 0.2, name: Optional[str] = None):
        super().__init__(name)
        self.error_fn, self.dims = error_fn, list(dims)
        self.thresholds = np.broadcast_to(np.asarray(thresholds, dtype=np.float64), (len(self.dims),)).copy()
        self.signs = np.broadcast_to(np.asarray(signs if signs is not None else -1.0, dtype=np.float64), (len(self.dims),)).copy()
        self.speed, self.base_action, self.max_steps = speed, base_action, max_steps
        self.stall_steps, self.stall_fraction = stall_steps, stall_fraction
        self.reset()

    def reset(self):
        super().reset()
        self._axis_done = [False] * len(self.dims)
        self._prev = None
        self._stall = 0

    def act(self, ctx):
        if self.steps >= self.max_steps:
            return None
        err = np.asarray(self.error_fn(ctx), dtype=np.float64)
        for i in range(len(self.dims)):
            if self._axis_done[i]:
                continue
            e, thr = err[i], self.thresholds[i]
            prev = None if self._prev is None else self._prev[i]
            overshoot = prev is not None and np.sign(prev) != np.sign(e) and abs(prev) > thr
            if abs(e) <= thr or overshoot:
                self._axis_done[i] = True
                self._stall = 0
                continue
            if prev is not None and abs(abs(prev) - abs(e)) < self.stall_fraction * thr:
                self._stall += 1
                if self._stall >= self.stall_steps:
                    self._axis_done[i] = True
                    self._stall = 0
                    continue
            else:
                self._stall = 0
            a = self.base_action(ctx) if self.base_action else ctx.zeros()
            mag = self.speed if abs(e) > 4 * thr else self.speed / 2
            a[self.dims[i]] += self.signs[i] * np.sign(e) * mag
            self._prev = err
            return np.clip(a, -1, 1)
        return None


class ArmStabilizer:
    """Holds an arm at a reference pose: a dead-band P term toward it, added to the main action."""

    def __init__(self, side: str = "right", gain: float = 0.15, deadband: float = 0.01):
        self.side, self.gain, self.deadband = side, gain, deadband
        self.reference: Optional[np.ndarray] = None

    def capture(self, obs: Observation) -> None:
        self.reference = obs.arm_qpos(self.side).copy()

    def correction(self, obs: Observation, layout: ActionLayout) -> np.ndarray:
        a = np.zeros(layout.dim, dtype=np.float32)
        if self.reference is None:
            return a
        err = self.reference - obs.arm_qpos(self.side)
        a[layout.arm(self.side)] = np.where(np.abs(err) > self.deadband, self.gain * np.sign(err), 0.0)
        return a


def cartesian_arm_action(obs: Observation, layout: ActionLayout, side: str, target_pos: np.ndarray,
                         target_rot: Optional[np.ndarray] = None, max_speed: float = 0.5, gain: float = 4.0,
                         rot_gain: float = 2.0, rot_weight: float = 0.3) -> tuple[np.ndarray, float]:
    """Arm joint-velocity action steering the fingertip centre (and optionally the hand frame) to a target.

    Returns (action for the arm's 7 dims in [-1, 1], position error in metres). Uses FK from the agent
    vector and a damped least-squares step on the 6x7 Jacobian; the base is assumed still.
    """
    base_tf = obs.base_transform()
    q = obs.arm_qpos(side)
    hand = kin.hand_pose(base_tf, q, side)
    pos_err = np.asarray(target_pos, dtype=np.float64) - kin.tip_center(hand)
    v = gain * pos_err
    speed = np.linalg.norm(v)
    if speed > max_speed:
        v *= max_speed / speed
    twist = np.zeros(6)
    twist[:3] = v
    weights = np.ones(6)
    if target_rot is None:
        weights[3:] = 0.0
    else:
        twist[3:] = rot_gain * kin.rotation_error(hand[:3, :3], target_rot)
        weights[3:] = rot_weight
    jac = kin.arm_jacobian(base_tf, q, side)
    qdot = kin.dls_joint_rates(jac, twist, weights=weights)
    return np.clip(qdot / ARM_JOINT_SPEED, -1.0, 1.0), float(np.linalg.norm(pos_err))


class Plan:
    """Ordered sub-tasks; the first unfinished one acts. Records where it is and why it stopped."""

    def __init__(self, subtasks: list[SubTask], layout: ActionLayout, idle_fingers: float = 1.0):
        self.subtasks, self.layout, self.idle_fingers = subtasks, layout, idle_fingers
        self.memory: dict = {}
        self.step_count = 0
        self.failure: Optional[str] = None

    def reset(self) -> None:
        for t in self.subtasks:
            t.reset()
        self.memory.clear()
        self.step_count = 0
        self.failure = None

    @property
    def current(self) -> str:
        for t in self.subtasks:
            if not t.done:
                return t.name
        return "finished"

    def act(self, obs: Observation) -> np.ndarray:
        ctx = Context(obs, self.layout, self.memory, self.step_count)
        self.step_count += 1
        for t in self.subtasks:
            if t.done:
                continue
            action = t(ctx)
            if t.failure is not None and self.failure is None:
                self.failure = f"{t.name}: {t.failure}"
            if action is not None:
                return np.clip(np.asarray(action, dtype=np.float32), -1.0, 1.0)
        return self.layout.zeros(self.idle_fingers)
