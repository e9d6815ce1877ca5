"""Camera textures -> the 2021 fused point cloud and RGB-D observations (numpy, unbatched).

The minimal shader gives, per pixel, RGBA (uint8) and camera-space OpenGL position in millimetres plus the
entity segmentation id (int16). Every pixel becomes a point, as in 2021: no ground removal, no downsampling.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

MM_PER_M = 1000.0
MaskFn = Callable[[np.ndarray, np.ndarray], np.ndarray]


@dataclass
class CameraFrame:
    color: np.ndarray  # (H, W, 4) uint8 or float
    position_segmentation: np.ndarray  # (H, W, 4) int16: x, y, z in mm (camera GL frame), entity id
    cam2world_gl: np.ndarray  # (4, 4)


def frame_points(frame: CameraFrame) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """World xyz (N, 3) float32, rgb (N, 3) float32 in [0, 1], entity ids (N,) for one camera."""
    ps = frame.position_segmentation.reshape(-1, 4)
    local = ps[:, :3].astype(np.float32) * np.float32(1.0 / MM_PER_M)
    m = np.asarray(frame.cam2world_gl, dtype=np.float32)
    # explicit multiply-adds: a BLAS matmul here contends with lavapipe's render threads (measured 15 ms vs <1 ms)
    xyz = local[:, 0:1] * m[:3, 0] + local[:, 1:2] * m[:3, 1] + local[:, 2:3] * m[:3, 2] + m[:3, 3]
    color = frame.color.reshape(-1, frame.color.shape[-1])[:, :3]
    rgb = color.astype(np.float32) / 255.0 if color.dtype == np.uint8 else color.astype(np.float32)
    seg = ps[:, 3].astype(np.int32)
    return xyz, rgb, seg


def fuse_pointcloud(frames: list[CameraFrame], mask_fn: MaskFn) -> dict[str, np.ndarray]:
    parts = [frame_points(f) for f in frames]
    xyz = np.concatenate([p[0] for p in parts])
    rgb = np.concatenate([p[1] for p in parts])
    seg_ids = np.concatenate([p[2] for p in parts])
    return {"xyz": xyz, "rgb": rgb, "seg": mask_fn(xyz, seg_ids)}


def zbuffer_depth(camera_z_m: np.ndarray, near: float, far: float) -> np.ndarray:
    """Metric depth along the view axis -> the 2021 raw z-buffer value d in [0, 1] (1/z = (1-d)/near + d/far)."""
    z = np.maximum(camera_z_m, near)
    return ((1.0 / z - 1.0 / near) / (1.0 / far - 1.0 / near)).astype(np.float32)


def rgbd_from_frames(frames: list[CameraFrame], mask_fn: MaskFn, near: float, far: float) -> dict[str, np.ndarray]:
    """The 2021 rgbd layout: camera-major concatenation on the last axis."""
    rgbs, depths, segs = [], [], []
    for f in frames:
        h, w = f.position_segmentation.shape[:2]
        xyz, rgb, seg_ids = frame_points(f)
        cam_z = -f.position_segmentation[..., 2].astype(np.float32) / MM_PER_M
        rgbs.append(rgb.reshape(h, w, 3))
        depths.append(zbuffer_depth(cam_z, near, far)[..., None])
        masks = mask_fn(xyz, seg_ids)
        segs.append(masks.reshape(h, w, masks.shape[1]))
    return {"rgb": np.concatenate(rgbs, -1), "depth": np.concatenate(depths, -1), "seg": np.concatenate(segs, -1)}
