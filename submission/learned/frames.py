"""Observation frames for the learned policies: each hand's frame and a target frame, from the observation alone.

Points expressed in the frame of the hand that has to reach something, or of the object it has to reach, make
"9 cm short of the handle" one fixed vector whatever the robot's or the cabinet's pose; in the world frame the
network has to learn that subtraction and rotation from the demos (Frame Mining: the end-effector and target
frames learn much faster than the world or base frame on these four tasks).

A frame is (origin (3,), rotation (3, 3)) with the frame's axes as the rotation's columns, so a world point p is
`(p - origin) @ rotation` in it. Hand frames come from forward kinematics of the agent vector (origin at the
fingertip centre); the target frame is centred on the task's target points in the 1200-point sample and takes
the robot base's axes. (All three principal axes of those points were tried: a bar handle, a round bucket or a
chair seat is symmetric about some axis, so two of its principal axes are ill-defined and turn from one step
to the next with the sampled points.)

The frame set "mix_handle_axis" keeps one principal axis, the one that is well defined: a handle clearly longer
than wide that lies horizontally turns the target frame so that the frame's z runs along the bar. A horizontal
bar then looks, from the target frame, as a vertical bar looks from the base frame, and the hand's roll seen
from the target frame (a state input of every frame) reads "across the bar" or "along it" the same way for both.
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


def target_group(xyz: np.ndarray, seg: np.ndarray, valid: np.ndarray, names: tuple[str, ...],
                 env_name: str) -> tuple[str | None, np.ndarray]:
    """(group, its points): the first non-empty group of the task's target points in a sample (spec2021
    TaskSpec.target_points: e.g. the handle, else the target link when the hand hides the handle; the ball in the
    bucket, else the bucket); (None, every valid point) when no group has enough points."""
    for group in task_spec(env_name).target_points:
        keep = valid & (~seg.any(1) if group == UNMASKED else seg[:, names.index(group)])
        if keep.sum() >= MIN_TARGET_POINTS:
            return group, xyz[keep]
    return None, xyz[valid]


ELONGATION = 2.0  # a handle this many times longer than wide (principal standard deviations) has a long axis
MIN_AXIS_POINTS = 10  # fewer handle points than this: too few for a stable axis
HORIZONTAL = np.cos(np.pi / 4)  # |axis . up| below this: the bar lies horizontally


def bar_axis(pts: np.ndarray) -> np.ndarray | None:
    """The long axis (unit, world) of a bar's points, or None when they are too few or not elongated enough
    (a knob, a bar seen end on) for the axis to hold from one sample to the next."""
    if len(pts) < MIN_AXIS_POINTS:
        return None
    centred = pts - pts.mean(0)
    variances, axes = np.linalg.eigh(centred.T @ centred / len(pts))
    if variances[-1] < ELONGATION ** 2 * max(variances[-2], 1e-12):
        return None
    return axes[:, -1]


def handle_axis_rotation(pts: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """The target frame's axes for a handle's points: for a horizontal bar, z along the bar (signed to the base's
    left, x = z x up: the base's forward for a bar across the robot's view, y = down); otherwise `reference`
    (the base's axes: a vertical bar, a knob, an edge pull seen end on)."""
    axis = bar_axis(pts)
    up = reference[:, 2]
    if axis is None or abs(axis @ up) >= HORIZONTAL:
        return reference
    axis = axis - (axis @ up) * up  # the bar's direction in the floor plane
    axis /= np.linalg.norm(axis)
    if axis @ reference[:, 1] < 0:
        axis = -axis
    x = np.cross(axis, up)
    return np.stack([x, np.cross(axis, x), axis], axis=1)


def target_frame(sample: dict, names: tuple[str, ...], env_name: str,
                 turn_with_handle: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """(origin, axes): the target points' centroid with the base's axes, or with `turn_with_handle` the axes of
    `handle_axis_rotation` whenever the points are the task's first target group (the handle)."""
    layout = agent_layout(env_name)
    reference = base_rotation(float(sample["agent"][layout.base_yaw]))
    group, pts = target_group(np.asarray(sample["xyz"], np.float64), np.asarray(sample["seg"], bool),
                              np.asarray(sample["valid"], bool), names, env_name)
    if len(pts) == 0:  # nothing seen at all: the base frame itself
        return base_frame(sample["agent"], env_name)
    if turn_with_handle and group == task_spec(env_name).target_points[0] and group != UNMASKED:
        return pts.mean(0), handle_axis_rotation(pts, reference)
    return pts.mean(0), reference


def base_frame(agent: np.ndarray, env_name: str) -> tuple[np.ndarray, np.ndarray]:
    """The mobile base's frame on the floor (x forward, y left, z up)."""
    layout = agent_layout(env_name)
    origin = np.zeros(3)
    origin[:2] = agent[layout.base_xy]
    return origin, base_rotation(float(agent[layout.base_yaw]))


# "mix": the hands and the target; "mix_handle_axis": the same with a target frame that turns with a horizontal
# bar handle (handle_axis_rotation); "base": the robot base alone
FRAME_SETS = ("mix", "mix_handle_axis", "base")
HAND_FRAME_SETS = ("mix", "mix_handle_axis")  # the frame sets that hold hand frames (first, in frame_names order)


def observation_frames(sample: dict, mask_names: tuple[str, ...], env_name: str, frame_set: str = "mix") -> np.ndarray:
    """(F, 4, 4) homogeneous frame-to-world transforms of one sample: with "mix" or "mix_handle_axis" in the order
    of `frame_names`, with "base" the one base frame."""
    if frame_set == "base":
        frames = [base_frame(sample["agent"], env_name)]
    elif frame_set in HAND_FRAME_SETS:
        n_arms = agent_layout(env_name).n_arms
        frames = [hand_frame(sample["agent"], env_name, side) for side in ARM_SIDES[:n_arms]]
        frames.append(target_frame(sample, mask_names, env_name, turn_with_handle=frame_set == "mix_handle_axis"))
    else:
        raise ValueError(f"unknown frame set {frame_set!r}; expected one of {FRAME_SETS}")
    out = np.tile(np.eye(4), (len(frames), 1, 1))
    for i, (origin, rot) in enumerate(frames):
        out[i, :3, :3], out[i, :3, 3] = rot, origin
    return out.astype(np.float32)


def to_frame(points: np.ndarray, frame: np.ndarray) -> np.ndarray:
    """World points (..., 3) in the frame given by its 4x4 frame-to-world transform."""
    return (points - frame[:3, 3]) @ frame[:3, :3]
