"""Camera textures -> the 2021 fused point cloud and RGB-D observations (numpy, unbatched).

The minimal shader gives, per pixel, RGBA (uint8) and camera-space OpenGL position in millimetres plus the
entity segmentation id (int16). Every pixel becomes a point, as in 2021: no ground removal, no downsampling.
The conversion writes straight into preallocated output slices: with three 400x160 cameras it is on the
per-step critical path next to rendering.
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


class _Scratch:
    """Reused work buffers for one camera size: the position channels as float32 rows, and one output column."""

    def __init__(self):
        self.size = -1

    def get(self, n: int) -> tuple[np.ndarray, np.ndarray]:
        if n != self.size:
            self.rows, self.column, self.size = np.empty((4, n), np.float32), np.empty(n, np.float32), n
        return self.rows, self.column


_SCRATCH = _Scratch()


def camera_rgb(color: np.ndarray) -> np.ndarray:
    """(H, W, 3) uint8 from a camera's RGBA picture (uint8, or float in [0, 1])."""
    rgb = color[..., :3]
    if rgb.dtype == np.uint8:
        return np.ascontiguousarray(rgb)
    return (np.clip(rgb, 0.0, 1.0) * 255.0 + 0.5).astype(np.uint8)


def write_frame_points(frame: CameraFrame, xyz_out: np.ndarray, rgb_out: np.ndarray, seg_out: np.ndarray) -> None:
    """Fill world xyz (n, 3) float32, rgb (n, 3) in [0, 1] and entity ids (n,) for one camera's pixels."""
    ps = frame.position_segmentation.reshape(-1, 4)
    m = np.asarray(frame.cam2world_gl, dtype=np.float32)
    rot = m[:3, :3] * np.float32(1.0 / MM_PER_M)  # fold mm -> m into the rotation
    # One contiguous float32 row per channel, then each world coordinate as multiply-adds over whole rows: numpy's
    # (n, 1) * (3,) broadcasting loops over 3 elements at a time (3 ms for three cameras), and a BLAS matmul
    # spawns threads that fight lavapipe's render threads (15 ms against 2 ms when measured); rows take 0.6 ms.
    rows, column = _SCRATCH.get(len(ps))
    np.copyto(rows.T, ps, casting="unsafe")
    for i in range(3):
        np.multiply(rows[0], rot[i, 0], out=column)
        column += rows[1] * rot[i, 1]
        column += rows[2] * rot[i, 2]
        column += m[i, 3]
        xyz_out[:, i] = column
    color = frame.color.reshape(-1, frame.color.shape[-1])[:, :3]
    if color.dtype == np.uint8:
        np.multiply(color, np.float32(1.0 / 255.0), out=rgb_out, casting="unsafe")
    else:
        rgb_out[:] = color
    seg_out[:] = ps[:, 3]


def frame_points(frame: CameraFrame) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    n = frame.position_segmentation.shape[0] * frame.position_segmentation.shape[1]
    xyz, rgb, seg = np.empty((n, 3), np.float32), np.empty((n, 3), np.float32), np.empty(n, np.int32)
    write_frame_points(frame, xyz, rgb, seg)
    return xyz, rgb, seg


def fuse_pointcloud(frames: list[CameraFrame], mask_fn: MaskFn) -> dict[str, np.ndarray]:
    sizes = [f.position_segmentation.shape[0] * f.position_segmentation.shape[1] for f in frames]
    n = sum(sizes)
    xyz, rgb, seg_ids = np.empty((n, 3), np.float32), np.empty((n, 3), np.float32), np.empty(n, np.int32)
    start = 0
    for frame, size in zip(frames, sizes):
        write_frame_points(frame, xyz[start:start + size], rgb[start:start + size], seg_ids[start:start + size])
        start += size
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
