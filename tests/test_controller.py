import math

import numpy as np
import pytest

from maniskill2021.robots.controller import controlled_joint_names, ego_to_world, lpf_alpha
from maniskill2021.wrappers import validate_action


def test_lpf_alpha_is_2021_value():
    assert lpf_alpha() == pytest.approx(0.81597, abs=1e-4)


def test_ego_to_world_rotates_by_yaw():
    assert np.allclose(ego_to_world(1.0, 0.0, math.pi / 2), (0.0, 1.0), atol=1e-12)
    assert np.allclose(ego_to_world(0.0, 1.0, math.pi / 2), (-1.0, 0.0), atol=1e-12)


def test_joint_order_is_2021_action_order():
    names = controlled_joint_names(2)
    assert len(names) == 22 and names[:4] == ["root_x_axis_joint", "root_y_axis_joint", "root_z_rotation_joint", "linear_actuator_height"]
    assert names[11:13] == ["right_panda_finger_joint1", "right_panda_finger_joint2"]
    assert names[13] == "left_panda_joint1" and names[21] == "left_panda_finger_joint2"


@pytest.mark.parametrize("bad, match", [
    (np.zeros(12), r"shape \(13,\)"),
    (np.zeros((1, 13)), r"shape \(13,\)"),
    (np.full(13, np.nan), "NaN"),
    (np.r_[np.zeros(12), np.inf], "NaN or inf at indices \\[12\\]"),
    ("forward", "numeric"),
])
def test_bad_actions_are_rejected_with_a_clear_message(bad, match):
    with pytest.raises(ValueError, match=match):
        validate_action(bad, 13)


def test_good_action_passes_through_as_float32():
    a = validate_action([0.0] * 13, 13)
    assert a.dtype == np.float32 and a.shape == (13,)
