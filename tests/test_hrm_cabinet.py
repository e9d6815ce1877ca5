"""Fast unit tests of the cabinet HRM: perception on synthetic point sets and the grasp/pull sub-tasks."""
import math

import numpy as np
import pytest

from spec2021 import SINGLE_ARM_ACTION, SINGLE_ARM_AGENT
from submission.hrm import cabinet as cab
from submission.hrm import cabinet_aim as aim
from submission.hrm import cabinet_door as cdoor
from submission.hrm import cabinet_door_push as cpush
from submission.hrm import cabinet_grasp as grasp
from submission.hrm import cabinet_memory as cmem
from submission.hrm import cabinet_perception as cp
from submission.hrm import cabinet_tuning as tuning
from submission.hrm.core import Plan


def panel(x=-0.3, y=(-0.4, 0.4), z=(0.3, 0.8), n=40, rng=None, noise=0.0):
    rng = rng or np.random.default_rng(0)
    pts = np.column_stack([np.full(n * n, x), np.repeat(np.linspace(*y, n), n), np.tile(np.linspace(*z, n), n)])
    return pts + noise * rng.standard_normal(pts.shape)


def bar(center, length, axis, thickness=0.02, n=60):
    c = np.asarray(center, dtype=float)
    s = np.linspace(-length / 2, length / 2, n)
    d = np.zeros(3)
    d["yz".index(axis) + 1] = 1.0
    ring = np.linspace(0, 2 * np.pi, 6, endpoint=False)
    pts = []
    for a in ring:
        off = np.zeros(3)
        off[0] = thickness / 2 * np.cos(a)
        off[2 if axis == "y" else 1] = thickness / 2 * np.sin(a)
        pts.append(c + s[:, None] * d + off)
    pts = np.concatenate(pts)
    return pts[pts[:, 0] <= c[0] + 1e-9]  # the camera sees the front half only


def rotate_z(pts, yaw, about=(0.0, 0.0)):
    c, s = math.cos(yaw), math.sin(yaw)
    out = np.array(pts, dtype=float)
    d = out[:, :2] - about
    out[:, 0] = about[0] + c * d[:, 0] - s * d[:, 1]
    out[:, 1] = about[1] + s * d[:, 0] + c * d[:, 1]
    return out


# ------------------------------------------------------------------------------------- perception


@pytest.mark.parametrize("yaw", [0.0, 0.2, -0.3])
def test_front_normal_points_to_robot(yaw):
    face = rotate_z(panel(noise=0.001), yaw)
    n = cp.front_normal(face, face[:5], np.array([-1.7, 0.8]))
    expect = np.array([-math.cos(yaw), -math.sin(yaw), 0.0])
    assert n @ expect > math.cos(math.radians(2))
    assert abs(n[2]) < 1e-9


def test_front_normal_ignores_a_drawer_tray_behind_the_front():
    face = panel(x=-0.3, z=(0.3, 0.5))
    tray = np.column_stack([np.linspace(-0.3, 0.1, 400), np.full(400, 0.35), np.full(400, 0.45)])
    n = cp.front_normal(np.vstack([face, tray]), face[:3], np.array([-1.6, 0.5]))
    assert n @ np.array([-1.0, 0, 0]) > 0.999


def test_front_normal_of_a_leaf_seen_obliquely_with_its_deep_side():
    """A robot well off to one side sees the near edge of the leaf and its side, 9 cm deep: the first front layer
    along the robot direction is a thin strip there, whose fit turns only part of the way to the true normal."""
    face = panel(x=-0.3, y=(-0.45, 0.45), z=(0.1, 0.8), n=50)
    side = np.column_stack([np.repeat(np.linspace(-0.3, -0.21, 12), 50), np.full(600, 0.45),
                            np.tile(np.linspace(0.1, 0.8, 50), 12)])
    n = cp.front_normal(np.vstack([face, side]), face[-5:], np.array([-1.7, 1.0]))
    assert n @ np.array([-1.0, 0, 0]) > math.cos(math.radians(2))


def test_front_normal_falls_back_toward_robot_with_few_points():
    n = cp.front_normal(np.zeros((3, 3)), np.array([[0.0, 0.0, 0.5]]), np.array([-1.0, 0.0]))
    assert np.allclose(n, [-1, 0, 0])


@pytest.mark.parametrize("axis, vertical", [("y", False), ("z", True)])
def test_handle_orientation_and_centre(axis, vertical):
    pts = bar([-0.35, 0.1, 0.6], 0.15, axis)
    est = cp.estimate_handle(pts, np.array([-1.0, 0.0, 0.0]))
    assert est.vertical is vertical
    assert np.allclose(est.center[1:], [0.1, 0.6], atol=0.01)
    assert est.center[0] == pytest.approx(-0.36, abs=0.002)  # the outer surface
    assert max(est.extent_t, est.extent_z) == pytest.approx(0.15, abs=0.02)


def test_knob_counts_as_not_vertical():
    rng = np.random.default_rng(1)
    ang = rng.uniform(0, 2 * np.pi, 80)
    r = 0.02 * np.sqrt(rng.uniform(0, 1, 80))
    pts = np.column_stack([np.full(80, -0.34), 0.2 + r * np.cos(ang), 0.5 + r * np.sin(ang)])
    est = cp.estimate_handle(pts, np.array([-1.0, 0.0, 0.0]))
    assert not est.vertical and est.extent_t == pytest.approx(est.extent_z, rel=0.4)


@pytest.mark.parametrize("vertical", [False, True])
def test_grasp_rotation_approach_and_opening(vertical):
    n = np.array([-math.cos(0.2), -math.sin(0.2), 0.0])
    t = cp.lateral_axis(n)
    opening = t if vertical else cp.UP
    ref = np.eye(3)
    rot = cp.grasp_rotation(n, opening, reference=ref)
    assert np.allclose(rot @ rot.T, np.eye(3), atol=1e-9) and np.linalg.det(rot) == pytest.approx(1.0)
    assert np.allclose(rot[:, 2], -n)
    assert abs(rot[:, 1] @ opening) == pytest.approx(1.0)
    other = cp.grasp_rotation(n, opening, reference=-ref)
    assert np.allclose(other[:, 1], -rot[:, 1])  # the symmetric grasp closer to the reference


@pytest.mark.parametrize("hinge_left", [True, False])
def test_door_hinge_is_the_edge_far_from_the_handle(hinge_left):
    leaf = panel(x=-0.3, y=(-0.25, 0.25))
    handle_y = -0.2 if hinge_left else 0.2
    n = np.array([-1.0, 0.0, 0.0])
    door = cp.estimate_door(leaf, np.array([-0.33, handle_y, 0.5]), n)
    hinge_y = 0.25 if hinge_left else -0.25
    assert door.hinge[1] == pytest.approx(hinge_y, abs=0.01)
    assert door.hinge[0] == pytest.approx(-0.28, abs=0.005)  # behind the outer face
    assert door.width == pytest.approx(0.5, abs=0.02)
    t = cp.lateral_axis(n)
    assert np.sign((door.hinge - door.free_edge) @ t[:2]) == door.hinge_sign


@pytest.mark.parametrize("angle", [0.0, 0.4, 0.9, 1.4])
def test_door_angle_from_leaf_points(angle):
    hinge = np.array([-0.28, 0.25])
    leaf = panel(x=-0.3, y=(-0.25, 0.25))
    # a left-hinged leaf swings clockwise (seen from above) to open toward -x
    opened = rotate_z(leaf, -angle, about=hinge)
    n = np.array([-1.0, 0.0, 0.0])
    # t = up x n = -y here, so a hinge on +y is on the -t side
    door = cp.DoorEstimate(hinge, -1.0, 0.5, np.array([-0.28, -0.25]), (0.3, 0.8))
    est = cp.door_angle(opened, np.zeros((0, 3)), door, n)
    assert est == pytest.approx(angle, abs=0.06)


# -------------------------------------------------------------------------------------- sub-tasks


class FakeObs:
    """Just enough of `Observation` for the plans: an agent vector, masks and points."""

    def __init__(self, agent, xyz, seg):
        from submission.observation import Observation

        self._o = Observation.__new__(Observation)
        o = self._o
        o.task, o.layout = "OpenCabinetDrawer", SINGLE_ARM_AGENT
        o.agent = np.asarray(agent, dtype=np.float64)
        o.xyz, o.rgb, o.seg = xyz.astype(np.float32), np.zeros_like(xyz, dtype=np.float32), seg
        o.mask_names, o._hands = ("handle", "target_link", "robot"), {}

    def get(self):
        return self._o


def make_obs(base=(-1.6, 0.8), yaw=0.0, height=0.0, q=(0, 0, 0, -1.5, 0, 3, 0.78), fingers=(0.04, 0.04),
             handle_axis="y", handle_center=(-0.33, 0.0, 0.6)):
    agent = np.zeros(38)
    L = SINGLE_ARM_AGENT
    agent[L.base_xy] = base
    agent[L.base_yaw] = yaw
    agent[L.height] = height
    agent[L.arm_qpos("right")] = q
    agent[L.finger_qpos("right")] = fingers
    from submission import kinematics as kin

    hand = kin.agent_hand_pose(agent, L)
    tip = kin.tip_center(hand)
    agent[L.tips("right")] = np.r_[tip, tip]
    face = panel(x=-0.3, y=(-0.35, 0.35), z=(0.45, 0.75), n=30)
    handle = bar(handle_center, 0.15, handle_axis)
    xyz = np.vstack([face, handle])
    seg = np.zeros((len(xyz), 3), dtype=bool)
    seg[:, 1] = True
    seg[len(face):, 0] = True
    return FakeObs(agent, xyz, seg).get()


# The synthetic scene of make_obs: the front face at x = FACE_X, facing the robot (-x); the handle a bar of
# BAR_THICKNESS whose axis lies at BAR_AXIS_X (the camera sees its front half, the outer surface at -0.34).
FACE_X = -0.30
BAR_THICKNESS = 0.02
BAR_AXIS_X = -0.33
LIFT_RANGE = (0.0, 1.6)  # the lift joint's limits (docs/spec_2021.md 2.1)
# m from the base's centre to the face, at least: the lift column alone (a 0.3 x 0.2 m collision box in the robot's
# URDF, mani_skill's mobile_panda_single_arm.urdf) needs 0.15, the torso and arm on it more
BASE_CLEARANCE = 0.3
START_Q = np.array([0, 0, 0, -1.5, 0, 3, 0.78])  # the arms' start pose (docs/spec_2021.md 2.1)


def arm_reach_error(mem) -> tuple[float, float]:
    """Position (m) and rotation errors of the right arm's best joint solution (within the joint limits) for the
    frozen grasp (point and hand rotation) with the base standing at the frozen target, yaw and lift."""
    from submission.hrm import bucket_perception as bp
    from submission.hrm.motion import rot_z

    to_base = rot_z(-mem.yaw_t)
    target = to_base @ np.r_[mem.grasp[:2] - mem.base_xy, mem.grasp[2]]
    _, pos_err, rot_err = bp.solve_ik("right", mem.lift, target, to_base @ mem.rot, START_Q)
    return pos_err, rot_err


def test_perceive_freezes_grasp_geometry():
    """The frozen grasp closes the pads around the bar, and the base target is a stance from which the arm reaches
    it. Measured: the fingertip point 0.9 mm behind the bar's outer surface, the pads reaching 1.0 cm past its axis
    and stopping 2.0 cm short of the face; the base 0.66 m in front of the face; the arm's solution within 1 mm and
    0.001 rad (35 cm farther, the same solver misses by 7 cm)."""
    mem = cmem.CabinetMemory()
    assert aim.perceive(make_obs(), mem)
    assert np.allclose(mem.normal, [-1, 0, 0], atol=1e-3)
    assert not mem.handle.vertical
    tip, approach, opening = mem.grasp, mem.rot[:, 2], mem.rot[:, 1]
    assert np.allclose(approach, [1, 0, 0], atol=1e-3)  # the hand comes straight at the face
    # along the approach: the pads, [tip, tip + pad_length], span the bar's axis and stop short of the face
    pads = tip[0], tip[0] + tuning.GRASP.pad_length
    assert BAR_AXIS_X - BAR_THICKNESS / 2 < pads[0] < BAR_AXIS_X < pads[1] < FACE_X
    # across: at the bar's middle, within its thickness in height
    assert abs(tip[1]) < 0.01 and abs(tip[2] - 0.6) < BAR_THICKNESS / 2
    # the fingers close across the bar (a level bar along y): opening vertical, square to the bar and the approach
    assert abs(opening[2]) == pytest.approx(1.0, abs=1e-3) and abs(opening[1]) < 1e-3
    # the base faces the front, stands clear of it, and from there the arm reaches the grasp
    assert mem.yaw_t == pytest.approx(0.0, abs=1e-3)
    assert FACE_X - mem.base_xy[0] > BASE_CLEARANCE
    assert LIFT_RANGE[0] <= mem.lift <= LIFT_RANGE[1]
    pos_err, rot_err = arm_reach_error(mem)
    assert pos_err < 0.005 and rot_err < 0.05, (pos_err, rot_err)


def test_perceive_vertical_handle_opens_fingers_laterally():
    mem = cmem.CabinetMemory()
    assert aim.perceive(make_obs(handle_axis="z"), mem)
    assert mem.handle.vertical and abs(mem.rot[1, 1]) == pytest.approx(1.0, abs=1e-3)


def test_low_handle_clips_the_lift_at_zero():
    """A handle 0.2 m up, below where the arm comfortably reaches with the lift down: the lift stays at its lower
    limit and the arm reaches down to the grasp (measured: within 0.5 mm and 0.001 rad)."""
    mem = cmem.CabinetMemory()
    aim.perceive(make_obs(handle_center=(-0.33, 0.0, 0.2)), mem)
    assert mem.lift == LIFT_RANGE[0]
    pos_err, rot_err = arm_reach_error(mem)
    assert pos_err < 0.005 and rot_err < 0.05, (pos_err, rot_err)


def test_drawer_plan_approaches_then_creeps_when_handle_hidden():
    plan = cab.make_drawer_plan()
    a = plan.act(make_obs())
    assert a.shape == (13,) and np.all(np.abs(a) <= 1)
    assert a[SINGLE_ARM_ACTION.base_forward] > 0.5  # far from the handle: drive forward
    assert plan.current == "Approach"
    hidden = make_obs()
    hidden.seg[:, 0] = False
    plan2 = cab.make_drawer_plan()
    a2 = plan2.act(hidden)
    assert plan2.current == "Perceive" and a2[SINGLE_ARM_ACTION.base_forward] > 0


def test_close_on_nothing_triggers_a_retry_at_another_depth():
    plan = cab.make_drawer_plan()
    plan.act(make_obs())
    plan.start_at("Close")
    plan.memory.hold_target = np.zeros(3)
    for _ in range(tuning.GRASP.close_steps):
        a = plan.act(make_obs(fingers=(0.0005, 0.0005)))
    assert plan.current == "Backoff" and plan.memory.retries == 1
    # the next attempt goes in at another depth, by less than half the bar's thickness (the pads still meet it)
    assert 0 < abs(plan.memory.extra_depth) < BAR_THICKNESS / 2
    assert np.all(a[SINGLE_ARM_ACTION.fingers("right")] > 0)  # fingers open again
    assert plan.memory.attempts == ["grip: closed on nothing"]  # what the plan tried, in its status
    a = plan.act(make_obs())  # the back-off pulls the hand out along its approach axis, fingers open
    assert plan.current == "Backoff" and np.any(a[SINGLE_ARM_ACTION.arm("right")] != 0)


def test_retries_are_bounded_and_recorded():
    plan = cab.make_drawer_plan()
    plan.act(make_obs())
    for _ in range(tuning.GRASP.max_retries + 1):  # every attempt closes on nothing
        plan.start_at("Close")
        plan.memory.hold_target = np.zeros(3)
        for _ in range(tuning.GRASP.close_steps):
            plan.act(make_obs(fingers=(0.0005, 0.0005)))
    tried = ["grip: closed on nothing"] * (tuning.GRASP.max_retries + 1)
    # the plan says what it tried: each attempt's opening mode and how it ended, in its failure and its status
    assert plan.failure == f"Close: gave up after 3 retries (closed on nothing); attempts: {'; '.join(tried)}"
    assert plan.memory.attempts == tried
    assert plan.current == "HoldStill"
    a = plan.act(make_obs())
    assert np.all(a[SINGLE_ARM_ACTION.arm("right")] == 0)  # holds still


def test_a_retry_aims_at_a_grasp_not_tried_yet():
    from submission.hrm.core import Context

    obs = make_obs()  # a 15 cm level bar: its middle, then its two ends
    plan = cab.make_drawer_plan()
    plan.act(obs)
    assert len(plan.memory.tried) == 1  # the first grasp, the bar's middle
    close = next(t for t in plan.subtasks if t.name == "Close")
    ctx = Context(obs, SINGLE_ARM_ACTION, plan.memory, 0, plan.log, plan)
    seen = [plan.memory.grasp.copy()]
    for _ in range(2):
        grasp.retry_grasp(ctx, close, "closed on nothing")
        plan._apply_goto()
        aim.reaim_at_handle(ctx)
        aim.aim_at_next_grasp(ctx)
        assert min(np.linalg.norm(plan.memory.grasp - g) for g in seen) > 0.03  # another place on the bar
        assert abs(plan.memory.rot[2, 1]) == pytest.approx(1.0, abs=1e-3)  # still across the level bar
        seen.append(plan.memory.grasp.copy())
    assert len(plan.memory.tried) == 3 and plan.memory.extra_depth == 0.0
    grasp.retry_grasp(ctx, close, "closed on nothing")  # every candidate tried: the middle again, at the retry's depth
    plan._apply_goto()
    aim.reaim_at_handle(ctx)
    aim.aim_at_next_grasp(ctx)
    assert np.linalg.norm(plan.memory.grasp - seen[0]) < 0.02  # the middle again
    assert abs(plan.memory.extra_depth) < BAR_THICKNESS / 2  # at a depth where the pads still meet the bar


def test_door_plan_estimates_hinge_and_swing_sign():
    plan = cab.make_door_plan()
    plan.act(make_obs(handle_axis="z", handle_center=(-0.33, -0.3, 0.6)))
    m = plan.memory
    # handle near -y edge -> hinge on +y; the free edge (-y) swings toward -x: clockwise, sign -1
    assert m.door.hinge[1] > 0.3 and m.door_sign == -1.0
    plan = cab.make_door_plan()
    plan.act(make_obs(handle_axis="z", handle_center=(-0.33, 0.3, 0.6)))
    assert plan.memory.door.hinge[1] < -0.3 and plan.memory.door_sign == 1.0


def test_factories_return_fresh_plans():
    used = cab.make_door_plan()
    used.act(make_obs(handle_axis="z", handle_center=(-0.33, 0.3, 0.6)))
    fresh = cab.make_door_plan()
    assert isinstance(fresh, Plan) and used.memory.grasp is not None  # no state shared between episodes:
    assert fresh.memory == cmem.CabinetMemory() and fresh.memory is not used.memory
    used.reset()
    assert used.memory == cmem.CabinetMemory()  # a reset plan starts from an empty memory
    assert fresh.step_count == 0 and fresh.current == used.subtasks[0].name


def test_grasp_depth_centres_pads_on_thin_bars_and_pinches_knob_rims():
    thin_bar = cp.HandleEstimate(np.zeros(3), 0.0, 0.15, 0.01, False, 30)
    thick_bar = cp.HandleEstimate(np.zeros(3), 0.0, 0.025, 0.2, True, 30)
    knob = cp.HandleEstimate(np.zeros(3), 0.0, 0.04, 0.038, False, 30)
    assert aim.grasp_depth(thin_bar) < 0  # tip in front of the outer surface so the pads cover the bar
    assert 0 < aim.grasp_depth(thick_bar) <= 0.008
    assert aim.grasp_depth(knob) == 0.0


def test_a_thick_bar_is_gripped_round_its_middle():
    """The pads centre on the bar (half its thickness in), up to a bar 6 cm thick: on a 4.3 cm moulded bar a grip
    on its front curve slips."""
    bar_of = lambda thickness: cp.HandleEstimate(np.zeros(3), 0.0, thickness, 0.5, True, 30)
    pad_centre = lambda est: aim.grasp_depth(est) + tuning.GRASP.pad_length / 2
    assert pad_centre(bar_of(0.043)) == pytest.approx(0.043 / 2 + tuning.GRASP.pad_clearance, abs=0.003)
    assert pad_centre(bar_of(0.043)) > pad_centre(bar_of(0.025)) + 0.008


# -------------------------------------------------------------------------------------- flush pulls (hook)


POCKET_FRONT_X = -0.27


def flush_pull_obs(hole_z=(0.58, 0.62), hole_y=(-0.06, 0.06), spacing=0.006):
    """A front face at x = -0.3 with a hole, and the pocket behind it, which starts at x = POCKET_FRONT_X (3 cm behind
    the face): seen through the hole, lower part only, as the cameras look down into it."""
    obs = make_obs()
    ys, zs = np.arange(-0.35, 0.35, spacing), np.arange(0.45, 0.75, spacing)
    grid = np.array([(y, z) for y in ys for z in zs])
    in_hole = (grid[:, 0] > hole_y[0]) & (grid[:, 0] < hole_y[1]) & (grid[:, 1] > hole_z[0]) & (grid[:, 1] < hole_z[1])
    face = np.column_stack([np.full((~in_hole).sum(), -0.3), grid[~in_hole]])
    seen = grid[in_hole & (grid[:, 1] < hole_z[0] + 0.012)]
    pocket = np.column_stack([np.full(len(seen), POCKET_FRONT_X), seen])
    obs.xyz = np.vstack([face, pocket]).astype(np.float32)
    obs.seg = np.zeros((len(obs.xyz), 3), dtype=bool)
    obs.seg[:, 1] = True
    obs.seg[len(face):, 0] = True
    obs.rgb = np.zeros_like(obs.xyz)
    return obs


def test_flush_pull_is_seen_as_a_hole_and_hooked_with_closed_fingers():
    from maniskill2021.objects.handles import GEOMETRY  # the flush pulls' pocket the objects are built with

    mem = cmem.CabinetMemory()
    assert aim.perceive(flush_pull_obs(), mem)
    assert mem.hook is not None and np.allclose(mem.hook, [0, 0, 1])  # a horizontal hole: hook up
    est = mem.handle
    assert est.center[2] == pytest.approx(0.60, abs=0.008)  # the hole's middle, not the pocket part seen
    assert est.extent_z == pytest.approx(0.04, abs=0.013) and est.extent_t == pytest.approx(0.12, abs=0.013)
    # the closed fingertips go in through the hole, past the lip they then hook behind, and stop inside the pocket,
    # short of its back (a pocket is GEOMETRY.recess_back deep behind the panel); measured: 9 mm into the 15 mm
    assert POCKET_FRONT_X < mem.grasp[0] < POCKET_FRONT_X + GEOMETRY.recess_back
    assert abs(mem.grasp[1]) < 0.06 and abs(mem.grasp[2] - 0.60) < 0.02  # within the 12 x 4 cm hole
    assert abs(mem.rot[1, 1]) == pytest.approx(1.0, abs=1e-3)  # closed fingers lie along the hole
    assert aim.finger_command(mem) == -1.0
    plan = cab.make_drawer_plan()
    action = plan.act(flush_pull_obs())
    assert action[SINGLE_ARM_ACTION.fingers("right")] == pytest.approx(-1.0)


def test_protruding_handle_is_not_hooked():
    mem = cmem.CabinetMemory()
    aim.perceive(make_obs(), mem)
    assert mem.hook is None and aim.finger_command(mem) == 1.0


def test_largest_gap_needs_both_sides_and_width():
    assert cp.largest_gap(np.array([0.0, 0.01, 0.06, 0.07]), 0.03, 0.03, 0.012) == pytest.approx((0.01, 0.06))
    assert cp.largest_gap(np.array([0.0, 0.01, 0.02]), 0.05, 0.01, 0.012) is None  # nothing above
    assert cp.largest_gap(np.array([0.0, 0.005, 0.01]), 0.005, 0.03, 0.012) is None  # no gap wide enough


# -------------------------------------------------------------------------------------- sweeping a door open


def test_sweep_points_lie_along_the_opened_leaf_and_behind_it():
    """The sweep's targets: on the leaf's line turned by the opening angle, `behind` metres off its back face."""
    plan = cab.make_door_plan()
    plan.act(make_obs(handle_axis="z", handle_center=(-0.33, -0.3, 0.6)))  # hinge on +y, opens clockwise
    m = plan.memory
    sweep = next(t for t in plan.subtasks if isinstance(t, cdoor.SweepLeaf))
    hinge = m.door.hinge
    closed = sweep.leaf_point(m, 0.0, 0.4, 0.0)
    assert np.allclose(closed - hinge, [0.0, -0.4], atol=0.02)  # along the closed leaf toward the free edge
    opened = sweep.leaf_point(m, math.pi / 2, 0.4, 0.0)
    assert np.allclose(opened - hinge, [-0.4, 0.0], atol=0.02)  # at 90 degrees the leaf points at the robot
    behind = sweep.leaf_point(m, math.pi / 2, 0.4, 0.05)
    assert np.allclose(behind - opened, [0.0, -0.05], atol=0.01)  # its back face, away from the hinge side


def test_sweep_waits_unless_a_wide_open_leaf_lost_its_grasp():
    plan = cab.make_door_plan()
    obs = make_obs(handle_axis="z", handle_center=(-0.33, -0.3, 0.6))
    plan.act(obs)
    sweep = next(t for t in plan.subtasks if isinstance(t, cdoor.SweepLeaf))
    from submission.hrm.core import Context

    assert sweep(Context(obs, plan.layout, plan.memory, 0, plan.log, plan)) is None and sweep.done


def test_the_hinge_depth_from_a_gripped_handles_path():
    """A handle gripped 0.8 m from an axis 9.5 cm deeper than the leaf suggested: its path says how much deeper."""
    normal = np.array([-1.0, 0.0, 0.0])
    estimated, true = np.array([-0.5, 0.63]), np.array([-0.405, 0.63])
    tip0 = true + np.array([-0.12, -0.8])
    tip = true + rotate_z(tip0[None, :] - true, -0.3)[0]
    assert cdoor.hinge_depth_from_path(estimated, normal, tip0, tip) == pytest.approx(0.095, abs=1e-6)
    assert cdoor.hinge_depth_from_path(estimated, normal, tip0, tip0) is None  # not moved: nothing to tell


def test_the_edge_push_goes_in_beside_the_free_edge_and_pushes_it_toward_the_hinge():
    """Into the gap beside the free edge, half way to the cabinet's front, then toward the hinge ahead of the
    edge: never in front of the edge, so the hand stays on the edge and does not go round it."""
    plan = cab.make_door_plan()
    plan.act(make_obs(handle_axis="z", handle_center=(-0.33, -0.3, 0.6)))  # hinge on +y
    m = plan.memory
    push = next(t for t in plan.subtasks if isinstance(t, cpush.PushFreeEdge))
    width, hinge = m.door.width, m.door.hinge
    along, out = -m.door.hinge_sign * m.lateral0[:2], m.normal0[:2]
    for theta in (0.6, 1.0, 1.5, 2.2):
        edge_along, edge_out = width * math.cos(theta), width * math.sin(theta)
        push.stage = "in"
        going_in = push.target(m, theta) - hinge
        assert going_in @ along > edge_along + 0.05 and 0.0 < going_in @ out < edge_out
        push.stage = "push"
        pushing = push.target(m, theta) - hinge
        assert pushing @ along < edge_along - 0.05 and 0.0 < pushing @ out < edge_out


def test_a_failed_episode_names_what_the_plan_tried():
    from maniskill2021.evaluation.episodes import failure_with_attempts

    tried = ["grip: slipped at 0.52 rad, handed over to the sweep", "sweep: from 0.52 to 1.10 rad"]
    assert failure_with_attempts({"subtask": "SweepLeaf", "failure": None, "attempts": tried}) == (
        "ended in SweepLeaf; attempts: " + "; ".join(tried))
    assert failure_with_attempts({"failure": "x; attempts: y", "attempts": ["y"]}) == "x; attempts: y"  # said once
    assert failure_with_attempts({"failure": "Perceive: no handle points visible"}) == "Perceive: no handle points visible"


def waiting_hand_obs(mem, short_by: float):
    """The scene of make_obs with the base `short_by` metres short of its grasp stance (facing the front, the lift
    at its height) and the arm where Approach holds the hand waiting: only the base is off its target."""
    from submission.hrm import bucket_perception as bp
    from submission.hrm.motion import rot_z

    g = tuning.GRASP
    base = mem.base_xy - np.array([short_by, 0.0])
    waiting = np.asarray(g.reach)[:2] - np.array([g.pre_grasp + g.approach_extra, 0.0])
    drop = float(np.clip(mem.grasp[2] - (mem.lift + g.shoulder_z), -g.approach_max_drop, 0.0))
    target = np.r_[rot_z(-mem.yaw_t)[:2, :2] @ waiting, mem.lift + g.shoulder_z + drop]
    q, pos_err, _ = bp.solve_ik("right", mem.lift, target, rot_z(-mem.yaw_t) @ mem.rot, START_Q)
    assert pos_err < 0.01
    return make_obs(base=tuple(base), yaw=mem.yaw_t, height=mem.lift, q=tuple(q))


@pytest.mark.parametrize("short_by, ends_early", [(0.08, True), (0.3, False)])
def test_an_approach_stopped_short_of_its_stance_goes_on_from_where_it_stands(short_by, ends_early):
    """A base the object holds 8 cm short of its stance (a large microwave's body) goes on to the pre-grasp within
    a few steps instead of waiting out approach_steps; 30 cm short it is not taken for blocked."""
    plan = cab.make_drawer_plan()
    plan.act(make_obs())
    assert plan.current == "Approach"
    obs = waiting_hand_obs(plan.memory, short_by)
    steps = tuning.GRASP.approach_blocked_window + 3
    for _ in range(steps):
        plan.act(obs)
    assert (plan.current != "Approach") == ends_early
    assert steps < tuning.GRASP.approach_steps


def test_a_swing_waits_for_a_hand_whose_turn_lags_the_leaf():
    """The swing's lead shrinks to nothing while the gripped hand's turn lags the leaf's (a thick bar turning
    between the pads pries them open), and is whole while the hand keeps up."""
    door = tuning.DOOR
    assert cdoor.turn_lag_factor(0.0, door) == 1.0
    assert cdoor.turn_lag_factor(door.turn_lag_ok, door) == pytest.approx(1.0)
    assert 0.0 < cdoor.turn_lag_factor(0.5 * (door.turn_lag_ok + door.turn_lag_stop), door) < 1.0
    assert cdoor.turn_lag_factor(door.turn_lag_stop + 0.1, door) == 0.0
