"""Fast unit tests of the PushChair HRM: perception on synthetic clouds and single sub-task steps (no sim)."""
import math

import numpy as np
import pytest

from spec2021 import DUAL_ARM_ACTION, DUAL_ARM_AGENT
from submission import kinematics as kin
from submission.hrm import chair
from submission.hrm import chair_perception as cp
from submission.hrm.core import Context, Plan
from submission.observation import Observation

RNG = np.random.default_rng(0)
START_Q = np.array([0, 0, 0, -1.5, 0, 3, 0.78])


def sphere_cap(center_xy, viewer_xy, n=300, radius=0.15):
    """Visible upper surface of a floor-centred sphere, seen from viewer_xy."""
    pts = RNG.normal(size=(n * 6, 3))
    pts /= np.linalg.norm(pts, axis=1, keepdims=True)
    pts *= radius
    pts[:, :2] += center_xy
    to_viewer = np.asarray(viewer_xy) - np.asarray(center_xy)
    facing = (pts[:, :2] - center_xy) @ to_viewer > 0
    return pts[(pts[:, 2] > 0.005) & facing][:n]


def box_surface(center, size, n, yaw=0.0):
    """Points on the top face of a box (cx, cy, top z), rotated by yaw about z."""
    u = RNG.uniform(-0.5, 0.5, size=(n, 2)) * np.asarray(size[:2])
    c, s = math.cos(yaw), math.sin(yaw)
    xy = np.column_stack([c * u[:, 0] - s * u[:, 1], s * u[:, 0] + c * u[:, 1]]) + np.asarray(center[:2])
    return np.column_stack([xy, np.full(n, center[2])])


def synthetic_chair(center_xy, seat_top=0.47, seat=0.46, yaw=0.0, back_dir=(1.0, 0.0), occlude_near=False):
    """Cushion top layer, an inclined backrest, armrest pads and a star base (spokes) around center_xy."""
    parts = [box_surface((*center_xy, seat_top), (seat, seat), 1200, yaw)]
    b = np.asarray(back_dir, dtype=float) / np.linalg.norm(back_dir)
    lat = np.array([-b[1], b[0]])
    t = RNG.uniform(0, 1, 500)
    w = RNG.uniform(-0.2, 0.2, 500)
    back = np.asarray(center_xy) + np.outer(seat / 2 + 0.1 * t, b) + np.outer(w, lat)
    parts.append(np.column_stack([back, seat_top + 0.05 + 0.45 * t]))
    for side in (-1, 1):
        pad_c = np.asarray(center_xy) + side * lat * (seat / 2 + 0.03)
        parts.append(box_surface((*pad_c, seat_top + 0.22), (0.06, 0.24), 80))
    ang = RNG.uniform(0, 2 * np.pi, 5)
    r = RNG.uniform(0.05, 0.32, (5, 60))
    for k in range(5):
        xy = np.asarray(center_xy) + np.outer(r[k], [math.cos(ang[k]), math.sin(ang[k])])
        parts.append(np.column_stack([xy, np.full(60, 0.1)]))
    pts = np.concatenate(parts)
    if occlude_near:  # the backrest hides the half of the cushion on its side
        d = (pts[:, :2] - center_xy) @ b
        pts = pts[~((np.abs(pts[:, 2] - seat_top) < 0.01) & (d > 0.0))]
    return pts


# ------------------------------------------------------------------ perception

def test_red_mask_separates_target_from_red_cushion_and_grey():
    rgb = np.array([[0.85, 0.02, 0.02], [0.55, 0.02, 0.02], [0.6, 0.12, 0.1], [0.7, 0.15, 0.12], [0.5, 0.5, 0.5],
                    [0.05, 0.05, 0.05]], dtype=np.float32)
    assert cp.red_mask(rgb).tolist() == [True, True, False, False, False, False]
    xyz = np.array([[0, 0, 0.1]] * 5 + [[0, 0, 0.5]], dtype=np.float32)
    rgb2 = np.array([[0.85, 0.02, 0.02]] * 6, dtype=np.float32)
    assert cp.red_mask(rgb2, xyz).tolist() == [True] * 5 + [False]


@pytest.mark.parametrize("center", [(0.0, 0.0), (0.12, -0.07), (-0.2, 0.3)])
def test_fit_target_recovers_sphere_centre_from_one_sided_view(center):
    pts = sphere_cap(np.array(center), viewer_xy=(1.5, 0.8))
    c = cp.fit_target(pts)
    assert np.linalg.norm(c - center) < 0.01
    # the naive mean is biased toward the viewer, the fit is not
    assert np.linalg.norm(pts[:, :2].mean(0) - center) > 0.03


def test_fit_target_needs_points():
    assert cp.fit_target(np.zeros((3, 3))) is None


def test_seat_height_is_cushion_top_not_armrests_or_backrest():
    pts = synthetic_chair((0.8, 0.3), seat_top=0.46)
    assert abs(cp.seat_height(pts) - 0.46) < 0.01


@pytest.mark.parametrize("yaw", [0.0, 0.4, 1.2])
def test_seat_center_full_view(yaw):
    layer = box_surface((0.5, -0.4, 0.45), (0.48, 0.44), 1500, yaw)[:, :2]
    c = cp.seat_center(layer, view_dir=np.array([-1.0, 0.3]))
    assert np.linalg.norm(c - [0.5, -0.4]) < 0.02


def test_estimate_chair_with_backrest_occluding_near_half():
    # robot at +x looking toward -x, backrest on its side hides the near half of the cushion
    center = np.array([0.9, 0.2])
    pts = synthetic_chair(center, seat=0.46, back_dir=(1.0, 0.0), occlude_near=True)
    est = cp.estimate_chair(pts, viewer_xy=np.array([1.9, 0.2]))
    assert est is not None
    assert abs(est.seat_z - 0.47) < 0.01
    assert np.linalg.norm(est.center - center) < 0.05


def test_chair_points_drop_floor_and_target():
    chair_pts = synthetic_chair((0.9, 0.0))
    target = sphere_cap(np.zeros(2), (1.5, 0.0), n=200)
    floor = np.column_stack([RNG.uniform(-1, 1, (300, 2)), np.full(300, 0.0005)])
    xyz = np.concatenate([chair_pts, target, floor])
    rgb = np.concatenate([np.full((len(chair_pts), 3), 0.3), np.tile([0.85, 0.02, 0.02], (len(target), 1)),
                          np.full((300, 3), 0.5)]).astype(np.float32)
    robot = np.zeros(len(xyz), dtype=bool)
    sub_xyz, sub_rgb = cp.scene_subset(xyz, robot, rgb)
    pts = cp.chair_points(sub_xyz, sub_rgb, np.zeros(2))
    assert len(pts) == len(chair_pts)
    assert np.all(pts[:, 2] > cp.PERCEPTION.floor_z_m)


def test_extent_along():
    pts = np.array([[0.0, 0.0], [0.3, 0.0], [-0.2, 0.1]])
    assert abs(cp.extent_along(pts, np.zeros(2), np.array([1.0, 0.0]), q=100) - 0.3) < 1e-9


# ------------------------------------------------------------------ sub-tasks on synthetic observations

def make_obs(base_xy, yaw, height, chair_xy, target_xy=(0.0, 0.0), back_dir=None):
    agent = np.zeros(DUAL_ARM_AGENT.dim, dtype=np.float32)
    agent[DUAL_ARM_AGENT.base_xy] = base_xy
    agent[DUAL_ARM_AGENT.base_yaw] = yaw
    agent[DUAL_ARM_AGENT.height] = height
    tf = kin.base_transform(base_xy[0], base_xy[1], yaw, height)
    for side in ("right", "left"):
        agent[DUAL_ARM_AGENT.arm_qpos(side)] = START_Q
        tip = kin.tip_center(kin.hand_pose(tf, START_Q, side))
        agent[DUAL_ARM_AGENT.tips(side)] = np.concatenate([tip, tip])
    chair_xy = np.asarray(chair_xy, dtype=float)
    if back_dir is None:
        back_dir = np.asarray(base_xy) - chair_xy
    cpts = synthetic_chair(chair_xy, back_dir=back_dir)
    tpts = sphere_cap(np.asarray(target_xy), base_xy, n=150)
    xyz = np.concatenate([cpts, tpts]).astype(np.float32)
    rgb = np.concatenate([np.full((len(cpts), 3), 0.3), np.tile([0.85, 0.02, 0.02], (len(tpts), 1))]).astype(np.float32)
    seg = np.zeros((len(xyz), 1), dtype=bool)
    return Observation({"agent": agent, "pointcloud": {"xyz": xyz, "rgb": rgb, "seg": seg}}, "PushChair-v0")


def ctx_for(obs, step=0, memory=None):
    return Context(obs, DUAL_ARM_ACTION, memory if memory is not None else chair.ChairMemory(), step)


def test_make_plan_is_fresh_plan():
    p1, p2 = chair.make_plan(), chair.make_plan()
    assert isinstance(p1, Plan) and p1 is not p2
    assert [t.name for t in p1.subtasks] == ["FindTarget", "Approach", "Push", "Release", "Settle", "Hold"]


def test_perceive_estimates_target_and_chair():
    obs = make_obs((1.8, 0.0), math.pi, 0.9, (0.9, 0.0), target_xy=(0.05, -0.03))
    ctx = ctx_for(obs)
    est = chair.perceive(ctx)
    assert np.linalg.norm(ctx.memory.target - [0.05, -0.03]) < 0.015
    assert est is not None and np.linalg.norm(est.center - [0.9, 0.0]) < 0.05


def test_push_drives_forward_when_aligned_and_stops_at_target():
    obs = make_obs((1.8, 0.0), math.pi, 0.15, (0.9, 0.0))
    a = chair.Push()(ctx_for(obs))
    assert a is not None
    assert a[DUAL_ARM_ACTION.base_forward] > 0.5
    assert abs(a[DUAL_ARM_ACTION.base_yaw]) < 0.05
    # chair already on the target: the push is finished
    obs = make_obs((0.9, 0.0), math.pi, 0.15, (0.01, 0.0))
    assert chair.Push()(ctx_for(obs)) is None


def test_push_turns_toward_target_line():
    # the chair is ahead, but the target lies to the robot's right of the chair: turn right (negative yaw rate)
    obs = make_obs((1.8, 0.0), math.pi, 0.15, (0.9, 0.0), target_xy=(0.3, 0.5))
    a = chair.Push()(ctx_for(obs))
    assert a[DUAL_ARM_ACTION.base_yaw] < 0
    assert a[DUAL_ARM_ACTION.base_forward] < 0.5  # slows down while misaligned


def test_approach_orbits_with_hands_high_when_on_the_wrong_side():
    # robot beside the chair (90 degrees off the chair->target line): go round, do not lower the lift
    obs = make_obs((0.9, 1.0), -math.pi / 2, 0.9, (0.9, 0.0))
    a = chair.Approach()(ctx_for(obs))
    assert a is not None
    assert a[DUAL_ARM_ACTION.height] >= -0.05
    # moving round the chair: a lateral component in the ego frame
    assert abs(a[DUAL_ARM_ACTION.base_left]) > 0.3


def test_approach_lowers_lift_when_behind_and_clear():
    obs = make_obs((2.3, 0.0), math.pi, 0.9, (0.9, 0.0))
    a = chair.Approach()(ctx_for(obs))
    assert a[DUAL_ARM_ACTION.height] < -0.5


def star_base(center_xy, n_spokes=5, length=0.3, phase=0.3, n=40):
    parts = []
    for k in range(n_spokes):
        a = phase + 2 * np.pi * k / n_spokes
        r = RNG.uniform(0.07, length, n)
        w = RNG.uniform(-0.015, 0.015, n)
        d, l = np.array([math.cos(a), math.sin(a)]), np.array([-math.sin(a), math.cos(a)])
        xy = np.asarray(center_xy) + np.outer(r, d) + np.outer(w, l)
        parts.append(np.column_stack([xy, RNG.uniform(0.08, 0.11, n)]))
    return np.concatenate(parts)


@pytest.mark.parametrize("n_spokes", [4, 5])
def test_star_hub_from_partly_visible_spokes(n_spokes):
    center = np.array([0.2, -0.8])
    pts = star_base(center, n_spokes)
    # only the spokes on the viewer's side (+x) are visible
    pts = pts[(pts[:, 0] - center[0]) > -0.1]
    hub = cp.star_hub(pts)
    assert hub is not None and np.linalg.norm(hub - center) < 0.03


def test_backrest_slice_is_not_taken_for_the_seat():
    # cushion hidden: the densest layer is a thin horizontal slice of the backrest; fall back to the hub
    center = np.array([0.2, -0.8])
    lat = RNG.uniform(-0.22, 0.22, 800)
    z = RNG.uniform(0.45, 0.95, 800)
    back = np.column_stack([center[0] + 0.25 + 0.15 * (z - 0.45), center[1] + lat, z])
    back = np.concatenate([back, np.column_stack([center[0] + 0.25 + RNG.uniform(0, 0.02, 200),
                                                  center[1] + RNG.uniform(-0.22, 0.22, 200), np.full(200, 0.48)])])
    pts = np.concatenate([back, star_base(center, 5)])
    est = cp.estimate_chair(pts, viewer_xy=np.array([1.3, -0.8]))
    assert est is not None and est.source == "hub"
    assert np.linalg.norm(est.center - center) < 0.04


def test_perceive_carries_estimate_between_cloud_passes_far_from_target():
    obs = make_obs((1.8, 0.0), math.pi, 0.15, (0.9, 0.0))
    mem = chair.ChairMemory()
    first = chair.perceive(ctx_for(obs, 0, mem))
    # next step: the base moved 5 cm toward the target while pushing; the cloud is not processed again
    obs2 = make_obs((1.75, 0.0), math.pi, 0.15, (0.85, 0.0))
    second = chair.perceive(ctx_for(obs2, 1, mem), may_skip=True, moves_with_base=True)
    assert mem.chair_fresh_step == 0
    assert np.allclose(second.center, first.center + [-0.05, 0.0])
    # near the target every step is fresh
    obs3 = make_obs((1.0, 0.0), math.pi, 0.15, (0.1, 0.0))
    mem.chair = mem.chair_now = cp.ChairEstimate(np.array([0.1, 0.0]), 0.47, np.zeros((0, 2)), np.zeros((0, 3)))
    chair.perceive(ctx_for(obs3, 2, mem), may_skip=True)
    assert mem.chair_fresh_step == 2


def test_push_speed_limit_falls_with_the_push_height_but_not_below_what_the_time_left_needs():
    low, high = chair.TUNING.push_height_fast, chair.TUNING.push_height_slow
    below = chair.TUNING.push_below_seat
    plenty = 150  # steps left
    assert chair.push_speed_limit(low + below - 0.05, 0.5, plenty) == chair.TUNING.max_push_speed
    assert chair.push_speed_limit(high + below + 0.05, 0.5, plenty) == chair.TUNING.tall_push_speed
    middle = chair.push_speed_limit(0.5 * (low + high) + below, 0.5, plenty)
    assert chair.TUNING.tall_push_speed < middle < chair.TUNING.max_push_speed
    # far from the target with few steps left, it pushes as fast as it must (at most the usual maximum)
    hurried = chair.push_speed_limit(high + below + 0.05, 1.0, 80)
    assert chair.TUNING.tall_push_speed < hurried <= chair.TUNING.max_push_speed


def test_push_gives_up_with_a_reason_when_the_chair_tipped_over():
    obs = make_obs((1.8, 0.0), math.pi, 0.15, (0.9, 0.0))
    memory = chair.ChairMemory()
    assert chair.Push()(ctx_for(obs, memory=memory)) is not None  # upright: pushes, remembers the chair's height
    memory.chair_top0 += chair.TUNING.tipped_drop + 0.05  # as if the top now lay that much lower
    push = chair.Push()
    assert push(ctx_for(obs, step=1, memory=memory)) is None
    assert "tipped over" in push.failure and memory.tipped
