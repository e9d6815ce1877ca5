"""The 2021 layouts are the contract with every 2021 controller: check them against the documented indices."""
import numpy as np
import pytest

from spec2021 import (
    DUAL_ARM_ACTION,
    DUAL_ARM_AGENT,
    SINGLE_ARM_ACTION,
    SINGLE_ARM_AGENT,
    action_layout,
    agent_layout,
    task_name,
)


def test_single_arm_indices_match_2021_docs():
    a, g = SINGLE_ARM_ACTION, SINGLE_ARM_AGENT
    assert a.dim == 13 and g.dim == 38
    assert (a.base_forward, a.base_left, a.base_yaw, a.height) == (0, 1, 2, 3)
    assert a.arm() == slice(4, 11) and a.fingers() == slice(11, 13)
    assert g.tip("right", "right") == slice(0, 3) and g.tip("right", "left") == slice(3, 6)
    assert g.finger_velocity("right", "right") == slice(6, 9) and g.finger_velocity("right", "left") == slice(9, 12)
    assert g.base_xy == slice(12, 14) and g.base_yaw == 14 and g.base_velocity == slice(15, 17) and g.base_yaw_rate == 17
    assert g.qpos == slice(18, 28) and g.qvel == slice(28, 38) and g.height == 18
    assert g.arm_qpos() == slice(19, 26) and g.finger_qpos() == slice(26, 28)


def test_dual_arm_indices_match_2021_docs():
    a, g = DUAL_ARM_ACTION, DUAL_ARM_AGENT
    assert a.dim == 22 and g.dim == 68
    assert a.arm("left") == slice(13, 20) and a.fingers("left") == slice(20, 22)
    assert g.tips("left") == slice(6, 12)
    # legacy order [right_leftfinger, right_rightfinger, left_leftfinger, left_rightfinger]
    assert g.finger_velocity("right", "left") == slice(12, 15)
    assert g.finger_velocity("right", "right") == slice(15, 18)
    assert g.finger_velocity("left", "left") == slice(18, 21)
    assert g.finger_velocity("left", "right") == slice(21, 24)
    assert g.base_xy == slice(24, 26) and g.base_yaw == 26 and g.base_yaw_rate == 29
    assert g.qpos == slice(30, 49) and g.qvel == slice(49, 68) and g.height_velocity == 49
    assert g.arm_qpos("left") == slice(40, 47)


def test_action_scale_and_fingers():
    high = DUAL_ARM_ACTION.high
    assert np.allclose(high[[0, 1, 3]], 0.5) and np.isclose(high[2], 3.14)
    assert np.allclose(high[4:11], 3.14) and np.allclose(high[[11, 12, 20, 21]], 100.0)
    assert DUAL_ARM_ACTION.finger_dims == [11, 12, 20, 21]
    assert SINGLE_ARM_ACTION.zeros(fingers=1.0)[11:13].tolist() == [1.0, 1.0]


def test_task_names():
    assert task_name("PushChair-v0") == "PushChair"
    assert action_layout("MoveBucket-v0").dim == 22 and agent_layout("OpenCabinetDoor-v0").dim == 38
    with pytest.raises(ValueError, match="unknown task"):
        task_name("OpenCabinetWindow-v0")
    with pytest.raises(ValueError, match="arm side"):
        SINGLE_ARM_ACTION.arm("left")
