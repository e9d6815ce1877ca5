"""MoveBucket perception and arm IK helpers: bucket, ball and platform estimates from the point cloud.

All functions are pure numpy on world-frame point sets (already stripped of robot points) so they can be unit
tested on synthetic clouds. Frames: "base frame" means x forward / y left of the mobile base, z = world height.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional

import numpy as np

from spec2021 import colour_marker

from .. import kinematics as kin

# 2021 task conventions, used only as priors / plausibility bounds.
PLATFORM_TOP_Z = 0.1
PLATFORM_HALF = 0.3
BALL_RADIUS = 0.05
# The far extreme of the wall band is the inner wall, whose lower part the near rim hides: the mid-point of the
# extremes lies nearer than the axis. Measured on 60 levels outside the evaluator's (3000-3029 of both splits):
# 4 mm of half wall plus a mean occlusion bias of 5.9 mm.
FAR_EXTREME_BIAS = 0.0099



@dataclass(frozen=True)
class BucketPerceptionTuning:
    """MoveBucket perception's and side-press IK's thresholds (m, rad, percentiles in 0-100, point counts)."""
    # the rim
    rim_z_range_m: tuple[float, float] = (0.14, 0.42)  # where a bucket's top edge may be
    rim_bin_m: float = 0.01
    rim_min_points: int = 10
    rim_percentile: float = 90.0
    rim_default_m: float = 0.25  # with no points at all
    # the body
    ball_min_points: int = 5
    tall_above_platform_m: float = 0.015  # bucket points stand this far above the platform top
    cluster_min_points: int = 20
    search_radius_m: float = 0.28  # the bucket: points this close to the seed
    floor_z_m: float = 0.005
    wall_band_bottom_m: float = 0.03  # the wall band: from this height ...
    wall_band_below_rim_m: float = 0.07  # ... to this far below the rim (no handle, no ears)
    wall_band_min_points: int = 10
    extreme_percentiles: tuple[float, float] = (0.5, 99.5)  # the body's extremes
    # the grasp height (grasp_height)
    grasp_below_rim_m: float = 0.075  # under the ears and the lying handle
    grasp_z_range_m: tuple[float, float] = (0.08, 0.3)
    # the lateral half width (lateral_half_width)
    width_band_m: float = 0.03  # points within this of the grasp height ...
    width_line_m: float = 0.035  # ... and this close to the line through the centre
    width_min_offset_m: float = 0.03  # a side's points lie this far off the centre line
    width_min_points: int = 3
    width_default_m: float = 0.16
    width_range_m: tuple[float, float] = (0.08, 0.3)
    # the platform
    platform_layer_m: float = 0.008  # platform-top points: within this of its height
    platform_exclude_m: float = 0.3  # away from the bucket
    platform_min_points: int = 60
    platform_blob_m: float = 0.7  # the biggest blob: points this close to the median
    platform_angle_step_deg: float = 2.0
    platform_short_side_m: float = 0.06  # a side shorter than the known one by this is partly hidden
    # the side-press IK
    ik_position_tolerance_m: float = 1e-3
    ik_rotation_tolerance: float = 1e-2
    ik_damping: float = 0.05
    ik_max_step: float = 0.3  # rad per iteration
    ik_limit_margin: float = 0.05  # rad inside the joint limits
    ik_rotation_weight: float = 0.5
    ik_roll_score_weight: float = 0.1  # a pose's score: position error + this x rotation error ...
    ik_motion_score_weight: float = 0.01  # ... + this x joint motion from the start


PERCEPTION = BucketPerceptionTuning()

ARM_LIMITS = np.array([[-2.8973, 2.8973], [-1.7628, 1.7628], [-2.8973, 2.8973], [-3.0718, -0.0698],
                       [-2.8973, 2.8973], [-0.0175, 3.7525], [-2.8973, 2.8973]])


def cyan_mask(rgb: np.ndarray) -> np.ndarray:
    """The ball's colour (the task's "cyan_ball" colour marker in spec2021)."""
    return colour_marker("MoveBucket", "cyan_ball").mask(rgb)


@dataclass
class BucketEstimate:
    center: np.ndarray  # world xy of the bucket axis
    rim_z: float  # height of the top edge
    half_width: float  # lateral half width (perpendicular to the view direction) at the grasp height
    outer_half_width: float  # lateral half width of everything (rim, ears, handle)
    grasp_z: float  # height at which the hands press
    n_points: int
    ball: Optional[np.ndarray]  # world xyz of the ball centre estimate, or None


@dataclass
class PlatformEstimate:
    center: np.ndarray  # world xy
    angle: float  # orientation of the box edges (mod pi/2)
    extent: np.ndarray  # observed side lengths along its two edge axes
    n_points: int
    from_prior: bool  # True when the cloud did not show the platform and the convention was used


def grasp_height(rim_z: float) -> float:
    """Press as high as possible (the body then hangs below the press line like a pendulum, which keeps it
    level), but under the ears and the lying handle, which sit from 1.5-4 cm below the rim upward."""
    return float(np.clip(max(rim_z - PERCEPTION.grasp_below_rim_m, 0.5 * rim_z), *PERCEPTION.grasp_z_range_m))


def rim_height(z: np.ndarray) -> float:
    """The top edge shows as a dense band of points (rim top faces and the inner wall seen from above)."""
    t = PERCEPTION
    z = np.asarray(z)
    low, high = t.rim_z_range_m
    cand = z[(z > low) & (z < high)]
    if len(cand) < t.rim_min_points:
        return float(np.percentile(z, t.rim_percentile)) if len(z) else t.rim_default_m
    hist, edges = np.histogram(cand, bins=np.arange(low, high + 0.5 * t.rim_bin_m, t.rim_bin_m))
    k = int(np.argmax(hist))
    band = cand[(cand >= edges[k] - t.rim_bin_m) & (cand < edges[k + 1] + t.rim_bin_m)]
    return float(np.percentile(band, t.rim_percentile))


def estimate_bucket(xyz: np.ndarray, rgb: np.ndarray, base_xy: np.ndarray,
                    search_radius: float = PERCEPTION.search_radius_m) -> Optional[BucketEstimate]:
    """Bucket from non-robot, non-floor points: the tall cluster (above the platform top) in the scene.

    Centre = mid-point of the extremes of the wall band (which excludes handle and ears) along the view
    direction and across it; both extremes of a symmetric body are visible (near outer wall, far inner wall).
    """
    t = PERCEPTION
    xyz = np.asarray(xyz, dtype=np.float64)
    cy = cyan_mask(rgb)
    ball = xyz[cy].mean(axis=0) if cy.sum() >= t.ball_min_points else None
    tall = (xyz[:, 2] > PLATFORM_TOP_Z + t.tall_above_platform_m) & ~cy
    if tall.sum() < t.cluster_min_points:
        return None
    seed = np.median(xyz[tall, :2], axis=0)
    for _ in range(2):  # re-centre the seed once on the tall points near it
        near_tall = tall & (np.linalg.norm(xyz[:, :2] - seed, axis=1) < search_radius)
        if near_tall.sum() < t.cluster_min_points:
            return None
        seed = np.median(xyz[near_tall, :2], axis=0)
    near = (np.linalg.norm(xyz[:, :2] - seed, axis=1) < search_radius) & ~cy & (xyz[:, 2] > t.floor_z_m)
    pts = xyz[near]
    rim = rim_height(pts[:, 2])
    u = seed - np.asarray(base_xy, dtype=np.float64)
    u = u / max(np.linalg.norm(u), 1e-6)
    v = np.array([-u[1], u[0]])
    band = pts[(pts[:, 2] > t.wall_band_bottom_m) & (pts[:, 2] < rim - t.wall_band_below_rim_m)]
    if len(band) < t.cluster_min_points:
        band = pts[(pts[:, 2] > t.wall_band_bottom_m) & (pts[:, 2] < rim)]
    if len(band) < t.wall_band_min_points:
        return None
    pu, pv = band[:, :2] @ u, band[:, :2] @ v
    first, last = t.extreme_percentiles
    cu = 0.5 * (np.percentile(pu, first) + np.percentile(pu, last)) + FAR_EXTREME_BIAS
    cv = 0.5 * (np.percentile(pv, first) + np.percentile(pv, last))
    center = cu * u + cv * v
    zc = grasp_height(rim)
    half = lateral_half_width(pts, center, u, zc)
    outer = float(np.percentile(np.abs((pts[:, :2] - center) @ v), last))
    return BucketEstimate(center=center, rim_z=rim, half_width=half, outer_half_width=outer, grasp_z=zc,
                          n_points=int(near.sum()), ball=ball)


def lateral_half_width(pts: np.ndarray, center: np.ndarray, u: np.ndarray, z: float,
                       dz: float = PERCEPTION.width_band_m, du: float = PERCEPTION.width_line_m) -> float:
    """Half width of the body across the view direction `u`, on the line through the centre at height z."""
    pts = np.asarray(pts, dtype=np.float64)
    v = np.array([-u[1], u[0]])
    d = pts[:, :2] - center
    pu, pv = d @ u, d @ v
    band = np.abs(pts[:, 2] - z) < dz
    line = band & (np.abs(pu) < du)
    t = PERCEPTION
    widths = []
    for sgn in (1.0, -1.0):
        side = line & (sgn * pv > t.width_min_offset_m)
        if side.sum() >= t.width_min_points:
            widths.append(float(np.max(sgn * pv[side])))
        else:
            side = band & (sgn * pv > t.width_min_offset_m)
            widths.append(float(np.max(sgn * pv[side])) if side.any() else np.nan)
    w = np.array(widths)
    if np.all(np.isnan(w)):
        return t.width_default_m
    return float(np.clip(np.nanmean(w), *t.width_range_m))


def estimate_platform(xyz: np.ndarray, exclude_xy: Optional[np.ndarray] = None,
                      exclude_r: float = PERCEPTION.platform_exclude_m, min_points: int = PERCEPTION.platform_min_points,
                      viewer_xy: Optional[np.ndarray] = None) -> PlatformEstimate:
    """The platform: the large horizontal patch at the platform-top height, away from the bucket.

    Orientation from the minimum-area bounding rectangle of the patch; centre = its middle. When an edge
    axis shows less than the known side length (part hidden, e.g. behind the bucket), the centre is put a half
    side behind the edge nearer to the viewer (the camera sees its near edge). Falls back to the 2021
    convention (origin).
    """
    t = PERCEPTION
    xyz = np.asarray(xyz, dtype=np.float64)
    top = np.abs(xyz[:, 2] - PLATFORM_TOP_Z) < t.platform_layer_m
    if exclude_xy is not None:
        top &= np.linalg.norm(xyz[:, :2] - exclude_xy, axis=1) > exclude_r
    p = xyz[top, :2]
    if len(p) >= min_points:
        # keep the biggest blob: drop points far from the median (other flat bits at z=0.1 are small)
        med = np.median(p, axis=0)
        p = p[np.linalg.norm(p - med, axis=1) < t.platform_blob_m]
    if len(p) < min_points:
        return PlatformEstimate(np.zeros(2), 0.0, np.zeros(2), int(len(p)), True)
    best = None
    first, last = t.extreme_percentiles
    for ang in np.deg2rad(np.arange(0.0, 90.0, t.platform_angle_step_deg)):
        c, s = math.cos(ang), math.sin(ang)
        a, b = p @ np.array([c, s]), p @ np.array([-s, c])
        lo = np.array([np.percentile(a, first), np.percentile(b, first)])
        hi = np.array([np.percentile(a, last), np.percentile(b, last)])
        area = np.prod(hi - lo)
        if best is None or area < best[0]:
            best = (area, ang, lo, hi, np.array([a.mean(), b.mean()]))
    _, ang, lo, hi, mean = best
    ext = hi - lo
    mid = 0.5 * (lo + hi)
    c, s = math.cos(ang), math.sin(ang)
    if viewer_xy is not None:
        view = np.array([np.dot(viewer_xy, [c, s]), np.dot(viewer_xy, [-s, c])])
        for k in range(2):
            if ext[k] < 2 * PLATFORM_HALF - t.platform_short_side_m:
                near_lo = abs(view[k] - lo[k]) < abs(view[k] - hi[k])
                mid[k] = lo[k] + PLATFORM_HALF if near_lo else hi[k] - PLATFORM_HALF
    center = mid[0] * np.array([c, s]) + mid[1] * np.array([-s, c])
    return PlatformEstimate(center, float(ang), ext, int(len(p)), False)


# ---------------------------------------------------------------- arm kinematics (base frame)

def press_rotation(side: str, roll_sign: float) -> np.ndarray:
    """Hand frame for pressing inward from the side: approach z across the base toward the middle,
    finger opening y along the base x axis (horizontal), hand thickness x vertical."""
    s = -1.0 if side == "right" else 1.0
    zax = np.array([0.0, -s, 0.0])
    yax = np.array([roll_sign, 0.0, 0.0])
    xax = np.cross(yax, zax)
    return np.stack([xax, yax, zax], axis=1)


def solve_ik(side: str, height: float, target: np.ndarray, rot: np.ndarray, q_init: np.ndarray,
             iters: int = 80, rot_weight: float = PERCEPTION.ik_rotation_weight) -> tuple[np.ndarray, float, float]:
    """Damped least-squares IK in the base frame (base at the origin, yaw 0, given lift height)."""
    base_tf = kin.base_transform(0.0, 0.0, 0.0, height)
    q = np.array(q_init, dtype=np.float64)
    w = np.array([1, 1, 1, rot_weight, rot_weight, rot_weight])
    pe = re = np.inf
    for _ in range(iters):
        tip, r, jac = kin.tip_and_jacobian(base_tf, q, side)
        e = np.concatenate([target - tip, kin.rotation_error(r, rot)])
        pe, re = float(np.linalg.norm(e[:3])), float(np.linalg.norm(e[3:]))
        t = PERCEPTION
        if pe < t.ik_position_tolerance_m and re < t.ik_rotation_tolerance:
            break
        dq = kin.dls_joint_rates(jac, e, damping=t.ik_damping, weights=w)
        n = np.linalg.norm(dq)
        if n > t.ik_max_step:
            dq *= t.ik_max_step / n
        q = np.clip(q + dq, ARM_LIMITS[:, 0] + t.ik_limit_margin, ARM_LIMITS[:, 1] - t.ik_limit_margin)
    return q, pe, re


def solve_press_ik(side: str, height: float, target: np.ndarray, q_init: np.ndarray, iters: int = 80):
    """IK for the side-press pose, trying both hand rolls; returns the best (q, pos_err, rot_err)."""
    best = None
    for roll in (1.0, -1.0):
        q, pe, re = solve_ik(side, height, target, press_rotation(side, roll), q_init, iters)
        score = pe + PERCEPTION.ik_roll_score_weight * re + PERCEPTION.ik_motion_score_weight * float(np.linalg.norm(q - q_init))
        if best is None or score < best[0]:
            best = (score, q, pe, re)
    return best[1], best[2], best[3]
