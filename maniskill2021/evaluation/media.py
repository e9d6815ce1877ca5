"""An episode's pictures in the run folder: its MP4 (--video) and, for a failed episode, its last frame as a small PNG.

The score report links both by these names. A thumbnail is made from pictures the episode already has (the robot
cameras' last observation, or the last video frame with --video), so it costs no render.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

THUMBNAIL_MAX_WIDTH_PX = 1200  # three 400-pixel robot cameras side by side, unshrunk: a bucket is 20 pixels wide in them
THUMBNAIL_DIR = "thumbnails"
VIDEO_DIR = "videos"


def camera_strip(images: list[np.ndarray]) -> np.ndarray:
    """The cameras' (H, W, 3) uint8 pictures side by side (a picture of another height is cropped or padded at
    the bottom to the first one's)."""
    if not images:
        raise ValueError("no camera pictures to make a thumbnail from")
    height = images[0].shape[0]
    rows = []
    for img in images:
        img = img[:height]
        if img.shape[0] < height:
            img = np.concatenate([img, np.zeros((height - img.shape[0],) + img.shape[1:], img.dtype)])
        rows.append(img)
    return np.concatenate(rows, axis=1)


def shrink(image: np.ndarray, max_width_px: int = THUMBNAIL_MAX_WIDTH_PX) -> np.ndarray:
    """Every k-th pixel, k the smallest integer that brings the width to max_width_px or less."""
    step = -(-image.shape[1] // max_width_px)
    return np.ascontiguousarray(image[::step, ::step])


def video_name(env_id: str, split: str, level: int) -> str:
    """The episode's MP4 path relative to the run folder."""
    return f"{VIDEO_DIR}/{env_id}_{split}_{level}.mp4"


def thumbnail_name(env_id: str, split: str, level: int) -> str:
    """The thumbnail's path relative to the run folder (the episode record keeps it)."""
    return f"{THUMBNAIL_DIR}/{env_id}_{split}_{level}.png"


def write_thumbnail(run_dir: Path, env_id: str, split: str, level: int, pictures: list[np.ndarray]) -> str | None:
    """Write the thumbnail of one episode from its last pictures (one video frame, or the robot cameras' pictures);
    returns its name in the run folder, None when there is no picture (e.g. a state-mode entry without --video)."""
    from PIL import Image

    if not pictures:
        return None
    name = thumbnail_name(env_id, split, level)
    path = Path(run_dir) / name
    path.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(shrink(camera_strip(pictures))).save(path, optimize=False)
    return name
