"""Forward kinematics and Jacobians of the 2021 mobile Panda, from the agent vector alone.

The 2021 kit recovered the hand pose from obs['agent'] with FK (utils/ee.py); we do the same with the chain
constants of the URDF (docs/spec_2021.md §2.1), in plain numpy, so a policy can steer its fingertips in Cartesian space.
"""
from __future__ import annotations

import math

import numpy as np

from spec2021 import ARM_JOINTS, ARM_SIDES, AgentLayout

BODY_Z = 0.1315  # waist joint above the lift
SHOULDER = {"right": ((0.08083, -0.3012, 0.2885), (1.57079, 0.0, 0.0)),
            "left": ((0.08083, 0.3012, 0.2885), (-1.57079, 0.0, 0.0))}
HALF_PI = math.pi / 2
# (xyz, rpy) of panda joints 2..7 relative to the previous link; every revolute axis is the local z.
PANDA_CHAIN = (
    ((0.0, 0.0, 0.0), (-HALF_PI, 0.0, 0.0)),
    ((0.0, -0.316, 0.0), (HALF_PI, 0.0, 0.0)),
    ((0.0825, 0.0, 0.0), (HALF_PI, 0.0, 0.0)),
    ((-0.0825, 0.384, 0.0), (-HALF_PI, 0.0, 0.0)),
    ((0.0, 0.0, 0.0), (HALF_PI, 0.0, 0.0)),
    ((0.088, 0.0, 0.0), (HALF_PI, 0.0, 0.0)),
)
FLANGE_Z = 0.107
HAND_YAW = -math.pi / 4
TIP_Z = 0.0584 + 0.035  # fingertip point along the hand's approach axis


def world_to_ego(v_world: np.ndarray, yaw: float) -> tuple[float, float]:
    """A world-frame xy vector in the base's ego frame (forward, left): the 2021 base command's frame."""
    c, s = math.cos(yaw), math.sin(yaw)
    return c * v_world[0] + s * v_world[1], -s * v_world[0] + c * v_world[1]


def _rot_rpy(r: float, p: float, y: float) -> np.ndarray:
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def _tf(xyz, rpy) -> np.ndarray:
    m = np.eye(4)
    m[:3, :3] = _rot_rpy(*rpy)
    m[:3, 3] = xyz
    return m


def _rot_z(theta: float) -> np.ndarray:
    m = np.eye(4)
    c, s = math.cos(theta), math.sin(theta)
    m[:2, :2] = [[c, -s], [s, c]]
    return m


_SHOULDER_TF = {side: _tf(*SHOULDER[side]) for side in ARM_SIDES}
_CHAIN_TF = [_tf(*c) for c in PANDA_CHAIN]
_FLANGE_TF = _tf((0.0, 0.0, FLANGE_Z), (0.0, 0.0, HAND_YAW))


def base_transform(x: float, y: float, yaw: float, height: float) -> np.ndarray:
    """World pose of body_link (the torso the arms hang on)."""
    m = _rot_z(yaw)
    m[:3, 3] = (x, y, height + BODY_Z)
    return m


def hand_pose(base_tf: np.ndarray, arm_q: np.ndarray, side: str = "right") -> np.ndarray:
    """World 4x4 pose of `<side>_panda_hand` (z = approach axis, y = finger opening axis)."""
    m = base_tf @ _SHOULDER_TF[side] @ _rot_z(arm_q[0])
    for tf, q in zip(_CHAIN_TF, arm_q[1:]):
        m = m @ tf @ _rot_z(q)
    return m @ _FLANGE_TF


def tip_center(hand: np.ndarray) -> np.ndarray:
    """Midpoint between the two fingertips (independent of the opening)."""
    return hand[:3, 3] + hand[:3, 2] * TIP_Z


def agent_hand_pose(agent: np.ndarray, layout: AgentLayout, side: str = "right") -> np.ndarray:
    q = agent[layout.arm_qpos(side)].astype(np.float64)
    x, y = agent[layout.base_xy]
    return hand_pose(base_transform(x, y, agent[layout.base_yaw], agent[layout.height]), q, side)


def joint_frames(base_tf: np.ndarray, arm_q: np.ndarray, side: str = "right") -> tuple[list[np.ndarray], np.ndarray]:
    """World frames of the 7 arm joints (each rotates about its local z) and the hand frame."""
    frames = []
    m = base_tf @ _SHOULDER_TF[side]
    for i in range(ARM_JOINTS):
        if i > 0:
            m = m @ _CHAIN_TF[i - 1]
        frames.append(m)
        m = m @ _rot_z(arm_q[i])
    return frames, m @ _FLANGE_TF


def tip_and_jacobian(base_tf: np.ndarray, arm_q: np.ndarray, side: str = "right") -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Tip centre, hand rotation, and the 6x7 geometric world-frame Jacobian of [tip-centre velocity, hand
    angular velocity] with respect to the arm's joint rates."""
    frames, hand = joint_frames(base_tf, np.asarray(arm_q, dtype=np.float64), side)
    tip = tip_center(hand)
    jac = np.zeros((6, ARM_JOINTS))
    for i, frame in enumerate(frames):
        axis, origin = frame[:3, 2], frame[:3, 3]
        jac[:3, i] = np.cross(axis, tip - origin)
        jac[3:, i] = axis
    return tip, hand[:3, :3], jac


def arm_jacobian(base_tf: np.ndarray, arm_q: np.ndarray, side: str = "right") -> np.ndarray:
    """6x7 world-frame Jacobian of [tip-centre velocity, hand angular velocity] w.r.t. arm joint rates."""
    return tip_and_jacobian(base_tf, arm_q, side)[2]


def rotation_error(current: np.ndarray, target: np.ndarray) -> np.ndarray:
    """World-frame axis-angle vector rotating `current` onto `target` (both 3x3)."""
    r = target @ current.T
    angle = math.acos(max(-1.0, min(1.0, (np.trace(r) - 1) / 2)))
    if angle < 1e-9:
        return np.zeros(3)
    axis = np.array([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]])
    n = np.linalg.norm(axis)
    if n < 1e-9:  # 180 degrees: pick the axis from the symmetric part
        w, v = np.linalg.eigh((r + np.eye(3)) / 2)
        return v[:, -1] * angle
    return axis / n * angle


def dls_joint_rates(jac: np.ndarray, twist: np.ndarray, damping: float = 0.05, weights: np.ndarray | None = None) -> np.ndarray:
    """Damped least-squares joint rates that best produce `twist` (6,), optionally weighting the rows."""
    j, t = jac, twist
    if weights is not None:
        j, t = jac * weights[:, None], twist * weights
    return j.T @ np.linalg.solve(j @ j.T + damping**2 * np.eye(len(t)), t)
