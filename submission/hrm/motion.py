"""The HRM's motion library: angles and rotations, base, lift and arm commands, shared by every plan.

Every command writes normalized 2021 action entries (`spec2021` layouts and speed limits) into an action
vector and returns the error it servoes on, so that a sub-task composes a step from several of them.
"""
from __future__ import annotations

import math
from typing import Optional

import numpy as np

from spec2021 import ARM_JOINT_SPEED, BASE_LINEAR_SPEED, BASE_YAW_RATE, HEIGHT_SPEED, ActionLayout

from .. import kinematics as kin
from ..kinematics import world_to_ego
from ..observation import Observation


def wrap_angle(angle: float) -> float:
    """Into [-pi, pi)."""
    return (angle + math.pi) % (2 * math.pi) - math.pi


def rot_z(angle: float) -> np.ndarray:
    """3x3 rotation about the world z axis."""
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rot_2d(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s], [s, c]])


def signed_angle(from_vector: np.ndarray, to_vector: np.ndarray) -> float:
    """Angle from one 2-D vector to another (counter-clockwise positive)."""
    return math.atan2(from_vector[0] * to_vector[1] - from_vector[1] * to_vector[0],
                      from_vector[0] * to_vector[0] + from_vector[1] * to_vector[1])


def unit_2d(velocity: np.ndarray) -> np.ndarray:
    """v / |v|; +x for a zero vector."""
    norm = float(np.linalg.norm(velocity))
    return velocity / norm if norm > 1e-9 else np.array([1.0, 0.0])


def ego_base_action(layout: ActionLayout, action: np.ndarray, forward: float, left: float, yaw_rate: float,
                    limit: float = 1.0) -> None:
    """Ego-centric base velocity (m/s) and yaw rate (rad/s) into the normalized base entries."""
    action[layout.base_forward] = np.clip(forward / BASE_LINEAR_SPEED, -limit, limit)
    action[layout.base_left] = np.clip(left / BASE_LINEAR_SPEED, -limit, limit)
    action[layout.base_yaw] = np.clip(yaw_rate / BASE_YAW_RATE, -1.0, 1.0)


def world_base_action(obs: Observation, layout: ActionLayout, action: np.ndarray, v_world: np.ndarray,
                      yaw_rate: float, limit: float = 1.0) -> None:
    """World-frame base velocity (m/s) and yaw rate (rad/s) into the normalized ego-centric base entries."""
    forward, left = world_to_ego(v_world, obs.yaw)
    ego_base_action(layout, action, forward, left, yaw_rate, limit)


def base_servo(obs: Observation, layout: ActionLayout, action: np.ndarray, target_xy, target_yaw: float,
               gain: float = 3.0, yaw_gain: float = 3.0, limit: float = 1.0, feed_forward_xy=None) -> tuple[float, float]:
    """P control of the base pose toward (target_xy, target_yaw); returns (xy error, yaw error)."""
    error = np.asarray(target_xy, dtype=np.float64) - obs.base_xy
    velocity = gain * error
    if feed_forward_xy is not None:
        velocity = velocity + np.asarray(feed_forward_xy)
    yaw_error = wrap_angle(target_yaw - obs.yaw)
    world_base_action(obs, layout, action, velocity, yaw_gain * yaw_error, limit)
    return float(np.linalg.norm(error)), float(yaw_error)


def lift_servo(obs: Observation, layout: ActionLayout, action: np.ndarray, target: float, gain: float = 4.0,
               max_speed: float = HEIGHT_SPEED, lift_range: Optional[tuple[float, float]] = None) -> float:
    """P control of the lift height (m), the rate clipped to max_speed (m/s); returns the height error."""
    if lift_range is not None:
        target = float(np.clip(target, *lift_range))
    error = target - obs.height
    action[layout.height] = np.clip(np.clip(gain * error, -max_speed, max_speed) / HEIGHT_SPEED, -1.0, 1.0)
    return float(error)


def joint_servo(layout: ActionLayout, action: np.ndarray, side: str, q: np.ndarray, q_target: np.ndarray,
                gain: float, max_rate: float) -> None:
    """P control of one arm's joint angles, rates clipped to max_rate (rad/s)."""
    action[layout.arm(side)] = np.clip(gain * (np.asarray(q_target) - q), -max_rate, max_rate) / ARM_JOINT_SPEED


def cartesian_arm_action(obs: Observation, layout: ActionLayout, side: str, target_pos: np.ndarray,
                         target_rot: Optional[np.ndarray] = None, max_speed: float = 0.5, gain: float = 4.0,
                         rot_gain: float = 2.0, rot_weight: float = 0.3) -> tuple[np.ndarray, float]:
    """Arm joint-velocity action steering the fingertip centre (and optionally the hand frame) to a target.

    Returns (action for the arm's 7 dims in [-1, 1], position error in metres). Uses FK from the agent
    vector and a damped least-squares step on the 6x7 Jacobian; the base is assumed still.
    """
    base_tf = obs.base_transform()
    q = obs.arm_qpos(side)
    tip, hand_rot, jac = kin.tip_and_jacobian(base_tf, q, side)
    pos_err = np.asarray(target_pos, dtype=np.float64) - tip
    velocity = gain * pos_err
    speed = np.linalg.norm(velocity)
    if speed > max_speed:
        velocity *= max_speed / speed
    twist = np.zeros(6)
    twist[:3] = velocity
    weights = np.ones(6)
    if target_rot is None:
        weights[3:] = 0.0
    else:
        twist[3:] = rot_gain * kin.rotation_error(hand_rot, target_rot)
        weights[3:] = rot_weight
    qdot = kin.dls_joint_rates(jac, twist, weights=weights)
    return np.clip(qdot / ARM_JOINT_SPEED, -1.0, 1.0), float(np.linalg.norm(pos_err))


def arm_servo(obs: Observation, layout: ActionLayout, action: np.ndarray, side: str, target_pos, target_rot=None,
              **gains) -> float:
    """Write the Cartesian fingertip servo of one arm into `a`; returns the position error."""
    arm, error = cartesian_arm_action(obs, layout, side, np.asarray(target_pos, dtype=np.float64), target_rot, **gains)
    action[layout.arm(side)] = arm
    return error


def hand_rotation_error(obs: Observation, side: str, rot: np.ndarray) -> float:
    """Angle (rad) between the hand's current orientation and `rot`."""
    relative = rot @ obs.hand_pose(side)[:3, :3].T
    return float(math.acos(max(-1.0, min(1.0, (np.trace(relative) - 1) / 2))))
