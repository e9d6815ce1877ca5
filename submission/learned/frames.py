"""Observation frames for the learned policies: each hand's frame and a target frame, from the observation alone.

Points expressed in the frame of the hand that has to reach something, or of the object it has to reach, make
"9 cm short of the handle" one fixed vector whatever the robot's or the cabinet's pose; in the world frame the
network has to learn that subtraction and rotation from the demos (Frame Mining: the end-effector and target
frames learn much faster than the world or base frame on these four tasks).

A frame is (origin (3,), rotation (3, 3)) with the frame's axes as the rotation's columns, so a world point p is
`(p - origin) @ rotation` in it. Hand frames come from forward kinematics of the agent vector (origin at the
fingertip centre); the target frame is centred on the task's target points in the 1200-point sample and takes
the robot base's axes. (The principal axes of those points were tried: a bar handle, a round bucket or a
chair seat is symmetric about some axis, so two of its principal axes are ill-defined and turn from one step
to the next with the sampled points.)
"""
from __future__ import annotations

import numpy as np

from spec2021 import ARM_SIDES, UNMASKED, agent_layout, task_spec

from .. import kinematics as kin

MIN_TARGET_POINTS = 3


def frame_names(env_name: str) -> tuple[str, ...]:
    """The frames a task's policy sees: one per hand, then the target."""
    n_arms = agent_layout(env_name).n_arms
    return tuple(f"hand_{side}" for side in ARM_SIDES[:n_arms]) + ("target",)


def base_rotation(yaw: float) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def hand_frame(agent: np.ndarray, env_name: str, side: str) -> tuple[np.ndarray, np.ndarray]:
    layout = agent_layout(env_name)
    hand = kin.agent_hand_pose(np.asarray(agent, np.float64), layout, side)
    return kin.tip_center(hand), hand[:3, :3]


def target_points(xyz: np.ndarray, seg: np.ndarray, valid: np.ndarray, names: tuple[str, ...], env_name: str) -> np.ndarray:
    """The first non-empty group of the task's target points in a sample (spec2021 TaskSpec.target_points: e.g. the
    handle, else the target link when the hand hides the handle; the ball in the bucket, else the bucket)."""
    for group in task_spec(env_name).target_points:
        keep = valid & (~seg.any(1) if group == UNMASKED else seg[:, names.index(group)])
        if keep.sum() >= MIN_TARGET_POINTS:
            return xyz[keep]
    return xyz[valid]


def target_frame(sample: dict, names: tuple[str, ...], env_name: str) -> tuple[np.ndarray, np.ndarray]:
    layout = agent_layout(env_name)
    reference = base_rotation(float(sample["agent"][layout.base_yaw]))
    pts = target_points(np.asarray(sample["xyz"], np.float64), np.asarray(sample["seg"], bool),
                        np.asarray(sample["valid"], bool), names, env_name)
    if len(pts) == 0:  # nothing seen at all: the base frame itself
        return base_frame(sample["agent"], env_name)
    return pts.mean(0), reference


def base_frame(agent: np.ndarray, env_name: str) -> tuple[np.ndarray, np.ndarray]:
    """The mobile base's frame on the floor (x forward, y left, z up)."""
    layout = agent_layout(env_name)
    origin = np.zeros(3)
    origin[:2] = agent[layout.base_xy]
    return origin, base_rotation(float(agent[layout.base_yaw]))


FRAME_SETS = ("mix", "base")  # "mix": the hands and the target; "base": the robot base alone


def observation_frames(sample: dict, mask_names: tuple[str, ...], env_name: str, frame_set: str = "mix") -> np.ndarray:
    """(F, 4, 4) homogeneous frame-to-world transforms of one sample: with "mix" in the order of `frame_names`,
    with "base" the one base frame."""
    if frame_set == "base":
        frames = [base_frame(sample["agent"], env_name)]
    elif frame_set == "mix":
        n_arms = agent_layout(env_name).n_arms
        frames = [hand_frame(sample["agent"], env_name, side) for side in ARM_SIDES[:n_arms]]
        frames.append(target_frame(sample, mask_names, env_name))
    else:
        raise ValueError(f"unknown frame set {frame_set!r}; expected one of {FRAME_SETS}")
    out = np.tile(np.eye(4), (len(frames), 1, 1))
    for i, (origin, rot) in enumerate(frames):
        out[i, :3, :3], out[i, :3, 3] = rot, origin
    return out.astype(np.float32)


def to_frame(points: np.ndarray, frame: np.ndarray) -> np.ndarray:
    """World points (..., 3) in the frame given by its 4x4 frame-to-world transform."""
    return (points - frame[:3, 3]) @ frame[:3, :3]
