"""Units of the HRM sub-task library, on synthetic observations (no simulator)."""
import numpy as np
import pytest

from submission import kinematics as kin
from submission.hrm.core import (ArmStabilizer, Call, Context, MoveSteps, MoveTo, Plan, SubTask,
                                 cartesian_arm_action)
from submission.layout import SINGLE_ARM_ACTION, SINGLE_ARM_AGENT, TASK_MASKS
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
          "seg": np.zeros((n, len(TASK_MASKS["OpenCabinetDrawer"])), bool)}
    return {"agent": agent, "pointcloud": pc}


def ctx_for(obs_dict, memory=None):
    return Context(Observation(obs_dict, "OpenCabinetDrawer-v0"), SINGLE_ARM_ACTION, memory if memory is not None else {}, 0)


def test_move_steps_runs_exactly_n_steps():
    t = MoveSteps(3, SINGLE_ARM_ACTION.zeros())
    ctx = ctx_for(fake_obs())
    assert [t(ctx) is not None for _ in range(5)] == [True, True, True, False, False]
    assert t.done and t.steps == 3


def test_move_to_stops_at_threshold_and_halves_speed_near_goal():
    state = {"x": 1.0}
    t = MoveTo(lambda ctx: np.array([state["x"]]), dims=[0], thresholds=0.1, signs=-1.0)
    ctx = ctx_for(fake_obs())
    a = t(ctx)
    assert a[0] == -1.0  # far away: full speed, negative command reduces a positive error
    state["x"] = 0.3
    assert t(ctx)[0] == -0.5  # within 4x threshold: half speed
    state["x"] = 0.05
    assert t(ctx) is None and t.done


def test_move_to_stops_on_overshoot_and_on_stall():
    errs = iter([1.0, -0.5])
    t = MoveTo(lambda ctx: np.array([next(errs)]), dims=[1], thresholds=0.1)
    ctx = ctx_for(fake_obs())
    assert t(ctx) is not None and t(ctx) is None  # sign flip = overshoot
    stall = MoveTo(lambda ctx: np.array([1.0]), dims=[1], thresholds=0.1, stall_steps=3)
    actions = [stall(ctx) for _ in range(10)]
    assert stall.done and sum(a is not None for a in actions) <= 5


def test_move_to_visits_one_axis_at_a_time():
    err = np.array([0.5, 0.5])
    t = MoveTo(lambda ctx: err, dims=[0, 1], thresholds=0.01)
    a = t(ctx_for(fake_obs()))
    assert a[0] != 0 and a[1] == 0


def test_arm_stabilizer_pushes_back_toward_reference_with_dead_band():
    stab = ArmStabilizer(gain=0.15, deadband=0.01)
    stab.capture(Observation(fake_obs(), "OpenCabinetDrawer-v0"))
    moved = INITIAL_ARM.copy()
    moved[1] += 0.2
    moved[2] += 0.005  # inside the dead band
    c = stab.correction(Observation(fake_obs(arm=moved), "OpenCabinetDrawer-v0"), SINGLE_ARM_ACTION)
    arm = c[SINGLE_ARM_ACTION.arm()]
    assert arm[1] == pytest.approx(-0.15) and arm[2] == 0.0 and np.count_nonzero(arm) == 1


def test_plan_runs_first_unfinished_subtask_and_records_failure():
    class Fails(SubTask):
        def act(self, ctx):
            self.failure = "handle lost"
            return None

    seen = []
    plan = Plan([Call(lambda ctx: seen.append(ctx.step), name="perceive"), MoveSteps(2, SINGLE_ARM_ACTION.zeros(0.5)), Fails()],
                SINGLE_ARM_ACTION)
    obs = Observation(fake_obs(), "OpenCabinetDrawer-v0")
    a1 = plan.act(obs)
    assert seen == [0] and a1[11] == 0.5 and plan.current == "MoveSteps"
    plan.act(obs)
    idle = plan.act(obs)
    assert plan.failure == "Fails: handle lost" and plan.current == "finished"
    assert idle.shape == (13,) and np.all(idle[:11] == 0)
    plan.reset()
    assert plan.failure is None and plan.current == "perceive"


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
