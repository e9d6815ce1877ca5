"""Units of the HRM sub-task library, on synthetic observations (no simulator)."""
import numpy as np
import pytest

from spec2021 import SINGLE_ARM_ACTION, SINGLE_ARM_AGENT, task_masks
from submission import kinematics as kin
from submission.hrm import motion
from submission.hrm.core import Call, Context, Plan, SubTask
from submission.hrm.motion import cartesian_arm_action
from submission.observation import Observation

INITIAL_ARM = np.array([0.0, 0.0, 0.0, -1.5, 0.0, 3.0, 0.78])


def fake_obs(arm=INITIAL_ARM, base=(0.0, 0.0), yaw=0.0, height=0.0, n=50):
    agent = np.zeros(SINGLE_ARM_AGENT.dim, dtype=np.float32)
    agent[SINGLE_ARM_AGENT.base_xy] = base
    agent[SINGLE_ARM_AGENT.base_yaw] = yaw
    agent[SINGLE_ARM_AGENT.height] = height
    agent[SINGLE_ARM_AGENT.arm_qpos()] = arm
    hand = kin.hand_pose(kin.base_transform(base[0], base[1], yaw, height), np.asarray(arm, float))
    c = kin.tip_center(hand)
    agent[0:3], agent[3:6] = c - 0.02 * hand[:3, 1], c + 0.02 * hand[:3, 1]
    rng = np.random.RandomState(0)
    pc = {"xyz": rng.rand(n, 3).astype(np.float32), "rgb": rng.rand(n, 3).astype(np.float32),
          "seg": np.zeros((n, len(task_masks("OpenCabinetDrawer"))), bool)}
    return {"agent": agent, "pointcloud": pc}


def ctx_for(obs_dict, memory=None):
    return Context(Observation(obs_dict, "OpenCabinetDrawer-v0"), SINGLE_ARM_ACTION, memory if memory is not None else {}, 0)


class Constant(SubTask):
    """A fixed action for n steps."""

    def __init__(self, n: int, fingers: float, name: str):
        super().__init__(name)
        self.n, self.fingers = n, fingers

    def act(self, ctx):
        return None if self.steps >= self.n else ctx.zeros(self.fingers)


def test_plan_runs_first_unfinished_subtask_and_records_failure():
    class Fails(SubTask):
        def act(self, ctx):
            self.failure = "handle lost"
            return None

    seen = []
    plan = Plan([Call(lambda ctx: seen.append(ctx.step), name="perceive"), Constant(2, 0.5, "Wait"), Fails()],
                SINGLE_ARM_ACTION)
    obs = Observation(fake_obs(), "OpenCabinetDrawer-v0")
    a1 = plan.act(obs)
    assert seen == [0] and a1[SINGLE_ARM_ACTION.fingers()][0] == 0.5 and plan.current == "Wait"
    plan.act(obs)
    idle = plan.act(obs)
    assert plan.failure == "Fails: handle lost" and plan.current == "finished"
    assert idle.shape == (13,) and np.all(idle[:11] == 0)
    plan.reset()
    assert plan.failure is None and plan.current == "perceive"


def test_goto_is_a_transition_from_the_next_step_and_finish_after_keeps_the_step():
    class Retry(SubTask):
        def act(self, ctx):
            if ctx.memory.setdefault("tries", 0) < 1:
                ctx.memory["tries"] += 1
                ctx.goto("First", "try again")
                return ctx.zeros(-1.0)
            return self.finish_after(ctx.zeros(0.25))

    plan = Plan([Constant(1, 0.5, "First"), Retry(), Constant(5, 0.75, "Last")], SINGLE_ARM_ACTION)
    obs = Observation(fake_obs(), "OpenCabinetDrawer-v0")
    fingers = [float(plan.act(obs)[SINGLE_ARM_ACTION.fingers()][0]) for _ in range(5)]
    # First, Retry (jumps back), First again, Retry (finishes with its own step), then Last
    assert fingers == [0.5, -1.0, 0.5, 0.25, 0.75]
    assert plan.current == "Last" and plan.log == ["step 1: -> First (try again)"]
    with pytest.raises(ValueError, match="0 sub-tasks 'Nowhere'"):
        plan.request_goto("Nowhere")
    assert plan.request_goto(Retry) == "Retry"  # by reference: the plan's one sub-task of that class
    with pytest.raises(ValueError, match="2 sub-tasks 'Constant'"):
        plan.request_goto(Constant)
    with pytest.raises(ValueError, match="unique"):
        Plan([Constant(1, 0.5, "Same"), Constant(1, 0.5, "Same")], SINGLE_ARM_ACTION)


def test_cartesian_action_converges_on_the_kinematic_model():
    """Integrate the commanded joint rates on the FK model: the fingertip centre reaches the target."""
    q = INITIAL_ARM.copy()
    base_tf = kin.base_transform(0, 0, 0, 0.3)
    start = kin.tip_center(kin.hand_pose(base_tf, q))
    target = start + np.array([0.10, -0.05, 0.08])
    for _ in range(60):
        obs = Observation(fake_obs(arm=q, height=0.3), "OpenCabinetDrawer-v0")
        a, err = cartesian_arm_action(obs, SINGLE_ARM_ACTION, "right", target)
        q = q + a * 3.14 * 0.05  # one env step of the joint-velocity command
    assert err < 0.01


def test_observation_views_and_errors():
    o = Observation(fake_obs(base=(1.0, 2.0), yaw=0.5, height=0.2), "OpenCabinetDrawer-v0")
    assert np.allclose(o.base_xy, (1.0, 2.0)) and o.yaw == pytest.approx(0.5) and o.height == pytest.approx(0.2)
    assert np.allclose(o.to_base_frame(np.array([[1.0 + np.cos(0.5), 2.0 + np.sin(0.5), 0.3]])), [[1.0, 0.0, 0.3]])
    with pytest.raises(KeyError, match="masks"):
        o.mask("chair")
    bad = fake_obs()
    bad["agent"] = bad["agent"][:10]
    with pytest.raises(ValueError, match="shape"):
        Observation(bad, "OpenCabinetDrawer-v0")
    bad = fake_obs()
    del bad["pointcloud"]["seg"]
    with pytest.raises(ValueError, match="seg"):
        Observation(bad, "OpenCabinetDrawer-v0")


def test_observation_drops_nan_points_with_their_colours_and_masks():
    obs = fake_obs(n=10)
    obs["pointcloud"]["xyz"][3] = np.nan
    obs["pointcloud"]["seg"][:, 2] = True
    o = Observation(obs, "OpenCabinetDrawer-v0")
    assert len(o.xyz) == len(o.rgb) == len(o.seg) == 9 and np.isfinite(o.xyz).all()
    assert o.points("robot").shape == (9, 3)


def test_motion_angles_and_base_commands_in_the_ego_frame():
    assert motion.wrap_angle(3 * np.pi) == pytest.approx(-np.pi) and motion.wrap_angle(0.5) == pytest.approx(0.5)
    assert np.allclose(motion.world_to_ego(np.array([0.0, 1.0]), np.pi / 2), (1.0, 0.0))  # facing +y: world +y is ahead
    obs = Observation(fake_obs(base=(1.0, 2.0), yaw=np.pi / 2, height=0.2), "OpenCabinetDrawer-v0")
    a = SINGLE_ARM_ACTION.zeros()
    xy_error, yaw_error = motion.base_servo(obs, SINGLE_ARM_ACTION, a, (1.0, 2.1), np.pi / 2 + 0.1, gain=2.0, yaw_gain=3.0)
    assert xy_error == pytest.approx(0.1) and yaw_error == pytest.approx(0.1)
    assert a[SINGLE_ARM_ACTION.base_forward] == pytest.approx(0.2 / 0.5) and abs(a[SINGLE_ARM_ACTION.base_left]) < 1e-6
    assert a[SINGLE_ARM_ACTION.base_yaw] == pytest.approx(0.3 / 3.14)
    lift_error = motion.lift_servo(obs, SINGLE_ARM_ACTION, a, 2.0, gain=4.0, max_speed=0.25, lift_range=(0.0, 1.5))
    assert lift_error == pytest.approx(1.3) and a[SINGLE_ARM_ACTION.height] == pytest.approx(0.25 / 0.5)
