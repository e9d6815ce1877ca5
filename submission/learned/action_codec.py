"""What the learned policies predict, and how it becomes a 2021 action.

A policy predicts, for each of the next `chunk` steps, a "plan" row: the base command (4, as the 2021 action),
each arm's command, and one open/close logit per arm. The arm command is either the 7 joint velocities of the
2021 action ("joint") or the fingertip twist (linear and angular velocity, 6) that the HRM itself servos in
("cartesian"), expressed in the frame of that hand or of the base at the time of the prediction and mapped to
joint velocities at execution through the arm's Jacobian, the same damped least-squares map the HRM uses.

Predicted chunks overlap: each step's command is the weighted mean of every prediction made for it, the oldest
weighted most, exp(-m i) (temporal ensembling, ACT). Fingers are binary: the averaged open probability decides.
"""
from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from spec2021 import ARM_JOINT_SPEED, ARM_JOINTS, ARM_SIDES, FINGER_CLOSE, FINGER_OPEN, action_layout, agent_layout

from .. import kinematics as kin
from .frames import base_rotation

ARM_SPACES = ("joint", "cartesian")
TWIST_FRAMES = ("hand", "base")
TWIST_DIM = 6
BASE_DIMS = 4  # forward, left, yaw rate, lift: the first four entries of every 2021 action
# damping of the twist -> joint-rate map: the HRM's own value, so a demo's twist maps back to its joint rates
DLS_DAMPING = 0.05
ENSEMBLE_DECAY = 0.01  # m of the exp(-m i) weights (ACT's value)


@dataclass(frozen=True)
class PlanSpace:
    env_name: str
    arm_space: str = "cartesian"
    twist_frame: str = "hand"

    def __post_init__(self):
        if self.arm_space not in ARM_SPACES:
            raise ValueError(f"unknown arm space {self.arm_space!r}; expected one of {ARM_SPACES}")
        if self.twist_frame not in TWIST_FRAMES:
            raise ValueError(f"unknown twist frame {self.twist_frame!r}; expected one of {TWIST_FRAMES}")

    @property
    def sides(self) -> tuple[str, ...]:
        return ARM_SIDES[: agent_layout(self.env_name).n_arms]

    @property
    def arm_dim(self) -> int:
        return TWIST_DIM if self.arm_space == "cartesian" else ARM_JOINTS

    @property
    def continuous_dim(self) -> int:
        return BASE_DIMS + len(self.sides) * self.arm_dim

    @property
    def finger_dim(self) -> int:
        return len(self.sides)

    def arm_slice(self, side: str) -> slice:
        start = BASE_DIMS + self.sides.index(side) * self.arm_dim
        return slice(start, start + self.arm_dim)

    # ---- labels (training) ----
    def world_plan(self, agent: np.ndarray, action: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(continuous (C,), fingers open (n_arms,) in {0, 1}) of one 2021 action; twists in the world frame."""
        layout, alayout = action_layout(self.env_name), agent_layout(self.env_name)
        cont = np.zeros(self.continuous_dim)
        cont[:BASE_DIMS] = action[:BASE_DIMS]
        base_tf = kin.base_transform(*agent[alayout.base_xy], agent[alayout.base_yaw], agent[alayout.height])
        for side in self.sides:
            qdot_normalized = np.asarray(action[layout.arm(side)], np.float64)
            if self.arm_space == "joint":
                cont[self.arm_slice(side)] = qdot_normalized
            else:
                jac = kin.arm_jacobian(base_tf, agent[alayout.arm_qpos(side)].astype(np.float64), side)
                cont[self.arm_slice(side)] = jac @ (qdot_normalized * ARM_JOINT_SPEED)
        fingers = np.array([float(np.mean(action[layout.fingers(side)]) > 0) for side in self.sides])
        return cont, fingers

    def twist_rotations(self, agent: np.ndarray) -> dict[str, np.ndarray]:
        """Per arm, the rotation whose frame the arm's twist is expressed in at this step."""
        alayout = agent_layout(self.env_name)
        if self.twist_frame == "base":
            rot = base_rotation(float(agent[alayout.base_yaw]))
            return {side: rot for side in self.sides}
        return {side: kin.agent_hand_pose(np.asarray(agent, np.float64), alayout, side)[:3, :3] for side in self.sides}

    def express(self, cont: np.ndarray, rotations: dict[str, np.ndarray], to_world: bool = False) -> np.ndarray:
        """Rotate the twists of plan rows (..., C) from the world into the given frames (or back)."""
        if self.arm_space == "joint":
            return cont
        out = np.array(cont, dtype=np.float64, copy=True)
        for side, rot in rotations.items():
            s = self.arm_slice(side)
            twist = out[..., s].reshape(*out.shape[:-1], 2, 3)
            twist = twist @ rot.T if to_world else twist @ rot
            out[..., s] = twist.reshape(*out.shape[:-1], TWIST_DIM)
        return out

    # ---- execution ----
    def action(self, agent: np.ndarray, cont_world: np.ndarray, open_probability: np.ndarray) -> np.ndarray:
        """The 2021 action (float32, in [-1, 1]) that executes one plan row at the current agent state."""
        layout, alayout = action_layout(self.env_name), agent_layout(self.env_name)
        a = np.zeros(layout.dim)
        a[:BASE_DIMS] = cont_world[:BASE_DIMS]
        base_tf = kin.base_transform(*agent[alayout.base_xy], agent[alayout.base_yaw], agent[alayout.height])
        for i, side in enumerate(self.sides):
            arm = np.asarray(cont_world[self.arm_slice(side)], np.float64)
            if self.arm_space == "cartesian":
                jac = kin.arm_jacobian(base_tf, agent[alayout.arm_qpos(side)].astype(np.float64), side)
                arm = kin.dls_joint_rates(jac, arm, damping=DLS_DAMPING) / ARM_JOINT_SPEED
            a[layout.arm(side)] = arm
            a[layout.fingers(side)] = FINGER_OPEN if open_probability[i] > 0.5 else FINGER_CLOSE
        return np.clip(a, -1.0, 1.0).astype(np.float32)


def chunk_rows(episode: np.ndarray, t: np.ndarray, chunk: int) -> np.ndarray:
    """(M, chunk) row indices of the next `chunk` steps of each row's episode; -1 past the episode's end."""
    out = np.full((len(episode), chunk), -1, dtype=np.int64)
    for e in np.unique(episode):
        rows = np.flatnonzero(episode == e)
        rows = rows[np.argsort(t[rows])]
        for i in range(chunk):
            out[rows[: len(rows) - i], i] = rows[i:]
    return out


def switch_weights(fingers: np.ndarray, rows: np.ndarray, weight: float) -> np.ndarray:
    """(M, chunk, n_arms) loss weights of the finger labels: `weight` where the command changes from the step
    before (the expert waits, then closes on one step that looks like the waiting ones), 1 elsewhere."""
    prev = np.where(rows > 0, rows - 1, rows)
    changed = fingers[np.maximum(rows, 0)] != fingers[np.maximum(prev, 0)]
    return np.where(changed, weight, 1.0)


class TemporalEnsemble:
    """Overlapping chunk predictions -> the current step's plan row (world frame) and open probabilities."""

    def __init__(self, chunk: int, decay: float = ENSEMBLE_DECAY):
        self.chunk, self.decay = chunk, decay
        self.predictions: deque = deque(maxlen=chunk)  # (continuous (chunk, C), open probability (chunk, n)), oldest first

    def reset(self) -> None:
        self.predictions.clear()

    def add(self, continuous: np.ndarray, open_probability: np.ndarray) -> None:
        self.predictions.append((np.asarray(continuous), np.asarray(open_probability)))

    def current(self) -> tuple[np.ndarray, np.ndarray]:
        """Weighted mean over the predictions for this step; the k-th newest of n predicted it k-1 steps ahead."""
        n = len(self.predictions)
        if n == 0:
            raise RuntimeError("no prediction yet for this step")
        ahead = [n - 1 - i for i in range(n)]  # the oldest made its prediction n-1 steps ago
        weights = np.exp(-self.decay * np.arange(n))  # w_0 (the oldest) largest
        weights /= weights.sum()
        cont = sum(w * c[k] for w, (c, _), k in zip(weights, self.predictions, ahead))
        prob = sum(w * p[k] for w, (_, p), k in zip(weights, self.predictions, ahead))
        return cont, prob
