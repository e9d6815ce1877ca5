"""The 2021 robot's joint friction and the action that overcomes it, and which policies get it: the HRM always,
learned members only when their demos came from the robot without friction."""
import json
import shutil

import h5py
import numpy as np
import pytest
from test_learned import write_synthetic_demos

from maniskill2021.robots.agents import ARM_DYNAMICS, DEFAULT_ARM_DYNAMICS
from spec2021 import DUAL_ARM_ACTION, SINGLE_ARM_ACTION, agent_layout
from submission import friction
from submission.learned.checkpoints import WEIGHTS_DIR, WeightsError
from submission.learned.ensemble import EnsemblePolicy, demo_robot
from submission.learned.probe import probe_observation


def test_compensation_raises_commands_by_the_joint_friction_and_keeps_zero():
    layout = SINGLE_ARM_ACTION
    action = layout.zeros(-1.0)
    assert np.array_equal(friction.compensate_friction(np.pi / 2, layout, action), action)  # still stays still
    action[layout.base_forward] = 0.2  # 0.1 m/s forward, i.e. world +y at this yaw
    action[layout.arm()] = 0.1
    out = friction.compensate_friction(np.pi / 2, layout, action)
    x_friction, _, _ = friction.BASE_FRICTION[1]
    # the base's joints are world x and y: at yaw pi/2 all of it goes to the y joint, none to x (no sideways drift)
    assert out[layout.base_forward] * 0.5 == pytest.approx(0.1 + x_friction, rel=1e-3)
    assert out[layout.base_left] == pytest.approx(0.0, abs=1e-6)
    assert np.allclose(out[layout.arm()] * 3.14, 0.314 + friction.ARM_FRICTION, rtol=1e-3)
    assert np.array_equal(out[layout.finger_dims], action[layout.finger_dims])  # fingers are force-like: untouched
    # a command far below the friction is raised smoothly, not to the full friction (no jump at zero)
    action[:] = 0.0
    action[layout.height] = 1e-4
    assert 0.0 < friction.compensate_friction(0.0, layout, action)[layout.height] * 0.5 < 0.5 * friction.BASE_FRICTION[1][2]


def test_compensation_covers_both_arms_of_the_dual_arm_robot():
    layout = DUAL_ARM_ACTION
    action = layout.zeros()
    action[layout.arm("left")] = -0.1
    action[layout.arm("right")] = 0.1
    out = friction.compensate_friction(0.0, layout, action)
    assert np.allclose(out[layout.arm("right")] * 3.14, 0.314 + friction.ARM_FRICTION, rtol=1e-3)
    assert np.allclose(out[layout.arm("left")] * 3.14, -0.314 - friction.ARM_FRICTION, rtol=1e-3)


def test_the_frictionless_robot_is_a_robot_the_kit_simulates_and_not_its_default():
    assert friction.FRICTIONLESS_ROBOT in ARM_DYNAMICS and friction.FRICTIONLESS_ROBOT != DEFAULT_ARM_DYNAMICS


def test_demo_robot_of_members_defaults_to_the_frictionless_robot_and_refuses_a_mix():
    assert demo_robot([{"file": "a.pt"}]) == friction.FRICTIONLESS_ROBOT  # trained before the kit recorded it
    assert demo_robot([{"file": "a.pt", "demo_arm_dynamics": "2021"}] * 2) == "2021"
    with pytest.raises(WeightsError, match="different robots.*a.pt.*b.pt"):
        demo_robot([{"file": "a.pt", "demo_arm_dynamics": "2021"}, {"file": "b.pt"}])


def _weights_with_demo_robot(tmp_path, robot):
    weights = tmp_path / "weights"
    shutil.copytree(WEIGHTS_DIR, weights, ignore=lambda d, names: [n for n in names if n.endswith(".pt") and "drawer" not in n])
    manifest = json.loads((weights / "manifest.json").read_text())
    manifest["members"] = [dict(m, demo_arm_dynamics=robot) for m in manifest["members"] if m["task"] == "OpenCabinetDrawer"]
    (weights / "manifest.json").write_text(json.dumps(manifest))
    return weights


@pytest.mark.parametrize("robot", ["mani_skill3", "2021"])
def test_learned_members_get_the_friction_only_when_their_demos_had_none(tmp_path, robot):
    env = "OpenCabinetDrawer-v0"
    weights = _weights_with_demo_robot(tmp_path, robot)
    policy, twin = EnsemblePolicy(env, weights_dir=weights), EnsemblePolicy(env, weights_dir=weights)  # same members, own state
    for step in range(2):
        obs = probe_observation("OpenCabinetDrawer", step)
        learned = twin.members_action(obs)
        acted = policy.act(obs)
        yaw = float(obs["agent"][agent_layout("OpenCabinetDrawer").base_yaw])
        expected = np.clip(friction.compensate_friction(yaw, SINGLE_ARM_ACTION, learned), -1, 1) if robot == "mani_skill3" else learned
        np.testing.assert_allclose(acted, expected, atol=1e-6)
    if robot == "mani_skill3":
        assert not np.allclose(acted, learned)  # the compensation did change the commands


def test_training_data_records_its_robot_and_refuses_a_mix(tmp_path):
    from submission.learned.training import load_samples

    a, b = tmp_path / "a.h5", tmp_path / "b.h5"
    write_synthetic_demos(a)
    write_synthetic_demos(b)
    assert load_samples(a).arm_dynamics == friction.FRICTIONLESS_ROBOT  # files made before the attribute existed
    for path in (a, b):
        with h5py.File(path, "a") as f:
            f.attrs["arm_dynamics"] = "2021"
    assert load_samples([a, b]).arm_dynamics == "2021"
    with h5py.File(b, "a") as f:
        f.attrs["arm_dynamics"] = "mani_skill3"
    with pytest.raises(ValueError, match="different robots"):
        load_samples([a, b])
