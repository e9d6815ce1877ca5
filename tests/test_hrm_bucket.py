"""Fast unit tests of the MoveBucket HRM: perception on synthetic clouds, IK, and the sub-tasks (no episodes)."""
import math

import numpy as np
import pytest

from spec2021 import DUAL_ARM_AGENT
from submission import kinematics as kin
from submission.hrm import bucket as B
from submission.hrm import bucket_perception as P
from submission.observation import Observation


def bucket_cloud(center, radius=0.15, height=0.25, n=3000, seed=0, taper=0.85, square=False):
    """Outer wall + inner bottom + a dense rim band, as the robot cameras roughly see it."""
    rng = np.random.default_rng(seed)
    z = rng.uniform(0.0, height, n)
    a = rng.uniform(-math.pi, math.pi, n)
    r = radius * (taper + (1 - taper) * z / height)
    if square:
        r = r / np.maximum(np.abs(np.cos(a)), np.abs(np.sin(a)))
    wall = np.stack([center[0] + r * np.cos(a), center[1] + r * np.sin(a), z], 1)
    rim_a = rng.uniform(-math.pi, math.pi, 600)
    rim = np.stack([center[0] + radius * np.cos(rim_a), center[1] + radius * np.sin(rim_a),
                    height - rng.uniform(0, 0.004, 600)], 1)
    bottom = np.stack([center[0] + rng.uniform(-0.05, 0.05, 300), center[1] + rng.uniform(-0.05, 0.05, 300),
                       np.full(300, 0.012)], 1)
    return np.concatenate([wall, rim, bottom])


def platform_cloud(center=(0.0, 0.0), angle=0.0, n=1500, seed=1):
    rng = np.random.default_rng(seed)
    uv = rng.uniform(-0.3, 0.3, (n, 2))
    c, s = math.cos(angle), math.sin(angle)
    xy = uv @ np.array([[c, s], [-s, c]]) + center
    return np.concatenate([xy, np.full((n, 1), 0.1)], 1)


def ball_cloud(center, n=80, seed=2):
    rng = np.random.default_rng(seed)
    d = rng.normal(size=(n, 3))
    return np.asarray(center) + 0.05 * d / np.linalg.norm(d, axis=1, keepdims=True)


def scene(bucket_xy, base_xy, plat_xy=(0.0, 0.0), plat_angle=0.0, **kw):
    b = bucket_cloud(bucket_xy, **kw)
    p = platform_cloud(plat_xy, plat_angle)
    ball = ball_cloud([bucket_xy[0], bucket_xy[1], 0.06])
    xyz = np.concatenate([b, p, ball])
    rgb = np.concatenate([np.tile([0.2, 0.4, 0.75], (len(b), 1)), np.full((len(p), 3), 0.78),
                          np.tile([0.0, 1.0, 1.0], (len(ball), 1))])
    return xyz, rgb


@pytest.mark.parametrize("square", [False, True])
def test_estimate_bucket_round_and_square(square):
    c = np.array([0.7, -0.5])
    xyz, rgb = scene(c, base_xy=np.array([1.4, -0.6]), square=square)
    est = P.estimate_bucket(xyz, rgb, np.array([1.4, -0.6]))
    assert est is not None
    assert np.linalg.norm(est.center - c) < 0.02
    assert abs(est.rim_z - 0.25) < 0.01
    assert 0.12 < est.half_width < 0.23
    assert est.ball is not None and np.linalg.norm(est.ball[:2] - c) < 0.02
    assert est.rim_z - 0.09 < est.grasp_z < est.rim_z - 0.06


def test_estimate_bucket_none_without_tall_points():
    xyz = platform_cloud()
    assert P.estimate_bucket(xyz, np.full((len(xyz), 3), 0.78), np.array([1.0, 1.0])) is None


@pytest.mark.parametrize("center,angle", [((0.0, 0.0), 0.0), ((0.15, -0.1), 0.3)])
def test_estimate_platform(center, angle):
    xyz, _ = scene(np.array([1.0, 0.4]), np.array([1.6, 0.6]), plat_xy=center, plat_angle=angle)
    est = P.estimate_platform(xyz, np.array([1.0, 0.4]), 0.3)
    assert not est.from_prior
    assert np.linalg.norm(est.center - np.asarray(center)) < 0.02


def test_estimate_platform_partial_view_uses_size_prior():
    xyz = platform_cloud()
    keep = xyz[:, 0] < 0.1  # the far part hidden
    est = P.estimate_platform(xyz[keep], viewer_xy=np.array([-1.2, 0.1]))
    assert np.linalg.norm(est.center) < 0.03


def test_estimate_platform_falls_back_to_prior():
    est = P.estimate_platform(np.zeros((0, 3)))
    assert est.from_prior and np.allclose(est.center, 0.0)


def test_rim_height_peak():
    rng = np.random.default_rng(0)
    z = np.concatenate([rng.uniform(0, 0.3, 300), np.full(200, 0.3) - rng.uniform(0, 0.005, 200),
                        rng.uniform(0.3, 0.36, 20)])  # a few handle points above the rim
    assert abs(P.rim_height(z) - 0.3) < 0.01


def test_geometric_jacobian_matches_finite_differences_of_the_forward_kinematics():
    q = np.array([0.3, 0.4, -0.7, -2.0, 0.4, 2.3, 1.5])
    tf = kin.base_transform(0.2, -0.1, 0.5, 0.15)
    eps = 1e-6
    for side in ("right", "left"):
        tip, rot, jac = kin.tip_and_jacobian(tf, q, side)
        hand = kin.hand_pose(tf, q, side)
        assert np.allclose(tip, kin.tip_center(hand)) and np.allclose(rot, hand[:3, :3])
        for i in range(7):
            moved = kin.hand_pose(tf, q + eps * np.eye(7)[i], side)
            assert np.allclose(jac[:3, i], (kin.tip_center(moved) - tip) / eps, atol=1e-5)
            spin = moved[:3, :3] @ rot.T  # ~ I + eps [w]x
            assert np.allclose(jac[3:, i], [spin[2, 1], spin[0, 2], spin[1, 0]] / np.float64(eps), atol=1e-5)


@pytest.mark.parametrize("side", ["right", "left"])
def test_press_ik_reaches_pose(side):
    s = B.SIDE_SIGN[side]
    target = np.array([B.TUNING.dist, s * 0.2, 0.18])
    q, pe, re = P.solve_press_ik(side, B.TUNING.grasp_height, target, np.asarray(B.TUNING.init_q))
    assert pe < 0.005 and re < 0.05
    hand = kin.hand_pose(kin.base_transform(0, 0, 0, B.TUNING.grasp_height), q, side)
    assert np.dot(hand[:3, 2], [0, -s, 0]) > 0.98  # approach axis points at the bucket axis


def make_obs(base_xy=(1.5, 0.4), yaw=math.pi, height=0.5, arm_q=None, n_points=64):
    agent = np.zeros(DUAL_ARM_AGENT.dim, dtype=np.float32)
    agent[DUAL_ARM_AGENT.base_xy] = base_xy
    agent[DUAL_ARM_AGENT.base_yaw] = yaw
    agent[DUAL_ARM_AGENT.height] = height
    for side in ("right", "left"):
        agent[DUAL_ARM_AGENT.arm_qpos(side)] = np.asarray(B.TUNING.init_q) if arm_q is None else arm_q[side]
        hand = kin.agent_hand_pose(agent.astype(np.float64), DUAL_ARM_AGENT, side)
        tip = kin.tip_center(hand)
        agent[DUAL_ARM_AGENT.tips(side)] = np.concatenate([tip, tip])
    pc = {"xyz": np.zeros((n_points, 3), np.float32), "rgb": np.zeros((n_points, 3), np.float32),
          "seg": np.zeros((n_points, 1), bool)}
    return {"agent": agent, "pointcloud": pc}


def test_plan_perceives_and_approaches():
    base = np.array([1.6, 0.4])
    c = np.array([0.9, 0.3])
    xyz, rgb = scene(c, base)
    obs = make_obs(base_xy=base, yaw=math.atan2(c[1] - base[1], c[0] - base[0]) + 0.1)
    obs["pointcloud"] = {"xyz": xyz.astype(np.float32), "rgb": rgb.astype(np.float32),
                         "seg": np.zeros((len(xyz), 1), bool)}
    plan = B.make_plan()
    a = plan.act(Observation(obs, "MoveBucket-v0"))
    assert a.shape == (22,) and np.all(np.abs(a) <= 1)
    assert plan.current == "Approach" and plan.failure is None
    mem = plan.memory
    assert np.linalg.norm(mem.bucket.center - c) < 0.02
    assert np.linalg.norm(mem.platform_xy) < 0.02
    assert mem.ik_error < 0.01
    assert a[3] < 0  # lowering the lift from 0.5 toward the grasp height
    assert a[2] < 0  # yaw error +0.1 -> turn back


def test_plan_records_perception_failure():
    obs = make_obs()
    plan = B.make_plan()
    a = plan.act(Observation(obs, "MoveBucket-v0"))
    assert plan.failure is not None and "bucket" in plan.failure
    assert np.allclose(a[:4], 0)  # idles, does not move


def _ctx(obs, mem, plan=None):
    from submission.hrm.core import Context
    return Context(Observation(obs, "MoveBucket-v0"), B.LAYOUT, mem, 0, plan=plan)


def test_lift_detects_empty_grip():
    bucket = P.BucketEstimate(np.array([0.0, 0.0]), 0.25, 0.15, 0.2, 0.175, 100, None)
    # the hands stopped 18.5 cm apart on a body 30 cm across: they squeezed through where its wall should be
    mem = B.BucketMemory(bucket=bucket, grip_gap=0.185, grip_height=0.15,
                         q={"grip": {"right": np.asarray(B.TUNING.init_q), "left": np.asarray(B.TUNING.init_q)}})
    task = B.LiftHold()
    assert task(_ctx(make_obs(height=0.15), mem)) is None
    assert "closed on nothing" in task.failure


def test_lift_raises_when_holding():
    bucket = P.BucketEstimate(np.array([0.0, 0.0]), 0.25, 0.15, 0.2, 0.175, 100, None)
    mem = B.BucketMemory(bucket=bucket, grip_gap=0.3, grip_height=0.15,  # the hands stopped at its wall
                         q={"grip": {"right": np.asarray(B.TUNING.init_q), "left": np.asarray(B.TUNING.init_q)}})
    a = B.LiftHold()(_ctx(make_obs(height=0.15), mem))
    assert a is not None and a[3] > 0


def test_carry_drives_bucket_toward_platform():
    mem = B.BucketMemory(platform_xy=np.zeros(2), held_offset=np.array([B.TUNING.dist, 0.0]), grip_height=0.15,
                         q={"grip": {"right": np.asarray(B.TUNING.init_q), "left": np.asarray(B.TUNING.init_q)}})
    # base at (1.6, 0) facing the platform (-x): bucket at 1.0 -> must move forward (ego +x)
    obs = make_obs(base_xy=(1.6, 0.0), yaw=math.pi, height=0.15 + B.TUNING.lift_by)
    a = B.Carry()(_ctx(obs, mem))
    assert a[0] > 0.3 and abs(a[1]) < 0.05 and abs(a[2]) < 0.05
    # not lifted yet and close to the platform: hold position
    obs = make_obs(base_xy=(0.9, 0.0), yaw=math.pi, height=0.16)
    a = B.Carry()(_ctx(obs, mem))
    assert abs(a[0]) < 1e-6 and a[3] > 0


def test_idle_records_why_a_lying_bucket_failed():
    # a bucket of rim height 0.25 lying on its side on the platform: its top is far above the upright rim
    rng = np.random.default_rng(3)
    n = 2000
    a = rng.uniform(-math.pi, math.pi, n)
    lying = np.stack([rng.uniform(-0.12, 0.13, n), 0.15 * np.cos(a), 0.28 + 0.15 * np.sin(a)], 1)
    ball = ball_cloud([0.0, 0.0, 0.16])
    xyz = np.concatenate([lying, ball])
    rgb = np.concatenate([np.tile([0.2, 0.4, 0.75], (n, 1)), np.tile([0.0, 1.0, 1.0], (len(ball), 1))])
    obs = make_obs(base_xy=(0.9, 0.0), yaw=math.pi)
    obs["pointcloud"] = {"xyz": xyz.astype(np.float32), "rgb": rgb.astype(np.float32), "seg": np.zeros((len(xyz), 1), bool)}
    mem = B.BucketMemory(bucket=P.BucketEstimate(np.array([0.8, 0.0]), 0.25, 0.15, 0.2, 0.175, 100, None), platform_xy=np.zeros(2))
    idle = B.Idle()
    ctx = _ctx(obs, mem)
    for _ in range(26):
        assert idle(ctx) is not None
    assert idle.failure is not None and "lying" in idle.failure


def test_idle_reports_the_earlier_failure_and_the_other_steps_are_skipped():
    plan = B.make_plan()
    plan.failure = "Lift: hands closed on nothing (gap 0.100 m)"  # the plan keeps the first failure of any step
    ctx = _ctx(make_obs(), plan.memory, plan)
    carry = B.Carry()
    assert carry(ctx) is None and carry.done  # skipped once the plan failed
    idle = B.Idle()
    for _ in range(26):
        idle(ctx)
    assert idle.failure == plan.failure


@pytest.mark.slow
def test_centre_estimate_on_rendered_clouds_is_unbiased_along_the_view():
    """The near rim hides the lower far inner wall, which pulls the mid-point of the wall band's extremes toward the
    robot; the estimate corrects for it. Graded against the body's centre of mass on levels 4100-4105 of both
    splits, which no constant was tuned on (FAR_EXTREME_BIAS came from 3000-3029; the evaluator's are 1000-1019
    and 2000-2019) and which include the held-out square test bucket twice. Measured there, along the view:
    mean +1.0 mm, median |error| 1.4 mm, worst 5.0 mm (a square bucket); in the plane: worst 6.8 mm (the other
    square one, across the view). Without the correction (9.9 mm along the view on every estimate) the mean
    would be -8.9 mm."""
    import maniskill2021

    along, planar = [], []
    for split in ("train", "test"):
        env = maniskill2021.make("MoveBucket-v0", obs_mode="pointcloud", split=split)
        try:
            for level in range(4100, 4106):
                obs, _ = env.reset(seed=level)
                body = env.unwrapped._body
                com = np.asarray((body.entity_pose * body.cmass_local_pose).p)[:2]
                view = Observation(obs, "MoveBucket-v0")
                est = P.estimate_bucket(*view.scene_colors(0.005), view.base_xy)
                assert est is not None, (split, level)
                u = (com - view.base_xy) / np.linalg.norm(com - view.base_xy)  # the view direction, to the true centre
                along.append(float((est.center - com) @ u))
                planar.append(float(np.linalg.norm(est.center - com)))
        finally:
            env.close()
    along = np.array(along)
    report = f"along the view (mm): {np.round(1000 * along, 1)}, in the plane: {np.round(1000 * np.array(planar), 1)}"
    assert abs(along.mean()) < 0.003, report  # unbiased: a bias a third the size of the correction fails
    assert np.median(np.abs(along)) < 0.003, report
    assert np.max(np.abs(along)) < 0.008 and max(planar) < 0.01, report  # within a centimetre on every level
