"""Perception for the cabinet tasks: front plane, handle geometry, door hinge and opening angle.

Everything works on small point sets taken from the masks (handle, target link), never on the whole cloud.
Conventions (task priors, used only as fallbacks): the cabinet front faces the robot, fronts are vertical.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

UP = np.array([0.0, 0.0, 1.0])
MAX_POINTS = 1500  # subsample a mask to at most this many points (deterministic stride)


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
    if len(link_pts) < 10:
        return to_robot
    pts = subsample(link_pts)
    n = to_robot
    for _ in range(2):  # fit, keep the front layer along the current normal, refit
        depth = pts @ n
        layer = pts[depth > np.percentile(depth, 95) - 0.03]
        if len(layer) < 10:
            break
        normal, _ = plane_normal(layer)
        normal = horizontal_unit(normal, fallback=n)
        if normal @ to_robot < 0:
            normal = -normal
        if normal @ to_robot < 0.5:  # implausible (> 60 degrees off the robot direction): keep the prior
            break
        n = normal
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
    front = pts[depth > outer - 0.025]
    if len(front) < 3:
        front = pts
    pt, pz = front @ t, front[:, 2]
    lo_t, hi_t = np.percentile(pt, [3, 97])
    lo_z, hi_z = np.percentile(pz, [3, 97])
    ext_t, ext_z = float(hi_t - lo_t), float(hi_z - lo_z)
    center = (0.5 * (lo_t + hi_t)) * t + (0.5 * (lo_z + hi_z)) * UP
    # along n: place the centre on the outer surface (the caller offsets to the bar's middle)
    center = center + (outer - center @ n) * n
    vertical = ext_z > 1.3 * ext_t
    return HandleEstimate(center, outer, ext_t, ext_z, bool(vertical), len(pts))


def local_front_depth(link_pts: np.ndarray, center: np.ndarray, n: np.ndarray, radius: float = 0.12) -> float | None:
    """Depth along n of the front face around `center` (within `radius` in the face plane): a face fitted over a
    whole tall leaf tilts by a few degrees, which over its width is more than a shallow handle's depth."""
    pts = subsample(link_pts)
    offset = pts - center
    in_plane = offset - np.outer(offset @ n, n)
    near = pts[np.linalg.norm(in_plane, axis=1) < radius]
    if len(near) < 10:
        return None
    return float(np.percentile(near @ n, 97))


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
                  band: float = 0.012, layer: float = 0.008, min_gap: float = 0.012,
                  reach: float = 0.03) -> tuple[np.ndarray, float, float] | None:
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


def inside(values: np.ndarray, span: tuple[float, float], keep: float = 0.6) -> np.ndarray:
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
    if len(link_pts) < 10:
        return None
    pts = subsample(link_pts, 800)
    return float(np.percentile(pts @ n, 97))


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
    lo, hi = np.percentile(pt, [1, 99])
    hc = handle_center @ t
    hinge_sign = 1.0 if (hi - hc) > (hc - lo) else -1.0
    hinge_t, free_t = (hi, lo) if hinge_sign > 0 else (lo, hi)
    depth = pts @ n
    face = float(np.percentile(depth, 97))
    # The hinge axis sits at the back of the leaf; the leaf is ~2 cm thick.
    base = face * n - 0.02 * n
    hinge = (base + hinge_t * t)[:2]
    free = (base + free_t * t)[:2]
    z_lo, z_hi = np.percentile(pts[:, 2], [2, 98])
    return DoorEstimate(hinge, hinge_sign, float(hi - lo), free, (float(z_lo), float(z_hi)))


def door_angle(link_pts: np.ndarray, handle_pts: np.ndarray, door: DoorEstimate, n: np.ndarray) -> float | None:
    """Opening angle of the door leaf from its points: angle of (leaf centroid - hinge) relative to the closed leaf.

    The closed leaf runs from the hinge toward -hinge_sign * t; opening swings it toward +n (outward).
    """
    if len(link_pts) < 15:
        return None
    pts = subsample(link_pts, 600)
    t = lateral_axis(n)
    rel = pts[:, :2] - door.hinge
    a_t = rel @ t[:2] * (-door.hinge_sign)  # along the closed leaf, from the hinge to the free edge
    a_n = rel @ n[:2]  # outward
    far = np.hypot(a_t, a_n) > 0.05
    if far.sum() < 10:
        return None
    # direction of the leaf: principal axis of its points in the (t, n) plane (unbiased by the leaf thickness)
    q = np.column_stack([a_t[far], a_n[far]])
    c = q.mean(axis=0)
    _, _, vt = np.linalg.svd(q - c, full_matrices=False)
    d = vt[0]
    if d @ c < 0:
        d = -d
    return float(np.arctan2(d[1], d[0]))
