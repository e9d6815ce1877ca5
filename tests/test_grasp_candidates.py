"""Grasp candidates on hand-made handle point sets (a lever on a hub, an edge strip, a bow, a knob, two bars) and
the rule that a grasp is never tried twice. The face is the plane x = 0 seen from -x (normal -x)."""
import numpy as np

from submission.hrm.grasp_candidates import FINGER_ROOM_M, LONG_PART_M, MIN_STANDOFF_M, grasp_candidates, untried

NORMAL = np.array([-1.0, 0.0, 0.0])  # toward the robot; lateral axis = up x normal = -y
FACE = 0.0


def grid(y_range, z_range, standoff, step=0.004):
    """Points of a flat patch parallel to the face at `standoff` in front of it (x = -standoff)."""
    ys, zs = np.arange(*y_range, step), np.arange(*z_range, step)
    yy, zz = np.meshgrid(ys, zs)
    return np.column_stack([np.full(yy.size, -standoff), yy.ravel(), zz.ravel()])


def disc(center_yz, radius, standoff, step=0.004):
    pts = grid((center_yz[0] - radius, center_yz[0] + radius), (center_yz[1] - radius, center_yz[1] + radius), standoff, step)
    return pts[np.hypot(pts[:, 1] - center_yz[0], pts[:, 2] - center_yz[1]) <= radius]


def opening_is_vertical(c) -> bool:
    return abs(c.opening_axis[2]) > 0.9


def test_a_lever_on_a_hub_offers_its_middle_and_its_free_end_with_the_fingers_opening_across_the_bar():
    hub = disc((0.0, 1.0), 0.025, 0.10)
    bar = grid((0.0, 0.15), (0.99, 1.01), 0.095)  # runs 15 cm to +y from the hub, 2 cm tall
    candidates = grasp_candidates(np.concatenate([hub, bar]), NORMAL, FACE)
    assert candidates[0].kind == "across" and opening_is_vertical(candidates[0])  # across a level bar: up and down
    ends = [c for c in candidates if c.kind == "end"]
    assert len(ends) == 2 and all(opening_is_vertical(c) for c in ends)
    free_end = max(ends, key=lambda c: c.center[1])
    assert free_end.center[1] > 0.10  # the lever's free end, away from the hub
    assert all(c.center[0] < -0.09 for c in candidates)  # at the outer surface, not the face


def test_an_edge_strip_that_barely_stands_off_is_a_candidate_but_ranks_below_a_bar_with_room():
    strip = grid((0.40, 0.415), (0.3, 0.9), 0.012)  # a strip along the free edge, 1.2 cm proud of the face
    bar = grid((0.0, 0.02), (0.5, 0.7), 0.04)
    candidates = grasp_candidates(np.concatenate([strip, bar]), NORMAL, FACE)
    assert {round(c.standoff, 3) for c in candidates} == {0.012, 0.04}
    assert candidates[0].standoff >= FINGER_ROOM_M  # the bar has room behind it: tried first
    strip_grasps = [c for c in candidates if c.standoff < FINGER_ROOM_M]
    assert strip_grasps and not opening_is_vertical(strip_grasps[0])  # across a vertical strip: sideways
    # the same strip on its own is still offered: the plan has something to try
    assert grasp_candidates(strip, NORMAL, FACE)[0].standoff > MIN_STANDOFF_M


def test_a_bow_is_one_part_grasped_at_its_middle_not_at_its_posts():
    posts = np.concatenate([grid((-0.002, 0.002), (z - 0.005, z + 0.005), s) for z in (0.45, 0.75) for s in np.arange(0.0, 0.035, 0.004)])
    bow = np.concatenate([grid((-0.006, 0.006), (0.45, 0.75), 0.035), grid((-0.006, 0.006), (0.45, 0.75), 0.047)])
    candidates = grasp_candidates(np.concatenate([posts, bow]), NORMAL, FACE)
    middle = candidates[0]
    assert middle.kind == "across" and abs(middle.center[2] - 0.6) < 0.01 and not opening_is_vertical(middle)
    assert middle.length > LONG_PART_M and {c.kind for c in candidates} == {"across", "end"}


def test_a_knob_offers_both_orientations():
    knob = disc((0.2, 0.8), 0.015, 0.03)
    candidates = grasp_candidates(knob, NORMAL, FACE)
    assert [c.kind for c in candidates] == ["across", "turned"]
    assert opening_is_vertical(candidates[0]) != opening_is_vertical(candidates[1])
    assert np.allclose(candidates[0].center, candidates[1].center)


def test_two_separate_bars_are_two_parts_and_nothing_in_front_of_the_face_is_no_candidate():
    left, right = grid((-0.2, -0.18), (0.5, 0.7), 0.04), grid((0.18, 0.2), (0.5, 0.7), 0.04)
    middles = [c for c in grasp_candidates(np.concatenate([left, right]), NORMAL, FACE) if c.kind == "across"]
    assert sorted(round(float(c.center[1]), 2) for c in middles) == [-0.19, 0.19]
    assert grasp_candidates(grid((0.0, 0.1), (0.5, 0.6), 0.002), NORMAL, FACE) == []  # flush with the face
    assert grasp_candidates(np.zeros((0, 3)), NORMAL, FACE) == []


def test_a_grasp_is_never_tried_twice():
    hub, bar = disc((0.0, 1.0), 0.025, 0.10), grid((0.0, 0.15), (0.99, 1.01), 0.095)
    candidates = grasp_candidates(np.concatenate([hub, bar]), NORMAL, FACE)
    tried: set = set()
    order = []
    for _ in range(len(candidates) + 2):
        remaining = untried(candidates, tried)
        if not remaining:
            break
        order.append(remaining[0])
        tried.add(remaining[0].key())
    assert len({c.key() for c in order}) == len(order) == len({c.key() for c in candidates})
    # the same handle seen again after it moved (a drawer pulled 4 cm, a leaf shifted): the same grasps, all tried
    moved = grasp_candidates(np.concatenate([hub, bar]) + [-0.04, 0.031, 0.0], NORMAL, FACE - 0.04)
    assert untried(moved, tried) == []
