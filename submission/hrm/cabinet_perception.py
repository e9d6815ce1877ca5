"""Perception for the cabinet tasks: front plane, handle geometry, door hinge and opening angle.

Everything works on small point sets taken from the masks (handle, target link), never on the whole cloud.
Conventions (task priors, used only as fallbacks): the cabinet front faces the robot, fronts are vertical.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

UP = np.array([0.0, 0.0, 1.0])
MAX_POINTS = 1500  # subsample a mask to at most this many points (deterministic stride)


@dataclass(frozen=True)
class PerceptionTuning:
    """The cabinet perception's thresholds (m, percentiles in 0-100, point counts)."""
    front_layer_percentile: float = 95.0  # the front panel: link points within front_layer_m of this depth
    front_layer_m: float = 0.03
    front_min_points: int = 10
    front_min_robot_cos: float = 0.5  # a fitted normal more than 60 degrees off the robot direction is implausible
    front_fit_rounds: int = 8
    front_fit_settled_cos: float = 0.99985  # a refit turning the normal less than 1 degree: settled
    handle_outer_layer_m: float = 0.025  # the graspable bar: handle points this close to the outermost
    handle_extent_percentiles: tuple[float, float] = (3.0, 97.0)
    vertical_aspect: float = 1.3  # a handle (or hole) this many times taller than wide is vertical
    face_percentile: float = 97.0  # the face's depth: this percentile of the points along the normal
    local_face_radius_m: float = 0.12  # the face around a handle: points this close to it in the face plane
    face_points: int = 800  # subsample for the whole-link face depth
    hole_band_m: float = 0.012  # a flush pull's hole: face points within this of the row / column through it
    hole_layer_m: float = 0.008  # face points: within this of the face depth
    hole_min_gap_m: float = 0.012  # the narrowest hole
    hole_reach_m: float = 0.03  # a gap must overlap this far around the handle's centre
    hole_inside_keep: float = 0.6  # the middle share of a span whose rows / columns measure the other side
    door_edge_percentiles: tuple[float, float] = (1.0, 99.0)  # the leaf's lateral ends
    door_height_percentiles: tuple[float, float] = (2.0, 98.0)
    leaf_thickness_m: float = 0.02  # the hinge axis sits this far behind the face
    angle_points: int = 600  # subsample for the leaf angle
    angle_min_points: int = 15
    angle_min_radius_m: float = 0.05  # leaf points this close to the hinge say nothing about its direction


PERCEPTION = PerceptionTuning()


def is_vertical(height: float, width: float, tuning: PerceptionTuning = PERCEPTION) -> bool:
    return height > tuning.vertical_aspect * width


def subsample(pts: np.ndarray, n: int = MAX_POINTS) -> np.ndarray:
    pts = np.asarray(pts, dtype=np.float64)
    if len(pts) <= n:
        return pts
    stride = int(np.ceil(len(pts) / n))
    return pts[::stride]


def horizontal_unit(v: np.ndarray, fallback=(-1.0, 0.0, 0.0)) -> np.ndarray:
    v = np.array(v, dtype=np.float64)
    v[2] = 0.0
    n = np.linalg.norm(v)
    if n < 1e-9:
        return np.asarray(fallback, dtype=np.float64)
    return v / n


def plane_normal(pts: np.ndarray) -> tuple[np.ndarray, float]:
    """Unit normal of the best plane through pts (smallest principal axis) and its flatness ratio."""
    c = pts.mean(axis=0)
    _, s, vt = np.linalg.svd(pts - c, full_matrices=False)
    flat = s[-1] / max(s[1], 1e-9)
    return vt[-1], float(flat)


def front_normal(link_pts: np.ndarray, handle_pts: np.ndarray, robot_xy: np.ndarray) -> np.ndarray:
    """Horizontal unit normal of the target link's front face, pointing toward the robot.

    The plane is fitted to the link points that lie near the outermost layer (the front panel), so drawer trays
    or door edges seen at an angle do not tilt it. Fallback: the horizontal direction from the handle to the robot.
    """
    ref = handle_pts.mean(axis=0) if len(handle_pts) else (link_pts.mean(axis=0) if len(link_pts) else np.zeros(3))
    to_robot = horizontal_unit(np.r_[robot_xy - ref[:2], 0.0])
    tuning = PERCEPTION
    if len(link_pts) < tuning.front_min_points:
        return to_robot
    pts = subsample(link_pts)
    n = to_robot
    # fit, keep the front layer along the current normal, refit: seen obliquely, the first layer is a thin strip
    # along the near edge whose fit turns only part of the way toward the true normal, so refit until it settles
    for _ in range(tuning.front_fit_rounds):
        depth = pts @ n
        layer = pts[depth > np.percentile(depth, tuning.front_layer_percentile) - tuning.front_layer_m]
        if len(layer) < tuning.front_min_points:
            break
        normal, _ = plane_normal(layer)
        normal = horizontal_unit(normal, fallback=n)
        if normal @ to_robot < 0:
            normal = -normal
        if normal @ to_robot < tuning.front_min_robot_cos:  # implausible: keep the prior
            break
        settled = normal @ n > tuning.front_fit_settled_cos
        n = normal
        if settled:
            break
    return n


def lateral_axis(n: np.ndarray) -> np.ndarray:
    """Horizontal in-plane axis t = up x n (for a front facing -x, t = -y: the robot's right)."""
    t = np.cross(UP, n)
    return t / max(np.linalg.norm(t), 1e-9)


@dataclass
class HandleEstimate:
    center: np.ndarray  # (3,) grasp centre in the front plane, at the handle's outer surface depth
    outer_depth: float  # max of handle points along n (outermost surface)
    extent_t: float  # lateral extent in the front plane
    extent_z: float  # vertical extent
    vertical: bool  # long axis vertical (fingers should open laterally)
    n_points: int


def estimate_handle(handle_pts: np.ndarray, n: np.ndarray) -> HandleEstimate:
    pts = subsample(handle_pts)
    t = lateral_axis(n)
    depth = pts @ n
    outer = float(np.max(depth))
    # The graspable bar is the outer part of the handle; posts run back to the panel.
    front = pts[depth > outer - PERCEPTION.handle_outer_layer_m]
    if len(front) < 3:
        front = pts
    pt, pz = front @ t, front[:, 2]
    lo_t, hi_t = np.percentile(pt, PERCEPTION.handle_extent_percentiles)
    lo_z, hi_z = np.percentile(pz, PERCEPTION.handle_extent_percentiles)
    ext_t, ext_z = float(hi_t - lo_t), float(hi_z - lo_z)
    center = (0.5 * (lo_t + hi_t)) * t + (0.5 * (lo_z + hi_z)) * UP
    # along n: place the centre on the outer surface (the caller offsets to the bar's middle)
    center = center + (outer - center @ n) * n
    vertical = is_vertical(ext_z, ext_t)
    return HandleEstimate(center, outer, ext_t, ext_z, bool(vertical), len(pts))


def local_front_depth(link_pts: np.ndarray, center: np.ndarray, n: np.ndarray,
                      radius: float = PERCEPTION.local_face_radius_m) -> float | None:
    """Depth along n of the front face around `center` (within `radius` in the face plane): a face fitted over a
    whole tall leaf tilts by a few degrees, which over its width is more than a shallow handle's depth."""
    pts = subsample(link_pts)
    offset = pts - center
    in_plane = offset - np.outer(offset @ n, n)
    near = pts[np.linalg.norm(in_plane, axis=1) < radius]
    if len(near) < PERCEPTION.front_min_points:
        return None
    return float(np.percentile(near @ n, PERCEPTION.face_percentile))


def largest_gap(values: np.ndarray, around: float, reach: float, min_gap: float) -> tuple[float, float] | None:
    """The widest gap between consecutive samples that overlaps [around - reach, around + reach], if it is wider
    than min_gap and closed on both sides."""
    values = np.sort(np.asarray(values, dtype=np.float64))
    if len(values) < 2:
        return None
    low, high = values[:-1], values[1:]
    overlaps = (high > around - reach) & (low < around + reach)
    if not overlaps.any():
        return None
    widths = np.where(overlaps, high - low, -np.inf)
    k = int(np.argmax(widths))
    return (float(low[k]), float(high[k])) if widths[k] >= min_gap else None


def estimate_hole(link_pts: np.ndarray, est: HandleEstimate, n: np.ndarray, face: float,
                  band: float = PERCEPTION.hole_band_m, layer: float = PERCEPTION.hole_layer_m,
                  min_gap: float = PERCEPTION.hole_min_gap_m,
                  reach: float = PERCEPTION.hole_reach_m) -> tuple[np.ndarray, float, float] | None:
    """A flush pull's hole in the front face: (centre on the face, lateral width, height), from the face points missing
    around the pocket seen through it (the pocket alone is seen only in part: the cameras look down into it).
    None when the face points above and below it do not close the gap."""
    t = lateral_axis(n)
    pts = subsample(link_pts)
    front = pts[pts @ n > face - layer]
    ct, cz = float(est.center @ t), float(est.center[2])
    pt, pz = front @ t, front[:, 2]
    vertical = largest_gap(pz[np.abs(pt - ct) < band], cz, reach, min_gap)
    if vertical is None:
        return None
    mid_z = 0.5 * (vertical[0] + vertical[1])
    # far away the face is sampled every 1-2 cm: without a closed row, the pocket's own lateral extent stands in
    lateral = (largest_gap(pt[np.abs(pz - mid_z) < band], ct, reach, min_gap)
               or (ct - 0.5 * est.extent_t, ct + 0.5 * est.extent_t))
    # again, each across the other's span: all the face rows (columns) beside the hole, not one sparse line of them
    vertical = largest_gap(pz[inside(pt, lateral)], mid_z, reach, min_gap) or vertical
    lateral = largest_gap(pt[inside(pz, vertical)], 0.5 * (lateral[0] + lateral[1]), reach, min_gap) or lateral
    mid_t, mid_z = 0.5 * (lateral[0] + lateral[1]), 0.5 * (vertical[0] + vertical[1])
    center = mid_t * t + mid_z * UP + (face - (mid_t * t + mid_z * UP) @ n) * n
    return center, float(lateral[1] - lateral[0]), float(vertical[1] - vertical[0])


def inside(values: np.ndarray, span: tuple[float, float], keep: float = PERCEPTION.hole_inside_keep) -> np.ndarray:
    """Which values lie in the middle `keep` fraction of span."""
    middle, half = 0.5 * (span[0] + span[1]), 0.5 * keep * (span[1] - span[0])
    return np.abs(values - middle) < half


def grasp_rotation(n: np.ndarray, opening_axis: np.ndarray, reference: np.ndarray | None = None) -> np.ndarray:
    """Hand rotation (columns x, y, z) with approach z = -n and finger opening y along opening_axis.

    Of the two symmetric grasps (y and -y) the one closer to `reference` (a 3x3 rotation) is returned.
    """
    z = -np.asarray(n, dtype=np.float64)
    z /= np.linalg.norm(z)
    y = np.asarray(opening_axis, dtype=np.float64) - z * (z @ opening_axis)
    y /= np.linalg.norm(y)
    candidates = []
    for s in (1.0, -1.0):
        ys = s * y
        candidates.append(np.column_stack([np.cross(ys, z), ys, z]))
    if reference is None:
        return candidates[0]
    scores = [np.trace(c.T @ reference) for c in candidates]
    return candidates[int(np.argmax(scores))]


def front_depth(link_pts: np.ndarray, handle_mask_pts: np.ndarray | None, n: np.ndarray) -> float | None:
    """Depth along n of the link's front face (robust high percentile of non-handle link points)."""
    if len(link_pts) < PERCEPTION.front_min_points:
        return None
    pts = subsample(link_pts, PERCEPTION.face_points)
    return float(np.percentile(pts @ n, PERCEPTION.face_percentile))


# ------------------------------------------------------------------------------------------------ doors


@dataclass
class DoorEstimate:
    hinge: np.ndarray  # (2,) xy of the hinge axis (back corner of the hinge edge on the front plane)
    hinge_sign: float  # +1: hinge on the +t side of the handle, -1: on the -t side
    width: float  # door leaf width (hinge to free edge) in the front plane
    free_edge: np.ndarray  # (2,) xy of the free edge at rest
    z_range: tuple


def estimate_door(link_pts: np.ndarray, handle_center: np.ndarray, n: np.ndarray) -> DoorEstimate:
    """Hinge side = the door edge farther from the handle (handles sit near the free edge)."""
    pts = subsample(link_pts)
    t = lateral_axis(n)
    pt = pts @ t
    lo, hi = np.percentile(pt, PERCEPTION.door_edge_percentiles)
    hc = handle_center @ t
    hinge_sign = 1.0 if (hi - hc) > (hc - lo) else -1.0
    hinge_t, free_t = (hi, lo) if hinge_sign > 0 else (lo, hi)
    depth = pts @ n
    face = float(np.percentile(depth, PERCEPTION.face_percentile))
    base = face * n - PERCEPTION.leaf_thickness_m * n  # the hinge axis sits at the back of the leaf
    hinge = (base + hinge_t * t)[:2]
    free = (base + free_t * t)[:2]
    z_lo, z_hi = np.percentile(pts[:, 2], PERCEPTION.door_height_percentiles)
    return DoorEstimate(hinge, hinge_sign, float(hi - lo), free, (float(z_lo), float(z_hi)))


def door_angle(link_pts: np.ndarray, handle_pts: np.ndarray, door: DoorEstimate, n: np.ndarray) -> float | None:
    """Opening angle of the door leaf from its points: angle of (leaf centroid - hinge) relative to the closed leaf.

    The closed leaf runs from the hinge toward -hinge_sign * t; opening swings it toward +n (outward).
    """
    if len(link_pts) < PERCEPTION.angle_min_points:
        return None
    pts = subsample(link_pts, PERCEPTION.angle_points)
    t = lateral_axis(n)
    rel = pts[:, :2] - door.hinge
    a_t = rel @ t[:2] * (-door.hinge_sign)  # along the closed leaf, from the hinge to the free edge
    a_n = rel @ n[:2]  # outward
    far = np.hypot(a_t, a_n) > PERCEPTION.angle_min_radius_m
    if far.sum() < PERCEPTION.front_min_points:
        return None
    # direction of the leaf: principal axis of its points in the (t, n) plane (unbiased by the leaf thickness)
    q = np.column_stack([a_t[far], a_n[far]])
    c = q.mean(axis=0)
    _, _, vt = np.linalg.svd(q - c, full_matrices=False)
    d = vt[0]
    if d @ c < 0:
        d = -d
    return float(np.arctan2(d[1], d[0]))
