"""Named views over a 2021 observation: agent-vector fields, masks by name, points, hand poses."""
from __future__ import annotations

import numpy as np

from spec2021 import AgentLayout, agent_layout, task_masks, task_name

from . import kinematics as kin


class ObservationError(ValueError):
    """The observation does not have the 2021 shape for this task."""


def check_observation(obs, env_name: str) -> None:
    """Raise ObservationError naming the first problem with a 2021 pointcloud observation."""
    task = task_name(env_name)
    if not isinstance(obs, dict) or "agent" not in obs or "pointcloud" not in obs:
        raise ObservationError(f"expected a dict with 'agent' and 'pointcloud', got {type(obs).__name__} "
                               f"with keys {sorted(obs) if isinstance(obs, dict) else None}")
    agent = np.asarray(obs["agent"])
    dim = agent_layout(task).dim
    if agent.shape != (dim,):
        raise ObservationError(f"obs['agent'] must have shape ({dim},) for {task}, got {agent.shape}")
    if not np.all(np.isfinite(agent)):
        raise ObservationError("obs['agent'] contains NaN or inf")
    pc = obs["pointcloud"]
    for key in ("xyz", "rgb", "seg"):
        if key not in pc:
            raise ObservationError(f"obs['pointcloud'] is missing {key!r}")
    n = len(pc["xyz"])
    k = len(task_masks(task))
    if np.shape(pc["xyz"]) != (n, 3) or np.shape(pc["rgb"]) != (n, 3) or np.shape(pc["seg"]) != (n, k):
        raise ObservationError(f"pointcloud shapes xyz {np.shape(pc['xyz'])}, rgb {np.shape(pc['rgb'])}, "
                               f"seg {np.shape(pc['seg'])} do not match (N,3), (N,3), (N,{k})")


class Observation:
    """One step's observation with names instead of indices. Invalid points (NaN) are dropped."""

    _cloud: tuple | None = None  # the filtered (xyz, rgb, seg), built on first use

    def __init__(self, obs: dict, env_name: str):
        check_observation(obs, env_name)
        self.task = task_name(env_name)
        self.layout: AgentLayout = agent_layout(self.task)
        self.agent = np.asarray(obs["agent"], dtype=np.float64)
        self._pc = obs["pointcloud"]
        self.mask_names = task_masks(self.task)
        self._hands: dict[str, np.ndarray] = {}
        self._cloud: tuple | None = None

    def _filtered_cloud(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        # Built on first use: most steps of a plan never read the 192k points, and filtering them costs ~10 ms.
        if self._cloud is None:
            xyz = np.asarray(self._pc["xyz"], dtype=np.float32)
            rgb = np.asarray(self._pc["rgb"], dtype=np.float32)
            seg = np.asarray(self._pc["seg"], dtype=bool)
            if not np.isfinite(xyz).all():  # the common all-finite case costs 0.1 ms; the per-row test 3 ms
                finite = np.isfinite(xyz).all(axis=1)
                xyz, rgb, seg = xyz[finite], rgb[finite], seg[finite]
            self._cloud = (xyz, rgb, seg)
        return self._cloud

    def _set_cloud_part(self, i: int, value: np.ndarray) -> None:
        """Replace one array of the cloud (synthetic observations in tests build them part by part)."""
        parts = list(self._cloud) if self._cloud is not None else [np.zeros((0, 3), np.float32), np.zeros((0, 3), np.float32),
                                                                   np.zeros((0, len(getattr(self, "mask_names", ()))), bool)]
        parts[i] = value
        self._cloud = tuple(parts)

    xyz = property(lambda self: self._filtered_cloud()[0], lambda self, v: self._set_cloud_part(0, v))
    rgb = property(lambda self: self._filtered_cloud()[1], lambda self, v: self._set_cloud_part(1, v))
    seg = property(lambda self: self._filtered_cloud()[2], lambda self, v: self._set_cloud_part(2, v))

    # ---- agent vector ----
    @property
    def base_xy(self) -> np.ndarray:
        return self.agent[self.layout.base_xy]

    @property
    def yaw(self) -> float:
        return float(self.agent[self.layout.base_yaw])

    @property
    def height(self) -> float:
        return float(self.agent[self.layout.height])

    def arm_qpos(self, side: str = "right") -> np.ndarray:
        return self.agent[self.layout.arm_qpos(side)]

    def finger_qpos(self, side: str = "right") -> np.ndarray:
        return self.agent[self.layout.finger_qpos(side)]

    def tips(self, side: str = "right") -> np.ndarray:
        """(2, 3): [rightfinger tip, leftfinger tip]."""
        return self.agent[self.layout.tips(side)].reshape(2, 3)

    def tip_center(self, side: str = "right") -> np.ndarray:
        return self.tips(side).mean(axis=0)

    def hand_pose(self, side: str = "right") -> np.ndarray:
        if side not in self._hands:
            self._hands[side] = kin.agent_hand_pose(self.agent, self.layout, side)
        return self._hands[side]

    def base_transform(self) -> np.ndarray:
        x, y = self.base_xy
        return kin.base_transform(x, y, self.yaw, self.height)

    def to_base_frame(self, pts: np.ndarray) -> np.ndarray:
        """World points -> the robot base frame (x forward, y left, z up; origin on the floor)."""
        c, s = np.cos(self.yaw), np.sin(self.yaw)
        d = np.asarray(pts, dtype=np.float64)[..., :2] - self.base_xy
        out = np.array(pts, dtype=np.float64, copy=True)
        out[..., 0] = c * d[..., 0] + s * d[..., 1]
        out[..., 1] = -s * d[..., 0] + c * d[..., 1]
        return out

    # ---- point cloud ----
    def mask(self, name: str) -> np.ndarray:
        if name not in self.mask_names:
            raise KeyError(f"{self.task} has masks {self.mask_names}, not {name!r}")
        return self.seg[:, self.mask_names.index(name)]

    def points(self, name: str) -> np.ndarray:
        return self.xyz[self.mask(name)]

    def scene_points(self, min_z: float = 1e-3) -> np.ndarray:
        """Points that are neither robot nor floor."""
        keep = ~self.mask("robot") & (self.xyz[:, 2] > min_z)
        return self.xyz[keep]

    def scene_colors(self, min_z: float = 1e-3) -> tuple[np.ndarray, np.ndarray]:
        keep = ~self.mask("robot") & (self.xyz[:, 2] > min_z)
        return self.xyz[keep], self.rgb[keep]
