"""The task registry is the one list of tasks: a task added to it (here a toy copy of the drawer task under a new
name) is an env, has objects, an HRM plan, a policy input layout and a leaderboard column, with no other edit."""
import gymnasium as gym
import numpy as np
import pytest

import maniskill2021
from maniskill2021.evaluation.report import leaderboard_columns, summarize
from maniskill2021.tasks import env_class
from maniskill2021.tasks.cabinet import OpenCabinetDrawerEnv
from spec2021 import (
    CABINET_MASKS,
    TASKS,
    TaskSpec,
    action_layout,
    colour_marker,
    env_ids,
    leaderboard_order,
    register_task,
    task_spec,
    unregister_task,
)
from submission.user_policy import UserPolicy

TOY = "ToyDrawer"


class ToyDrawerEnv(OpenCabinetDrawerEnv):
    TASK = TOY


@pytest.fixture
def toy_task():
    spec = register_task(TaskSpec(TOY, 1, CABINET_MASKS, "cabinet_drawer", f"{__name__}:ToyDrawerEnv", "ToyColumn",
                                  "submission.hrm.cabinet:make_drawer_plan", ("handle", "target_link")))
    try:
        yield spec
    finally:
        unregister_task(TOY)


def test_the_four_2021_tasks_are_registered_in_leaderboard_order():
    assert env_ids() == ("OpenCabinetDoor-v0", "OpenCabinetDrawer-v0", "PushChair-v0", "MoveBucket-v0")
    assert leaderboard_order() == ("MoveBucket-v0", "OpenCabinetDoor-v0", "OpenCabinetDrawer-v0", "PushChair-v0")
    assert [task_spec(t).arms for t in TASKS] == [1, 1, 2, 2]


@pytest.mark.parametrize("bad", ["OpenCabinetWindow-v0", "PushChair-v1", "", "pushchair"])
def test_unknown_task_names_are_errors_listing_the_ids(bad):
    with pytest.raises(ValueError, match="expected one of"):
        task_spec(bad)


def test_registry_refuses_duplicates_and_bad_layouts(toy_task):
    with pytest.raises(ValueError, match="already registered"):
        register_task(toy_task)
    with pytest.raises(ValueError, match="arms"):
        register_task(TaskSpec("ThreeArms", 3, CABINET_MASKS, "cabinet_drawer", "x:y", "X"))
    with pytest.raises(ValueError, match="last mask"):
        register_task(TaskSpec("NoRobotMask", 1, ("handle",), "cabinet_drawer", "x:y", "X"))


@pytest.mark.slow
def test_a_registered_task_runs_end_to_end(toy_task):
    env_id = toy_task.env_id
    assert env_id in env_ids() and env_class(TOY) is ToyDrawerEnv
    maniskill2021.register_gym_ids()
    env = gym.make(env_id, obs_mode="pointcloud")
    try:
        policy = UserPolicy(env_id, policy="hrm")
        policy.reset()
        obs, _ = env.reset(seed=3)
        assert obs["pointcloud"]["seg"].shape[1] == len(CABINET_MASKS)
        for _ in range(3):
            action = policy.act(obs)
            assert action.shape == (action_layout(env_id).dim,) and np.all(np.isfinite(action))
            obs, *_ = env.step(action)
    finally:
        env.close()
    episodes = [{"env_id": env_id, "split": "train", "level": 1000, "success": True, "steps": 3}]
    columns = dict(leaderboard_columns(summarize(episodes)))
    assert columns["ToyColumn Train"] == 1.0


def test_an_unregistered_task_is_gone(toy_task):
    unregister_task(TOY)
    with pytest.raises(ValueError):
        maniskill2021.make(toy_task.env_id)


def test_colour_markers_compare_in_the_colours_own_precision():
    cyan = colour_marker("MoveBucket", "cyan_ball")
    rendered = np.array([[0.2, 153 / 255, 0.9], [0.2, 154 / 255, 0.9], [0.5, 0.9, 0.9]], np.float32)
    assert cyan.mask(rendered).tolist() == [False, True, False]  # 153/255 is the bound 0.6 itself in float32
    assert cyan.mask(np.array([[0.2, 0.61, 0.9]])).tolist() == [True]
    with pytest.raises(ValueError, match="no colour marker"):
        colour_marker("PushChair", "cyan_ball")
