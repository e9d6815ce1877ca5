"""Mobile Panda single-arm (13-D action, 38-D agent vector) and dual-arm (22-D, 68-D) agents of 2021."""
from __future__ import annotations

from functools import lru_cache

import numpy as np
from mani_skill.agents.base_agent import BaseAgent
from mani_skill.agents.registration import register_agent

from spec2021 import ARM_SIDES, AgentLayout

from .assets import patched_urdf
from .controller import Controller2021Config, controlled_joint_names

CONTROL_MODE = "mobile_2021"
INITIAL_ARM_QPOS = (0.0, 0.0, 0.0, -1.5, 0.0, 3.0, 0.78)
INITIAL_FINGER_QPOS = 0.02
FINGER_TIP_OFFSET = 0.035  # along the finger link z (the hand's approach axis), docs/spec_2021.md §2.4
GRIPPER_FRICTION = 2.0
GRIPPER_PATCH_RADIUS = 0.1
# Collision group 2 bit shared with the ground so the 1.6 m body box hanging below the lift never touches it.
BODY_GROUND_IGNORE_BIT = 30
UID_PREFIX = {1: "mobile_panda_single_arm_2021", 2: "mobile_panda_dual_arm_2021"}
# How the arm is weighed and held up (docs/spec_2021.md §2.1, §2.3):
#   "2021": link masses derived from the collision meshes at density 1000, gravity on, and every joint's force set to
#           the passive force (gravity + Coriolis/centrifugal) before each physics step, as the 2021 env did;
#   "mani_skill3": mani-skill 3.0.1's datasheet inertials with gravity switched off on every robot link (its
#           stand-in for passive-force balancing), what the kit used before the 2021 arm.
ARM_DYNAMICS = ("2021", "mani_skill3")
DEFAULT_ARM_DYNAMICS = "2021"


class MobilePanda2021(BaseAgent):
    n_arms = 1
    simplified_visuals = True
    arm_dynamics = DEFAULT_ARM_DYNAMICS
    fix_root_link = True

    def __init__(self, *args, **kwargs):
        self.urdf_path = str(patched_urdf(self.n_arms, self.simplified_visuals, inertials=self.arm_dynamics))
        finger_links = [f"{s}_panda_{f}finger" for s in ARM_SIDES[: self.n_arms] for f in ("left", "right")]
        self.urdf_config = dict(
            _materials=dict(gripper=dict(static_friction=GRIPPER_FRICTION, dynamic_friction=GRIPPER_FRICTION, restitution=0.0)),
            link={name: dict(material="gripper", patch_radius=GRIPPER_PATCH_RADIUS, min_patch_radius=GRIPPER_PATCH_RADIUS) for name in finger_links},
        )
        super().__init__(*args, **kwargs)

    @property
    def _controller_configs(self):
        return {CONTROL_MODE: Controller2021Config(n_arms=self.n_arms)}

    def _after_init(self):
        self.layout = AgentLayout(self.n_arms)
        self.px = self.robot._objs[0]
        links = {name: link._objs[0] for name, link in self.robot.links_map.items()}
        active = [j.name for j in self.robot.active_joints]
        self._base_link = links["mobile_base"]
        self._qidx = np.array([active.index(n) for n in controlled_joint_names(self.n_arms)])
        # per arm: [rightfinger, leftfinger] links, the 2021 tip order
        self._finger_links = [[links[f"{s}_panda_rightfinger"], links[f"{s}_panda_leftfinger"]] for s in ARM_SIDES[: self.n_arms]]
        self.hand_links = [links[f"{s}_panda_hand"] for s in ARM_SIDES[: self.n_arms]]
        self.link_ids = sorted(l.entity.per_scene_id for l in self.px.links)
        for shape in links["adjustable_body"].collision_shapes:
            g = shape.get_collision_groups()
            g[2] |= 1 << BODY_GROUND_IGNORE_BIT
            shape.set_collision_groups(g)
        self.passive_force_compensation = self.arm_dynamics == "2021"
        if self.passive_force_compensation:  # ManiSkill switched gravity off when it set the control mode
            for link in self.px.links:
                link.disable_gravity = False

    def before_simulation_step(self):
        super().before_simulation_step()
        if self.passive_force_compensation:
            self.px.set_qf(self.px.compute_passive_force(gravity=True, coriolis_and_centrifugal=True))

    def initial_qpos(self, base_xy, base_yaw: float, height: float) -> np.ndarray:
        """Full qpos in SAPIEN active-joint order for a 2021 start pose."""
        q = np.zeros(self.px.dof)
        values = [base_xy[0], base_xy[1], base_yaw, height]
        for _ in range(self.n_arms):
            values += list(INITIAL_ARM_QPOS) + [INITIAL_FINGER_QPOS] * 2
        q[self._qidx] = values
        return q

    def set_start_pose(self, base_xy, base_yaw: float, height: float) -> None:
        self.px.set_qpos(self.initial_qpos(base_xy, base_yaw, height).astype(np.float32))
        self.px.set_qvel(np.zeros(self.px.dof, dtype=np.float32))
        self.px.set_qf(np.zeros(self.px.dof, dtype=np.float32))
        for joint in self.px.active_joints:  # drive targets outlive an episode otherwise
            joint.set_drive_velocity_target(0.0)

    # ---- the 2021 agent vector -----------------------------------------------------------------
    def finger_tips(self) -> np.ndarray:
        """(n_arms, 2, 3) world positions: finger link origin + 0.035 m along its z, [rightfinger, leftfinger]."""
        out = np.empty((self.n_arms, 2, 3))
        for a, pair in enumerate(self._finger_links):
            for f, link in enumerate(pair):
                pose = link.entity_pose
                out[a, f] = pose.p + _rotate(pose.q, np.array([0.0, 0.0, FINGER_TIP_OFFSET]))
        return out

    def agent_vector(self) -> np.ndarray:
        lay = self.layout
        v = np.empty(lay.dim, dtype=np.float32)
        v[lay.all_tips] = self.finger_tips().reshape(-1)
        for side, pair in zip(ARM_SIDES, self._finger_links):
            for finger, link in zip(("right", "left"), pair):
                v[lay.finger_velocity(side, finger)] = link.linear_velocity
        qpos = self.px.get_qpos()[self._qidx]
        qvel = self.px.get_qvel()[self._qidx]
        v[lay.base_xy] = qpos[0:2]
        v[lay.base_yaw] = qpos[2]
        v[lay.base_velocity] = qvel[0:2]
        v[lay.base_yaw_rate] = qvel[2]
        v[lay.qpos] = qpos[3:]
        v[lay.qvel] = qvel[3:]
        return v

    def controlled_qpos(self) -> np.ndarray:
        return self.px.get_qpos()[self._qidx]


def _rotate(q_wxyz: np.ndarray, v: np.ndarray) -> np.ndarray:
    w, x, y, z = q_wxyz
    u = np.array([x, y, z])
    return v + 2.0 * np.cross(u, np.cross(u, v) + w * v)


@lru_cache(maxsize=None)
def agent_class(n_arms: int, simplified_visuals: bool = True, arm_dynamics: str = DEFAULT_ARM_DYNAMICS) -> type[MobilePanda2021]:
    """The registered agent class for 1 or 2 arms, simplified (default) or full visual meshes, and an arm dynamics."""
    if n_arms not in UID_PREFIX:
        raise ValueError(f"n_arms must be 1 or 2, got {n_arms}")
    if arm_dynamics not in ARM_DYNAMICS:
        raise ValueError(f"arm_dynamics must be one of {ARM_DYNAMICS}, got {arm_dynamics!r}")
    suffix = ("" if simplified_visuals else "_full_visuals") + ("" if arm_dynamics == DEFAULT_ARM_DYNAMICS else f"_{arm_dynamics}_arm")
    cls = type(f"MobilePanda2021_{n_arms}arm{suffix}", (MobilePanda2021,),
               dict(uid=UID_PREFIX[n_arms] + suffix, n_arms=n_arms, simplified_visuals=simplified_visuals, arm_dynamics=arm_dynamics))
    return register_agent()(cls)
