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


def with_color_masks(task: str, rgb: np.ndarray, seg: np.ndarray) -> np.ndarray:
    extra = [marker.mask(rgb) & ~seg.any(axis=1) for marker in task_spec(task).colour_markers]
    return np.concatenate([seg] + [e[:, None] for e in extra], axis=1) if extra else seg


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
    keep = xyz[:, 2] > GROUND_Z
    xyz, rgb, seg = xyz[keep], rgb[keep], with_color_masks(task, rgb[keep], np.asarray(seg, bool)[keep])
    quotas = mask_quotas(seg.sum(axis=0))
    chosen = [rng.permutation(np.flatnonzero(seg[:, i]))[:q] for i, q in enumerate(quotas)]
    background = np.flatnonzero(~seg.any(axis=1))
    n_bg = max(n_points - sum(len(c) for c in chosen), 0)
    chosen.append(rng.permutation(background)[:n_bg])
    idx = np.concatenate(chosen)[:n_points].astype(np.int64)
    out_xyz = np.zeros((n_points, 3), np.float32)
    out_rgb = np.zeros((n_points, 3), np.float32)
    out_seg = np.zeros((n_points, seg.shape[1]), bool)
    valid = np.zeros(n_points, bool)
    out_xyz[: len(idx)], out_rgb[: len(idx)], out_seg[: len(idx)], valid[: len(idx)] = xyz[idx], rgb[idx], seg[idx], True
    return {"xyz": out_xyz, "rgb": out_rgb, "seg": out_seg, "valid": valid}


def sample_observation(obs: dict, env_name: str, rng: np.random.RandomState) -> dict[str, np.ndarray]:
    pc = obs["pointcloud"]
    out = sample_points(np.asarray(pc["xyz"]), np.asarray(pc["rgb"]), np.asarray(pc["seg"]), env_name, rng)
    out["agent"] = np.asarray(obs["agent"], np.float32)
    return out
