"""What PushChair and MoveBucket share: a free (unfixed) articulated object to bring to the origin with two arms."""
from __future__ import annotations

import math

import numpy as np
from mani_skill.utils import sapien_utils

from ..objects import ObjectModel
from . import geometry as geo
from .base import BaseEnv2021, StaticTracker, load_articulation

STATIC_MAX_V, STATIC_MAX_ANG_V = 0.1, 0.2
OBJECT_SAMPLE_POINTS = 512


class FreeObjectEnv(BaseEnv2021):
    MAX_DOF = 0

    def _third_person_pose(self):
        return sapien_utils.look_at([-2.2, -2.2, 2.7], [0.0, 0.0, 0.3])

    def _load_free_articulation(self, model: ObjectModel, name: str, density: float, friction: float,
                                multiple_collisions: bool = False):
        loader = self.scene.create_urdf_loader()
        loader.fix_root_link = False
        loader.scale = model.scale
        loader.set_density(density)
        loader.set_material(friction, friction, 0.0)
        loader.load_multiple_collisions_from_file = multiple_collisions
        loader.name = name
        art = load_articulation(loader, model.urdf_path, name)
        self._art = art._objs[0]
        return art

    def _after_task_reconfigure(self):
        self._root = self._art.links[0]
        rng = np.random.RandomState(0)  # fixed: the reward's point set must not depend on the level
        per_link = OBJECT_SAMPLE_POINTS // len(self._art.links) + 1
        self._link_points = [(l, geo.sample_render_surface(l.entity, per_link, rng)) for l in self._art.links]
        self._after_object_reconfigure()

    def _after_object_reconfigure(self) -> None:
        pass

    def _stop_object(self) -> None:
        self._art.set_qvel(np.zeros(self._art.dof, dtype=np.float32))
        self._art.set_root_linear_velocity(np.zeros(3))
        self._art.set_root_angular_velocity(np.zeros(3))
        self._static = StaticTracker(STATIC_MAX_V, STATIC_MAX_ANG_V)

    def _static_trackers(self):
        return [(self._static, self._root.entity_pose)] if hasattr(self, "_static") else []

    def root_static(self) -> bool:
        return self._static.is_static(self._root.entity_pose, self._root.linear_velocity, self._root.angular_velocity,
                                      int(self.elapsed_steps[0]))

    def root_xy_distance(self) -> float:
        return float(np.linalg.norm(self._root.entity_pose.p[:2]))

    def object_points(self) -> np.ndarray:
        return np.concatenate([geo.transform_points(l.entity_pose, p) for l, p in self._link_points])

    def mean_tip_distance(self) -> float:
        """Mean over the four fingertips of the distance to the nearest object point (the reward's reach term)."""
        pts = self.object_points()
        return float(np.mean([np.min(np.linalg.norm(pts - t, axis=1)) for t in self.agent.finger_tips().reshape(-1, 3)]))

    def toward_target_term(self) -> float:
        """2021's reward for moving toward the origin: 2 * clip(1 - exp(-cos * speed), -1, inf)."""
        v = np.asarray(self._root.linear_velocity)[:2]
        speed = float(np.linalg.norm(v))
        to_target = -np.asarray(self._root.entity_pose.p[:2]) / max(self.root_xy_distance(), 1e-6)
        cos_to = float(np.dot(v, to_target) / max(speed, 1e-6))
        return 2.0 * max(1.0 - math.exp(-cos_to * speed), -1.0)

    def _point_masks(self, xyz, seg_ids):
        return self.robot_mask(seg_ids)[:, None]

    def _object_state(self) -> np.ndarray:
        return np.concatenate([geo.rigid_state(self._root), geo.pad(self._art.get_qpos(), self.MAX_DOF),
                               geo.pad(self._art.get_qvel(), self.MAX_DOF)])
