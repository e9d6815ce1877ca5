"""OpenCabinetDoor-v0 and OpenCabinetDrawer-v0 (spec 5.2): open the target door/drawer to 90% of its range."""
from __future__ import annotations

import math

import numpy as np
import sapien
import torch
from mani_skill.utils import sapien_utils
from mani_skill.utils.registration import register_env

from ..objects import ObjectModel
from . import geometry as geo
from .base import MS1BaseEnv, StaticTracker, load_articulation

CABINET_FRICTION = 1.0
OPEN_EXTENT = 0.9
PLACEMENT_CENTER = np.array([0.0, 0.8])  # offset because the right arm sticks out to the robot's -y
ROBOT_DIST = (1.6, 1.8)
ROBOT_THETA = (0.9 * math.pi, 1.1 * math.pi)
ROBOT_YAW_PERTURB = (-0.05 * math.pi, 0.05 * math.pi)
JOINT_FRICTION = (0.05, 0.15)
JOINT_DAMPING = (5.0, 20.0)
MOVING_PARTS_IGNORE_BIT = 31  # doors/drawers of one cabinet never collide with each other
CABINET_GROUND_IGNORE_BIT = 29  # the fixed carcass resting on the floor makes no contacts
STATIC_MAX_V, STATIC_MAX_ANG_V = 0.1, 1.0
HANDLE_MASK_MARGIN = 0.003  # metres around each handle shape's box: covers render/point quantization (1 mm)
HANDLE_SAMPLE_POINTS = 100
MAX_DOF = 8


class OpenCabinetEnv(MS1BaseEnv):
    N_ARMS = 1
    JOINT_TYPE = "revolute"
    OBJECT_FRICTION = CABINET_FRICTION
    DENSE_REWARD_SCALE = 10.0

    def _third_person_pose(self):
        return sapien_utils.look_at([-2.5, -0.9, 1.6], [-0.7, 0.35, 0.45])

    def _load_task_objects(self, model: ObjectModel) -> None:
        loader = self.scene.create_urdf_loader()
        loader.fix_root_link = True
        loader.scale = model.scale
        loader.set_material(CABINET_FRICTION, CABINET_FRICTION, 0.0)
        loader.name = "cabinet"
        self.cabinet = load_articulation(loader, model.urdf_path, "cabinet")
        self._cab = self.cabinet._objs[0]
        self._candidates = self._target_candidates()
        if not self._candidates:
            raise ValueError(f"model {model.model_id} has no {self.JOINT_TYPE} link with a 'handle' visual")
        for joint in self._cab.joints:
            moving = joint.type in ("revolute", "revolute_unwrapped", "prismatic")
            for shape in joint.child_link.collision_shapes:
                geo.set_group2_bit(shape, CABINET_GROUND_IGNORE_BIT)
                if moving:
                    geo.set_group2_bit(shape, MOVING_PARTS_IGNORE_BIT)
        for body in self.ground._bodies:
            for shape in body.collision_shapes:
                geo.set_group2_bit(shape, CABINET_GROUND_IGNORE_BIT)

    def _target_candidates(self) -> list:
        types = ("revolute", "revolute_unwrapped") if self.JOINT_TYPE == "revolute" else ("prismatic",)
        out = []
        for joint in self._cab.joints:
            if joint.type in types and geo.named_shape_boxes(joint.child_link.entity, "handle", 0.0).size:
                out.append(joint)
        return out

    def _after_task_reconfigure(self):
        self._active = list(self._cab.active_joints)
        self._lower = np.array([j.limit[0][0] for j in self._active])
        self._upper = np.array([j.limit[0][1] for j in self._active])
        if not np.all(np.isfinite(self._lower)) or not np.all(np.isfinite(self._upper)):
            raise ValueError(f"model {self._model.model_id} has an active joint with an infinite limit")
        self._cab.set_root_pose(sapien.Pose())
        self._cab.set_qpos(self._lower.astype(np.float32))
        lo, _ = geo.articulation_aabb(self._cab)
        self._cabinet_pose = sapien.Pose([0.0, 0.0, -lo[2]])

    def _initialize_task(self, rng):
        dist = rng.uniform(*ROBOT_DIST)
        theta = rng.uniform(*ROBOT_THETA)
        perturb = rng.uniform(*ROBOT_YAW_PERTURB)
        self.target_joint = self._candidates[rng.randint(len(self._candidates))]
        self.target_link = self.target_joint.child_link
        self.target_index = self._active.index(self.target_joint)
        for joint in self._cab.joints:  # every joint draws, fixed ones too, to keep the 2021 RNG stream
            friction, damping = rng.uniform(*JOINT_FRICTION), rng.uniform(*JOINT_DAMPING)
            if joint.dof > 0:
                joint.set_friction(friction)
                joint.set_drive_properties(0.0, damping, 3.4e38)
                joint.set_drive_velocity_target(0.0)
        self._cab.set_root_pose(self._cabinet_pose)
        self._cab.set_qpos(self._lower.astype(np.float32))
        self._cab.set_qvel(np.zeros(self._cab.dof, dtype=np.float32))
        self.target_qpos = self._lower[self.target_index] + OPEN_EXTENT * (self._upper[self.target_index] - self._lower[self.target_index])
        self._handle_boxes = geo.named_shape_boxes(self.target_link.entity, "handle", HANDLE_MASK_MARGIN)
        self._handle_points = geo.sample_render_surface(self.target_link.entity, HANDLE_SAMPLE_POINTS, np.random.RandomState(0), "handle")
        self._target_id = self.target_link.entity.per_scene_id
        self._static = StaticTracker(STATIC_MAX_V, STATIC_MAX_ANG_V)
        base_xy = PLACEMENT_CENTER + dist * np.array([math.cos(theta), math.sin(theta)])
        return base_xy, theta - math.pi + perturb

    def _static_trackers(self):
        return [(self._static, self.target_link.entity_pose)] if hasattr(self, "_static") else []

    # ---- evaluation ----------------------------------------------------------------------------
    def target_qpos_now(self) -> float:
        return float(self._cab.get_qpos()[self.target_index])

    def evaluate(self):
        link = self.target_link
        static = self._static.is_static(link.entity_pose, link.linear_velocity, link.angular_velocity, int(self.elapsed_steps[0]))
        open_enough = self.target_qpos_now() >= self.target_qpos
        return {
            "cabinet_static": torch.tensor([static]),
            "open_enough": torch.tensor([open_enough]),
            "success": torch.tensor([static and open_enough]),
        }

    # ---- observations --------------------------------------------------------------------------
    def _point_masks(self, xyz, seg_ids):
        link = seg_ids == self._target_id
        handle = np.zeros_like(link)
        if link.any():
            local = geo.transform_points(self.target_link.entity_pose.inv(), xyz[link].astype(np.float64))
            handle[np.flatnonzero(link)] = geo.points_in_boxes(local, self._handle_boxes)
        return np.stack([handle, link, self.robot_mask(seg_ids)], axis=1)

    def handle_world_points(self) -> np.ndarray:
        return geo.transform_points(self.target_link.entity_pose, self._handle_points)

    def _task_state(self):
        root = self._cab.links[0]
        cabinet = np.concatenate([geo.rigid_state(root), geo.pad(self._cab.get_qpos(), MAX_DOF), geo.pad(self._cab.get_qvel(), MAX_DOF)])
        indicator = np.zeros(MAX_DOF)
        indicator[self.target_index] = 1.0
        return np.concatenate([cabinet, indicator])

    # ---- reward (in the spirit of spec 6) ------------------------------------------------------
    def compute_dense_reward(self, obs, action, info):
        tips = self.agent.finger_tips()[0]
        handle = self.handle_world_points()
        d = np.array([np.min(np.linalg.norm(handle - t, axis=1)) for t in tips])
        span = self.target_qpos - self._lower[self.target_index]
        progress = np.clip((self.target_qpos_now() - self._lower[self.target_index]) / max(span, 1e-6), 0.0, 1.0)
        reward = -2.0 * d.mean() - 2.0
        stage = -7.0
        if d.max() <= 0.02:
            stage += 0.5
            reward += 0.5 * progress + 1.5 * np.clip(self._cab.get_qvel()[self.target_index], -0.1, 0.5)
        if bool(info["open_enough"]):
            stage += 3.5 + 1.0 * float(info["cabinet_static"])
            link = self.target_link
            reward -= np.linalg.norm(link.linear_velocity) + 0.5 * np.linalg.norm(link.angular_velocity)
        else:
            reward += 2.0 * progress
        return torch.tensor([reward + stage], dtype=torch.float32)


@register_env("MS1OpenCabinetDoor-v0", max_episode_steps=200)
class OpenCabinetDoorEnv(OpenCabinetEnv):
    TASK = "OpenCabinetDoor"
    JOINT_TYPE = "revolute"


@register_env("MS1OpenCabinetDrawer-v0", max_episode_steps=200)
class OpenCabinetDrawerEnv(OpenCabinetEnv):
    TASK = "OpenCabinetDrawer"
    JOINT_TYPE = "prismatic"
