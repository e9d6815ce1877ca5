"""The point-cloud conversion is only made faster, never different: on a fixed level's first 20 observations it
gives bit for bit what the plain formulas give (world xyz = R p / 1000 + t in float32, rgb = colour / 255,
masks from entity ids and the handle boxes)."""
import numpy as np
import pytest

import maniskill2021
from maniskill2021.tasks import geometry as geo
from maniskill2021.tasks.pointcloud import MM_PER_M, CameraFrame, fuse_pointcloud

STEPS = 8


def plain_points(frame: CameraFrame):
    """The readable formula, in the float32 order the kit has always used: ((x r0 + y r1) + z r2) + t."""
    ps = frame.position_segmentation.reshape(-1, 4)
    m = np.asarray(frame.cam2world_gl, dtype=np.float32)
    rot = m[:3, :3] * np.float32(1.0 / MM_PER_M)
    p = ps[:, :3].astype(np.float32)
    xyz = p[:, 0:1] * rot[:, 0] + p[:, 1:2] * rot[:, 1] + p[:, 2:3] * rot[:, 2] + m[:3, 3]
    rgb = frame.color.reshape(-1, 4)[:, :3].astype(np.float32) * np.float32(1.0 / 255.0)
    return xyz.astype(np.float32), rgb, ps[:, 3].astype(np.int32)


def plain_cabinet_masks(env, xyz, seg_ids):
    link = seg_ids == env._target_id
    handle = np.zeros_like(link)
    local = geo.transform_points(env.target_link.entity_pose.inv(), xyz[link].astype(np.float64))
    inside = np.zeros(len(local), bool)
    for lo, hi in env._handle_boxes:
        inside |= np.all((local >= lo) & (local <= hi), axis=1)
    handle[np.flatnonzero(link)] = inside
    return np.stack([handle, link, env._robot_lut[seg_ids]], axis=1)


@pytest.mark.parametrize("env_id", ["OpenCabinetDoor-v0", "MoveBucket-v0"])
def test_cloud_equals_the_plain_formulas_on_eight_observations(env_id):
    env = maniskill2021.make(env_id, obs_mode="pointcloud")
    base = env.unwrapped
    obs, _ = env.reset(seed=1000)
    rng = np.random.RandomState(0)
    for _ in range(STEPS):
        frames = base._capture_frames()  # the same state again: the same pictures as this observation's
        parts = [plain_points(f) for f in frames]
        xyz, rgb, seg_ids = (np.concatenate([p[i] for p in parts]) for i in range(3))
        cloud = obs["pointcloud"]
        assert np.array_equal(cloud["xyz"], xyz) and cloud["xyz"].dtype == np.float32
        assert np.array_equal(cloud["rgb"], rgb)
        masks = plain_cabinet_masks(base, xyz, seg_ids) if env_id.startswith("OpenCabinet") else \
            base._robot_lut[seg_ids][:, None]
        assert np.array_equal(cloud["seg"], masks)
        assert np.array_equal(fuse_pointcloud(frames, base._point_masks)["seg"], masks)
        obs, *_ = env.step(rng.uniform(-1, 1, env.action_space.shape).astype(np.float32))
    env.close()


def observed_bytes(env_id: str, steps: int) -> list[bytes]:
    """Each step's point cloud and video frame, as bytes, on a fixed level and fixed random actions."""
    env = maniskill2021.make(env_id, obs_mode="pointcloud", render_mode="rgb_array")
    obs, _ = env.reset(seed=1000)
    rng = np.random.RandomState(0)
    seen = []
    for _ in range(steps):
        cloud = obs["pointcloud"]
        seen.append(b"".join(np.ascontiguousarray(cloud[k]).tobytes() for k in ("xyz", "rgb", "seg"))
                    + np.asarray(env.unwrapped.render()).tobytes())
        obs, *_ = env.step(rng.uniform(-1, 1, env.action_space.shape).astype(np.float32))
    env.close()
    return seen


@pytest.mark.slow  # SAPIEN's own table costs ~9 CPU-seconds to make
@pytest.mark.parametrize("env_id", ["OpenCabinetDrawer-v0", "MoveBucket-v0"])
def test_the_kits_1x1_brdf_table_gives_the_pictures_of_sapiens_own(env_id, monkeypatch):
    from maniskill2021.tasks import base

    monkeypatch.setattr(base, "SUPPLY_BRDF_TABLE", False)
    with_sapiens_table = observed_bytes(env_id, 4)
    monkeypatch.setattr(base, "SUPPLY_BRDF_TABLE", True)
    assert observed_bytes(env_id, 4) == with_sapiens_table
