"""The door plan's opening modes on behaviour: which mode an attempt uses (from the handle's geometry and from what
failed), what the robot then does to the leaf, and a simulated door no grip can open, opened by the edge hook."""
import copy
import json

import numpy as np
import pytest

from spec2021 import SINGLE_ARM_ACTION as ACTION
from spec2021 import SINGLE_ARM_AGENT as AGENT
from submission import kinematics as kin
from submission.hrm import cabinet as cab
from submission.hrm import cabinet_tuning as tuning
from submission.hrm.cabinet_door import SweepLeaf
from submission.observation import Observation

FACE_X = -0.30  # the leaf's face, facing the robot (-x); the leaf spans y in LEAF_Y, z in LEAF_Z
LEAF_Y, LEAF_Z = (-0.35, 0.35), (0.45, 0.95)


def leaf_points(n=40) -> np.ndarray:
    y, z = np.meshgrid(np.linspace(*LEAF_Y, n), np.linspace(*LEAF_Z, n))
    return np.column_stack([np.full(y.size, FACE_X), y.ravel(), z.ravel()])


def strip_points(width: float, standoff: float, center_y: float, n=30) -> np.ndarray:
    """The front (seen) face of a vertical strip handle `width` across, `standoff` proud of the leaf."""
    y, z = np.meshgrid(np.linspace(center_y - width / 2, center_y + width / 2, n), np.linspace(0.55, 0.85, n))
    return np.column_stack([np.full(y.size, FACE_X - standoff), y.ravel(), z.ravel()])


def door_obs(handle: np.ndarray, fingers=(0.04, 0.04), q=(0, 0, 0, -1.5, 0, 3, 0.78)) -> Observation:
    """A door seen from a robot standing in front of it (base at (-1.6, 0), facing +x)."""
    agent = np.zeros(38)
    agent[AGENT.base_xy] = (-1.6, 0.0)
    agent[AGENT.arm_qpos("right")] = q
    agent[AGENT.finger_qpos("right")] = fingers
    tip = kin.tip_center(kin.agent_hand_pose(agent, AGENT))
    agent[AGENT.tips("right")] = np.r_[tip, tip]
    leaf = leaf_points()
    xyz = np.vstack([leaf, handle]).astype(np.float32)
    seg = np.zeros((len(xyz), 3), dtype=bool)
    seg[:, 1] = True  # the target link (the leaf with its handle)
    seg[len(leaf):, 0] = True  # its handle
    obs = Observation.__new__(Observation)
    obs.task, obs.layout, obs.agent = "OpenCabinetDoor", AGENT, agent
    obs.xyz, obs.rgb, obs.seg = xyz, np.zeros_like(xyz), seg
    obs.mask_names, obs._hands = ("handle", "target_link", "robot"), {}
    return obs


def run_to(plan, subtask: str, obs_of, steps: int = 80):
    for step in range(steps):
        plan.act(obs_of(step))
        if plan.current == subtask:
            return
    raise AssertionError(f"never reached {subtask}: at {plan.current}")


def test_a_handle_wider_than_the_open_hand_is_hooked_from_the_first_attempt():
    wide = door_obs(strip_points(0.09, 0.005, center_y=-0.25))  # 9 cm across: the hand opens to 8
    plan = cab.make_door_plan()
    plan.act(wide)
    memory = plan.memory
    assert memory.opening_mode() == "edge hook" and memory.attempts == []
    # the closed fingers go in beside the strip, on its free-edge side (-y: the hinge is at +y), pressing toward
    # the hinge, near the leaf's face
    assert memory.door.hinge[1] > 0.3 and memory.hook[1] > 0.99
    assert memory.grasp[1] < -0.25 - 0.045 - 0.02
    assert FACE_X - 0.005 < memory.grasp[0] < FACE_X + 0.012
    action = plan.act(wide)
    assert np.all(action[ACTION.fingers("right")] < 0)  # fingers closed, as one slab


def lever_points(length: float, height: float, standoff: float, hub_y: float, n=30) -> np.ndarray:
    """The seen front of a horizontal lever `height` tall, `standoff` proud, running from its hub at `hub_y`
    toward the free edge (-y) for `length`, and the round rose it stands on."""
    y, z = np.meshgrid(np.linspace(hub_y - length, hub_y, n), np.linspace(0.7 - height / 2, 0.7 + height / 2, n))
    arm = np.column_stack([np.full(y.size, FACE_X - standoff), y.ravel(), z.ravel()])
    a, r = np.meshgrid(np.linspace(0, 2 * np.pi, n), np.linspace(0.0, 0.04, 8))
    rose = np.column_stack([np.full(a.size, FACE_X - 0.01), hub_y + (r * np.cos(a)).ravel(), 0.7 + (r * np.sin(a)).ravel()])
    return np.vstack([arm, rose])


def test_a_lever_too_big_for_the_hand_is_hooked_at_its_free_end_and_pushed_toward_the_hinge():
    """A lever whose arm is taller than the open hand (9 cm; the hand opens to 8) is not gripped: the closed fingers
    go beside its free end, between the lever and the leaf, and press it toward the hinge while pulling along the
    arc."""
    lever = door_obs(lever_points(length=0.16, height=0.09, standoff=0.05, hub_y=-0.05))
    plan = cab.make_door_plan()
    plan.act(lever)
    memory = plan.memory
    assert memory.opening_mode() == "edge hook" and memory.attempts == []
    assert memory.door.hinge[1] > 0.3 and memory.hook[1] > 0.99  # pressing toward the hinge (+y)
    free_end = -0.05 - 0.16
    assert memory.grasp[1] < free_end - 0.02  # beside the lever's free end, not on the lever
    assert FACE_X - 0.05 < memory.grasp[0] < FACE_X  # behind the lever's front, in front of the leaf
    assert np.all(plan.act(lever)[ACTION.fingers("right")] < 0)  # fingers closed: a hook, not a grip


def test_a_grip_that_closed_on_nothing_on_a_shallow_handle_becomes_an_edge_hook():
    shallow = strip_points(0.03, 0.006, center_y=-0.2)  # pinchable in width, 6 mm proud: too shallow for the pads
    plan = cab.make_door_plan()
    plan.act(door_obs(shallow))
    assert plan.memory.opening_mode() == "grip" and plan.memory.standoff < tuning.GRASP.pinch_min_standoff
    plan.start_at("Close")
    plan.memory.hold_target = np.zeros(3)
    run_to(plan, "Backoff", lambda step: door_obs(shallow, fingers=(0.0005, 0.0005)))
    assert plan.memory.attempts == ["grip: closed on nothing"]
    run_to(plan, "Approach", lambda step: door_obs(shallow, fingers=(0.0, 0.0)))  # the back-off, then the re-aim
    memory = plan.memory
    assert memory.opening_mode() == "edge hook" and memory.hook_offset > 0.015
    assert any("hook the handle's far side (closed on nothing)" in line for line in plan.log)
    assert np.all(plan.act(door_obs(shallow))[ACTION.fingers("right")] < 0)


def test_a_grip_lost_in_mid_swing_continues_with_the_leaf():
    bar = strip_points(0.02, 0.035, center_y=-0.25)  # a bar to grip
    plan = cab.make_door_plan()
    plan.act(door_obs(bar))
    plan.start_at("SwingDoor")
    plan.memory.theta_grasp = 0.6  # the leaf is open 0.6 rad when the grip goes
    plan.act(door_obs(bar, fingers=(0.0, 0.0)))  # the fingers closed past the handle: the grip is lost
    assert plan.current == SweepLeaf.__name__
    assert plan.memory.sweep_from == pytest.approx(0.6, abs=0.05) and plan.memory.retries == 0
    assert plan.memory.attempts[-1].startswith("grip: slipped while pulling at 0.6")
    assert plan.memory.opening_mode() == "sweep"
    action = plan.act(door_obs(bar, fingers=(0.0, 0.0)))
    assert np.all(action[ACTION.fingers("right")] > 0)  # it lets go of the handle and goes for the leaf


def test_a_grip_lost_before_the_leaf_opened_retries_the_handle():
    bar = strip_points(0.02, 0.035, center_y=-0.25)
    plan = cab.make_door_plan()
    plan.act(door_obs(bar))
    plan.start_at("SwingDoor")
    plan.act(door_obs(bar, fingers=(0.0, 0.0)))
    assert plan.current == "Backoff" and plan.memory.retries == 1 and plan.memory.sweep_from is None


# ------------------------------------------------------------------------------------------- in simulation


def write_strip_door(root, model_id: str, width: float, standoff: float) -> None:
    """A version-3 door whose handle is a strip `width` across and `standoff` proud along its free edge, written
    as a development-set model (objects="devset")."""
    from maniskill2021.objects import procedural
    from maniskill2021.objects.urdf import model_files

    record = copy.deepcopy(procedural.load_splits(3)["tasks"]["OpenCabinetDoor"]["train"][0])
    front = record["params"]["sections"][0]["fronts"][0]
    front["handle"] = {"style": "edge_strip", "protrusion": standoff, "thickness": width, "length": 0.5}
    front["handle_inset"] = 0.002
    record["model_id"] = model_id
    spec, info = procedural.build_record("cabinet_door", record)
    for relative, text in model_files(spec).items():
        path = root / "dataset" / model_id / relative
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
    (root / "meta").mkdir(exist_ok=True)
    (root / "meta" / "info_cabinet_door_train.json").write_text(json.dumps({model_id: info}))


def test_a_door_no_grip_can_hold_is_cracked_by_the_edge_hook_and_pushed_open(tmp_path, monkeypatch):
    import maniskill2021
    from maniskill2021.evaluation import load_policy
    from maniskill2021.evaluation.episodes import run_episode

    write_strip_door(tmp_path, "wide-strip-door", width=0.09, standoff=0.005)
    monkeypatch.setenv("MS2021_DEVSET_DIR", str(tmp_path))
    env = maniskill2021.make("OpenCabinetDoor-v0", obs_mode="pointcloud", split="train", objects="devset",
                             reward_mode="sparse", model_ids=["wide-strip-door"])
    policy = load_policy("hrm", "OpenCabinetDoor-v0")
    try:
        result = run_episode(env, policy, "OpenCabinetDoor-v0", "train", 100)
    finally:
        env.close()
    assert result.success, result.failure
    # hooked from the first attempt (no grip tried), then pushed on its free edge from beside it
    assert policy.status["opening_mode"] == "edge push"
    modes = [a.split(":")[0] for a in policy.status["attempts"]]
    assert modes[0] == "edge hook" and "grip" not in modes
    assert "handed over to the edge push" in policy.status["attempts"][0]
