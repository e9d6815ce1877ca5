"""The 2021 agent-vector and action layouts, defined once.

Every other module (the env that produces observations, the wrappers, the policies that read them) uses these
names instead of raw indices. It lives in `spec2021`, which needs no simulator, because both sides import it:
the env side (`maniskill2021`) and a shipped entry (`submission`, packed with `spec2021` into the zip).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

ARM_JOINTS = 7
FINGERS_PER_ARM = 2
ARM_SIDES = ("right", "left")  # a single-arm robot has only the right arm

# Scaled action ranges (docs/spec_2021.md, "Actions"): the env maps a in [-1, 1] to a * high.
BASE_LINEAR_SPEED = 0.5  # m/s, ego-centric forward / left
BASE_YAW_RATE = 3.14  # rad/s
HEIGHT_SPEED = 0.5  # m/s
ARM_JOINT_SPEED = 3.14  # rad/s
FINGER_TARGET_RANGE = 100.0  # "position" target in metres; +1 opens, -1 closes with ~100 N

MAX_EPISODE_STEPS = 200  # every 2021 task
ENV_STEP_HZ = 20  # env steps (policy decisions) per second

FINGER_OPEN = 1.0
FINGER_CLOSE = -1.0


def _span(start: int, length: int) -> slice:
    return slice(start, start + length)


@dataclass(frozen=True)
class ActionLayout:
    """Named slices into the 13-D (single-arm) or 22-D (dual-arm) action."""

    n_arms: int

    base_forward: int = 0
    base_left: int = 1
    base_yaw: int = 2
    height: int = 3

    @property
    def dim(self) -> int:
        return 4 + self.n_arms * (ARM_JOINTS + FINGERS_PER_ARM)

    @property
    def base_xy(self) -> slice:
        return slice(0, 2)

    def arm(self, side: str = "right") -> slice:
        return _span(4 + self._arm_index(side) * 9, ARM_JOINTS)

    def fingers(self, side: str = "right") -> slice:
        return _span(4 + self._arm_index(side) * 9 + ARM_JOINTS, FINGERS_PER_ARM)

    def _arm_index(self, side: str) -> int:
        if side not in ARM_SIDES[: self.n_arms]:
            raise ValueError(f"arm side {side!r} not in {ARM_SIDES[: self.n_arms]}")
        return ARM_SIDES.index(side)

    @property
    def high(self) -> np.ndarray:
        """Per-dimension scale from normalized [-1, 1] to physical command."""
        high = np.empty(self.dim, dtype=np.float64)
        high[[self.base_forward, self.base_left]] = BASE_LINEAR_SPEED
        high[self.base_yaw] = BASE_YAW_RATE
        high[self.height] = HEIGHT_SPEED
        for side in ARM_SIDES[: self.n_arms]:
            high[self.arm(side)] = ARM_JOINT_SPEED
            high[self.fingers(side)] = FINGER_TARGET_RANGE
        return high

    @property
    def finger_dims(self) -> list[int]:
        return [i for side in ARM_SIDES[: self.n_arms] for i in range(self.dim)[self.fingers(side)]]

    def zeros(self, fingers: float = 0.0) -> np.ndarray:
        a = np.zeros(self.dim, dtype=np.float32)
        a[self.finger_dims] = fingers
        return a


@dataclass(frozen=True)
class AgentLayout:
    """Named slices into obs['agent']: 38-D (single arm) or 68-D (dual arm), docs/spec_2021.md §2.4.

    Joint vectors (qpos/qvel) are ordered [height, right j1..j7, right f1, f2, (left j1..j7, left f1, f2)];
    finger 1 drives the left finger link, finger 2 the right one.
    """

    n_arms: int

    @property
    def dim(self) -> int:
        return 30 * self.n_arms + 8

    # finger tips: per arm [rightfinger tip, leftfinger tip]
    def tip(self, side: str = "right", finger: str = "right") -> slice:
        arm = ActionLayout(self.n_arms)._arm_index(side)
        return _span(6 * arm + (0 if finger == "right" else 3), 3)

    def tips(self, side: str = "right") -> slice:
        return _span(6 * ActionLayout(self.n_arms)._arm_index(side), 6)

    @property
    def all_tips(self) -> slice:
        return slice(0, 6 * self.n_arms)

    def finger_velocity(self, side: str = "right", finger: str = "right") -> slice:
        arm = ActionLayout(self.n_arms)._arm_index(side)
        if self.n_arms == 1:
            # single arm: [right finger link, left finger link], same order as the tips
            return _span(6 + (0 if finger == "right" else 3), 3)
        # dual arm (legacy 2021 order): [right_leftfinger, right_rightfinger, left_leftfinger, left_rightfinger]
        return _span(12 + 6 * arm + (0 if finger == "left" else 3), 3)

    @property
    def _base(self) -> int:
        return 12 * self.n_arms

    @property
    def base_xy(self) -> slice:
        return _span(self._base, 2)

    @property
    def base_yaw(self) -> int:
        return self._base + 2

    @property
    def base_velocity(self) -> slice:
        return _span(self._base + 3, 2)

    @property
    def base_yaw_rate(self) -> int:
        return self._base + 5

    @property
    def n_joints(self) -> int:
        return 1 + 9 * self.n_arms

    @property
    def qpos(self) -> slice:
        return _span(self._base + 6, self.n_joints)

    @property
    def qvel(self) -> slice:
        return _span(self._base + 6 + self.n_joints, self.n_joints)

    @property
    def height(self) -> int:
        return self.qpos.start

    @property
    def height_velocity(self) -> int:
        return self.qvel.start

    def arm_qpos(self, side: str = "right") -> slice:
        return _span(self.qpos.start + 1 + 9 * ActionLayout(self.n_arms)._arm_index(side), ARM_JOINTS)

    def finger_qpos(self, side: str = "right") -> slice:
        return _span(self.arm_qpos(side).stop, FINGERS_PER_ARM)

    def arm_qvel(self, side: str = "right") -> slice:
        return _span(self.qvel.start + 1 + 9 * ActionLayout(self.n_arms)._arm_index(side), ARM_JOINTS)

    @property
    def velocity_dims(self) -> list[int]:
        """Every velocity entry: finger-tip, base and joint velocities."""
        spans = [slice(6 * self.n_arms, 12 * self.n_arms), self.base_velocity, slice(self.base_yaw_rate, self.base_yaw_rate + 1), self.qvel]
        return [i for s in spans for i in range(self.dim)[s]]


SINGLE_ARM_ACTION = ActionLayout(1)
DUAL_ARM_ACTION = ActionLayout(2)
SINGLE_ARM_AGENT = AgentLayout(1)
DUAL_ARM_AGENT = AgentLayout(2)
