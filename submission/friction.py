"""The 2021 robot's joint friction, and the action that overcomes it: for every policy that drives that robot.

PhysX's joint friction (coefficient 0.1) is proportional to the load a joint carries, and with gravity on the
robot (as in 2021) the base and lift joints carry its weight and the arm joints the arm's. A velocity command below
these speeds does not move the joint at all; above them the joint runs this much slower than commanded. Measured
at the start pose (benchmarks/joint_friction.py; docs/spec_2021.md §2.3).
"""
from __future__ import annotations

import math

import numpy as np

from spec2021 import ARM_JOINT_SPEED, ARM_SIDES, BASE_LINEAR_SPEED, BASE_YAW_RATE, HEIGHT_SPEED, ActionLayout

from .kinematics import world_to_ego

BASE_FRICTION = {1: (0.041, 0.041, 0.040), 2: (0.065, 0.056, 0.055)}  # per arm count: world x and y (m/s), yaw (rad/s), lift (m/s)
ARM_FRICTION = np.array([0.22, 0.19, 0.13, 0.10, 0.065, 0.03, 0.013])  # rad/s, joints 1-7
FRICTION_SOFT_LINEAR = 0.005  # m/s: commands this small get part of the compensation (no jump at zero)
FRICTION_SOFT_ANGULAR = 0.01  # rad/s

# The `arm_dynamics` of the simulated robot without joint friction (mani-skill 3.0.1's arm, gravity off on the
# robot; maniskill2021.robots.agents.ARM_DYNAMICS). Learned members record the robot their demos came from; those of
# this one learned commands that assume no friction.
FRICTIONLESS_ROBOT = "mani_skill3"


def with_friction(command, friction, soft: float):
    """The command plus the friction it has to overcome, smoothly signed (zero stays zero)."""
    return command + friction * np.tanh(np.asarray(command) / soft)


def compensate_friction(yaw: float, layout: ActionLayout, action: np.ndarray) -> np.ndarray:
    """A normalized action whose base, lift and arm velocity commands are raised by the joints' friction, so that
    the joints run at the commanded speeds (`yaw`: the base's, since the base joints are world x and y). The
    fingers (force-like) are left as they are. Not clipped."""
    out = np.array(action, dtype=np.float64)
    xy_friction, yaw_friction, lift_friction = BASE_FRICTION[layout.n_arms]
    forward, left = out[layout.base_forward] * BASE_LINEAR_SPEED, out[layout.base_left] * BASE_LINEAR_SPEED
    c, s = math.cos(yaw), math.sin(yaw)
    world = with_friction(np.array([c * forward - s * left, s * forward + c * left]), xy_friction, FRICTION_SOFT_LINEAR)
    out[layout.base_forward], out[layout.base_left] = np.array(world_to_ego(world, yaw)) / BASE_LINEAR_SPEED
    out[layout.base_yaw] = with_friction(out[layout.base_yaw] * BASE_YAW_RATE, yaw_friction, FRICTION_SOFT_ANGULAR) / BASE_YAW_RATE
    out[layout.height] = with_friction(out[layout.height] * HEIGHT_SPEED, lift_friction, FRICTION_SOFT_LINEAR) / HEIGHT_SPEED
    for side in ARM_SIDES[: layout.n_arms]:
        arm = layout.arm(side)
        out[arm] = with_friction(out[arm] * ARM_JOINT_SPEED, ARM_FRICTION, FRICTION_SOFT_ANGULAR) / ARM_JOINT_SPEED
    return out
