"""PushChair perception from the point cloud: the red target sphere, the chair's points, seat layer and centre.

All functions are pure numpy on world-frame arrays so they can be unit-tested on synthetic clouds.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np

TARGET_RADIUS = 0.15  # 2021 task convention: a sphere of this radius centred on the floor


@dataclass(frozen=True)
class ChairPerceptionTuning:
    """PushChair perception's thresholds (m, colours in [0, 1], percentiles in 0-100, point counts)."""
    # the red target
    target_red_min: float = 0.35  # saturated red: r above this, g and b below target_gb_max, r 6x the larger
    target_gb_max: float = 0.08
    target_red_ratio: float = 6.0
    target_max_z_m: float = 0.2
    target_min_points: int = 8
    target_fit_iterations: int = 10
    target_fit_tolerance_m: float = 1e-5
    target_fit_max_offset_m: float = 0.05  # a fit farther than radius + this from the points' mean: take the mean
    # the scene and the chair's points
    scene_min_z_m: float = 0.003
    scene_max_z_m: float = 1.6
    floor_z_m: float = 0.01  # points below this are the floor
    target_band_m: float = 0.03  # points below the target's top + this may be target points
    target_near_m: float = 0.01  # ... and those this close beyond its radius, if reddish
    reddish_ratio: float = 2.0  # reddish: r > ratio * g + offset
    reddish_offset: float = 0.2
    max_chair_points: int = 4000
    # the seat
    seat_z_range_m: tuple[float, float] = (0.28, 0.75)  # where the cushion top may be
    seat_bin_m: float = 0.01
    seat_min_points: int = 20
    seat_layer_half_m: float = 0.02  # points within this of the seat top height form the seat layer
    seat_size_prior_m: float = 0.46  # typical cushion width/depth, used when one side of the seat is occluded
    min_seat_depth_m: float = 0.37  # a visible cushion depth below this means occlusion
    seat_extent_percentiles: tuple[float, float] = (2.0, 98.0)
    layer_min_points: int = 15
    layer_blob_radius_m: float = 0.4  # the seat layer's main blob: points this close to its median
    layer_min_width_m: float = 0.2  # a cushion top is at least this wide across the view ...
    layer_bin_m: float = 0.05  # ... and in bins this wide across it
    layer_min_depth_m: float = 0.1  # ... most bins reach this far along the view (a backrest slice does not)
    layer_width_percentiles: tuple[float, float] = (5.0, 95.0)
    chair_min_points: int = 30
    default_seat_z_m: float = 0.47  # the seat height when only the hub is seen
    # the star base's hub (when the cushion is hidden)
    hub_z_range_m: tuple[float, float] = (0.04, 0.16)
    hub_grid_m: float = 0.03
    hub_reach_m: float = 0.4
    hub_max_points: int = 250
    hub_min_points: int = 25
    hub_angle_bins: int = 72
    hub_top_bins: int = 6  # the spokes: points in the fullest bins
    hub_spoke_range_m: tuple[float, float] = (0.06, 0.45)
    hub_min_score: float = 0.3
    top_percentile: float = 99.0  # the chair's top height


PERCEPTION = ChairPerceptionTuning()


def red_mask(rgb: np.ndarray, xyz: Optional[np.ndarray] = None, max_z: float = PERCEPTION.target_max_z_m) -> np.ndarray:
    """Saturated red (the target colour is (1, 0, 0); a red cushion is ~(0.6, 0.12, 0.1), far less saturated)."""
    rgb = np.asarray(rgb, dtype=np.float32)
    r, g, b = rgb[:, 0], rgb[:, 1], rgb[:, 2]
    t = PERCEPTION
    m = (r > t.target_red_min) & (g < t.target_gb_max) & (b < t.target_gb_max) & (r > t.target_red_ratio * np.maximum(g, b))
    if xyz is not None:
        m &= np.asarray(xyz)[:, 2] < max_z
    return m


def fit_target(points: np.ndarray, radius: float = TARGET_RADIUS) -> Optional[np.ndarray]:
    """xy centre of a floor-centred sphere of known radius from points on its visible surface.

    Solves x^2 + y^2 + z^2 - r^2 = 2 cx x + 2 cy y - (cx^2 + cy^2) as a linear least-squares problem in
    (cx, cy, k) and checks it against the constraint k = cx^2 + cy^2; falls back to a fixed-radius fit of the
    horizontal circle at each point's height (robust when the visible cap is small).
    """
    p = np.asarray(points, dtype=np.float64)
    if len(p) < PERCEPTION.target_min_points:
        return None
    # Each point's horizontal circle radius is sqrt(r^2 - z^2); its centre lies at that distance from the point.
    # Gauss-Newton on sum (|p_xy - c| - rho)^2 from the mean shifted away from the viewer-facing side.
    rho = np.sqrt(np.clip(radius ** 2 - np.clip(p[:, 2], 0, radius) ** 2, 0.0, None))
    a = np.column_stack([2 * p[:, 0], 2 * p[:, 1], -np.ones(len(p))])
    rhs = p[:, 0] ** 2 + p[:, 1] ** 2 - rho ** 2
    try:
        sol, *_ = np.linalg.lstsq(a, rhs, rcond=None)
        c = sol[:2]
    except np.linalg.LinAlgError:
        c = p[:, :2].mean(axis=0)
    for _ in range(PERCEPTION.target_fit_iterations):
        d = p[:, :2] - c
        n = np.linalg.norm(d, axis=1)
        n = np.where(n < 1e-6, 1e-6, n)
        res = n - rho
        jac = -d / n[:, None]
        step, *_ = np.linalg.lstsq(jac, -res, rcond=None)
        c = c + step
        if np.linalg.norm(step) < PERCEPTION.target_fit_tolerance_m:
            break
    mean = p[:, :2].mean(axis=0)
    if not np.all(np.isfinite(c)) or np.linalg.norm(c - mean) > radius + PERCEPTION.target_fit_max_offset_m:
        return mean
    return c


def scene_subset(xyz: np.ndarray, robot: np.ndarray, rgb: np.ndarray, min_z: float = PERCEPTION.scene_min_z_m,
                 max_z: float = PERCEPTION.scene_max_z_m):
    """Non-robot points above the floor (one pass over the full cloud): (xyz float64, rgb)."""
    z = xyz[:, 2]
    idx = np.flatnonzero((z > min_z) & (z < max_z) & ~robot)
    return xyz[idx].astype(np.float64), rgb[idx]


def chair_points(xyz: np.ndarray, rgb: np.ndarray, target_xy: Optional[np.ndarray] = None,
                 max_points: int = PERCEPTION.max_chair_points) -> np.ndarray:
    """Chair points from the non-robot subset: above the floor, not red target points (deterministic subsample)."""
    t = PERCEPTION
    keep = xyz[:, 2] > t.floor_z_m
    low = xyz[:, 2] < TARGET_RADIUS + t.target_band_m
    if np.any(low):
        red = np.zeros(len(xyz), dtype=bool)
        red[low] = red_mask(rgb[low])
        if target_xy is not None:
            near = low & (np.linalg.norm(xyz[:, :2] - target_xy, axis=1) < TARGET_RADIUS + t.target_near_m)
            red |= near & (rgb[:, 0] > t.reddish_ratio * rgb[:, 1] + t.reddish_offset)
        keep &= ~red
    pts = xyz[keep]
    if len(pts) > max_points:
        pts = pts[:: int(np.ceil(len(pts) / max_points))]
    return pts


def seat_height(pts: np.ndarray, z_range=PERCEPTION.seat_z_range_m, bin_size: float = PERCEPTION.seat_bin_m) -> Optional[float]:
    """Height of the densest horizontal layer in z_range (the cushion top)."""
    z = pts[:, 2]
    z = z[(z > z_range[0]) & (z < z_range[1])]
    if len(z) < PERCEPTION.seat_min_points:
        return None
    edges = np.arange(z_range[0], z_range[1] + bin_size, bin_size)
    counts, _ = np.histogram(z, bins=edges)
    smooth = counts + 0.5 * (np.roll(counts, 1) + np.roll(counts, -1))
    k = int(np.argmax(smooth))
    lo, hi = edges[max(k - 1, 0)], edges[min(k + 2, len(edges) - 1)]
    layer = z[(z >= lo) & (z <= hi)]
    return float(np.median(layer))


@dataclass
class ChairEstimate:
    center: np.ndarray  # world xy of the column axis (the root)
    seat_z: float  # cushion top height
    seat_points: np.ndarray  # (n, 2) world xy of the seat layer
    points: np.ndarray  # (m, 3) all chair points
    source: str = "seat"  # which feature gave the centre: the cushion top or the star base's hub


def seat_center(layer_xy: np.ndarray, view_dir: np.ndarray, near_limit: Optional[float] = None) -> np.ndarray:
    """Centre of the cushion top from its layer points.

    In the frame of the viewing direction (x along view_dir), the lateral extent is fully visible; along the view
    the far edge is reliable, while the near edge may be hidden by the backrest (start) or the arms (pushing).
    If the visible depth is shorter than the size prior, the centre is placed half a prior from the far edge.
    `near_limit` (a coordinate along view_dir, e.g. where the hands are) bounds the near edge.
    """
    f = np.asarray(view_dir, dtype=np.float64)
    f = f / max(np.linalg.norm(f), 1e-9)
    l = np.array([-f[1], f[0]])
    along = layer_xy @ f
    across = layer_xy @ l
    a_lo, a_hi = np.percentile(along, PERCEPTION.seat_extent_percentiles)
    c_lo, c_hi = np.percentile(across, PERCEPTION.seat_extent_percentiles)
    if near_limit is not None:
        a_lo = min(a_lo, near_limit)
    depth = a_hi - a_lo
    # Cushions are 0.40-0.52 m deep: a shorter visible depth means the near part is hidden; then the centre is
    # half a typical depth from the (always visible) far edge.
    if depth < PERCEPTION.min_seat_depth_m:
        a_mid = a_hi - PERCEPTION.seat_size_prior_m / 2
    else:
        a_mid = 0.5 * (a_lo + a_hi)
    c_mid = 0.5 * (c_lo + c_hi)
    return a_mid * f + c_mid * l


def star_hub(pts: np.ndarray, z_range=PERCEPTION.hub_z_range_m, grid: float = PERCEPTION.hub_grid_m,
             reach: float = PERCEPTION.hub_reach_m, max_points: int = PERCEPTION.hub_max_points) -> Optional[np.ndarray]:
    """Hub of the star base: the point from which the low points (spokes) are most concentrated in angle.

    A fallback when the cushion is hidden (e.g. behind a tall backrest seen from behind): each spoke is a
    ray from the hub, so seen from the hub the spoke points fall into a few narrow angular bins.
    """
    low = pts[(pts[:, 2] > z_range[0]) & (pts[:, 2] < z_range[1])][:, :2]
    t = PERCEPTION
    if len(low) < t.hub_min_points:
        return None
    if len(low) > max_points:
        low = low[:: int(np.ceil(len(low) / max_points))]
    med = np.median(low, axis=0)

    def best(center, half, step):
        g = np.arange(-half, half + 1e-9, step)
        cand = (center + np.stack(np.meshgrid(g, g), axis=-1).reshape(-1, 2))
        d = low[None, :, :] - cand[:, None, :]
        r = np.hypot(d[..., 0], d[..., 1])
        ang = np.arctan2(d[..., 1], d[..., 0])
        n_bins = t.hub_angle_bins
        bins = ((ang + np.pi) / (2 * np.pi) * n_bins).astype(int) % n_bins
        valid = (r > t.hub_spoke_range_m[0]) & (r < t.hub_spoke_range_m[1])
        flat = bins + n_bins * np.arange(len(cand))[:, None]
        counts = np.bincount(flat[valid], minlength=n_bins * len(cand)).reshape(len(cand), n_bins)
        # concentration: points in the fullest bins, relative to the points in range
        top = np.sort(counts, axis=1)[:, -t.hub_top_bins:].sum(axis=1)
        score = top / np.maximum(valid.sum(axis=1), 1) * np.minimum(valid.sum(axis=1) / len(low), 1.0)
        k = int(np.argmax(score))
        return cand[k], float(score[k])

    c, _ = best(med, reach, grid)
    c, score = best(c, grid, grid / 3)
    return c if score > t.hub_min_score else None


def _seat_layer_ok(layer_xy: np.ndarray, view: np.ndarray) -> bool:
    """A cushion top is an area; a horizontal slice of the inclined backrest (or posts) is a thin strip.

    Across the view, in 5 cm bins, the cushion's extent along the view is large in most bins.
    """
    f = view / max(np.linalg.norm(view), 1e-9)
    l = np.array([-f[1], f[0]])
    along, across = layer_xy @ f, layer_xy @ l
    t = PERCEPTION
    w = np.percentile(across, t.layer_width_percentiles[1]) - np.percentile(across, t.layer_width_percentiles[0])
    if w < t.layer_min_width_m:
        return False
    bins = np.floor((across - across.min()) / t.layer_bin_m).astype(int)
    order = np.argsort(bins, kind="stable")
    b, a = bins[order], along[order]
    starts = np.flatnonzero(np.r_[True, b[1:] != b[:-1]])
    ext = np.maximum.reduceat(a, starts) - np.minimum.reduceat(a, starts)
    return float(np.median(ext)) > t.layer_min_depth_m


def estimate_chair(pts: np.ndarray, viewer_xy: np.ndarray, near_limit_xy: Optional[np.ndarray] = None) -> Optional[ChairEstimate]:
    """Chair centre and seat height from chair points seen from viewer_xy.

    The cushion top (densest horizontal layer) gives the centre; if it is hidden, the star base's hub does.
    """
    t = PERCEPTION
    if len(pts) < t.chair_min_points:
        return None
    sz = seat_height(pts)
    layer = np.zeros((0, 2))
    if sz is not None:
        layer = pts[np.abs(pts[:, 2] - sz) < t.seat_layer_half_m][:, :2]
    if len(layer) >= t.layer_min_points:
        # Keep the main blob of the layer (drop armrest pads or other parts at the same height).
        med = np.median(layer, axis=0)
        layer = layer[np.linalg.norm(layer - med, axis=1) < t.layer_blob_radius_m]
        view = med - np.asarray(viewer_xy, dtype=np.float64)
        if len(layer) >= t.layer_min_points and _seat_layer_ok(layer, view):
            near = None
            if near_limit_xy is not None:
                f = view / max(np.linalg.norm(view), 1e-9)
                near = float(np.asarray(near_limit_xy) @ f)
            c = seat_center(layer, view, near)
            return ChairEstimate(center=c, seat_z=sz, seat_points=layer, points=pts, source="seat")
    hub = star_hub(pts)
    if hub is None:
        return None
    return ChairEstimate(center=hub, seat_z=sz if sz is not None else t.default_seat_z_m, seat_points=layer, points=pts,
                         source="hub")


def top_height(pts: np.ndarray) -> float:
    """The chair's top (backrest) height; a chair lying on the floor reaches far lower."""
    return float(np.percentile(pts[:, 2], PERCEPTION.top_percentile)) if len(pts) else 0.0


def extent_along(pts_xy: np.ndarray, center: np.ndarray, direction: np.ndarray, q: float = 99.0) -> float:
    """How far the points reach from center along direction (percentile q of the projections)."""
    d = np.asarray(direction, dtype=np.float64)
    d = d / max(np.linalg.norm(d), 1e-9)
    proj = (pts_xy - center) @ d
    return float(np.percentile(proj, q)) if len(proj) else 0.0
