"""The one point sampler, shared by training and inference: 1200 points with per-mask quotas (ManiSkill-Learn).

Floor points (z <= 1e-3) are dropped; every mask gets min(n, 50) points, the rest of an 800-point mask budget is
shared in proportion to each mask's surplus, and points in no mask fill up to 1200; the result is zero-padded
with `valid` False. Task-specific colour masks (the red PushChair target, the cyan MoveBucket ball) are added
as extra mask channels because the 2021 observation gives them no mask.
"""
from __future__ import annotations

import numpy as np

from spec2021 import task_name, task_spec

N_POINTS = 1200
MASK_POINTS = 800
MIN_PER_MASK = 50
GROUND_Z = 1e-3


def mask_names(env_name: str) -> tuple[str, ...]:
    """The 2021 masks, then the task's colour markers (spec2021 TaskSpec.colour_markers) as extra channels."""
    spec = task_spec(env_name)
    return spec.masks + tuple(marker.name for marker in spec.colour_markers)


def with_color_masks(task: str, rgb: np.ndarray | None, seg: np.ndarray) -> np.ndarray:
    """seg with the task's colour markers (outside every 2021 mask) as extra channels; rgb may be None for a task
    without markers."""
    markers = task_spec(task).colour_markers
    if not markers:
        return seg
    outside = ~in_any_mask(seg)
    return np.concatenate([seg] + [(marker.mask(rgb) & outside)[:, None] for marker in markers], axis=1)


def in_any_mask(seg: np.ndarray) -> np.ndarray:
    """(N,) bool of an (N, k) mask array: a column at a time, several times faster than a reduce over its short axis."""
    inside = np.zeros(len(seg), bool)
    for column in seg.T:
        inside |= column
    return inside


def mask_quotas(counts: np.ndarray, budget: int = MASK_POINTS, minimum: int = MIN_PER_MASK) -> np.ndarray:
    """Points to draw from each mask: min(n, minimum), then the budget left shared by surplus."""
    counts = np.asarray(counts, dtype=np.int64)
    base = np.minimum(counts, minimum)
    surplus = counts - base
    left = max(budget - int(base.sum()), 0)
    if surplus.sum() == 0 or left == 0:
        return base
    extra = np.floor(surplus / surplus.sum() * left).astype(np.int64)
    return base + np.minimum(extra, surplus)


def sample_points(xyz: np.ndarray, rgb: np.ndarray, seg: np.ndarray, task: str, rng: np.random.RandomState,
                  n_points: int = N_POINTS) -> dict[str, np.ndarray]:
    """Fixed-size sample of one observation's cloud. `seg` are the task's 2021 masks (N, k)."""
    task = task_name(task)
    # Points are chosen by index into the cloud above the floor and copied once, at the end: a demo step's cloud
    # holds up to 192k points, and copying all of them above the floor cost a chair step ~10 ms.
    kept = np.flatnonzero(xyz[:, 2] > GROUND_Z)
    markers_rgb = np.take(rgb, kept, axis=0) if task_spec(task).colour_markers else None
    seg = with_color_masks(task, markers_rgb, np.take(np.asarray(seg, bool), kept, axis=0))
    quotas = mask_quotas([np.count_nonzero(column) for column in seg.T])  # per column: a reduce over axis 0 is slower
    chosen = [rng.permutation(np.flatnonzero(seg[:, i]))[:q] for i, q in enumerate(quotas)]
    background = np.flatnonzero(~in_any_mask(seg))
    n_bg = max(n_points - sum(len(c) for c in chosen), 0)
    chosen.append(rng.permutation(background)[:n_bg])
    idx = np.concatenate(chosen)[:n_points].astype(np.int64)
    out_xyz = np.zeros((n_points, 3), np.float32)
    out_rgb = np.zeros((n_points, 3), np.float32)
    out_seg = np.zeros((n_points, seg.shape[1]), bool)
    valid = np.zeros(n_points, bool)
    n = len(idx)
    out_xyz[:n], out_rgb[:n], out_seg[:n], valid[:n] = xyz[kept[idx]], rgb[kept[idx]], seg[idx], True
    return {"xyz": out_xyz, "rgb": out_rgb, "seg": out_seg, "valid": valid}


def sample_observation(obs: dict, env_name: str, rng: np.random.RandomState) -> dict[str, np.ndarray]:
    pc = obs["pointcloud"]
    out = sample_points(np.asarray(pc["xyz"]), np.asarray(pc["rgb"]), np.asarray(pc["seg"]), env_name, rng)
    out["agent"] = np.asarray(obs["agent"], np.float32)
    return out
