"""The 2021 (ManiSkill 1) controller, re-created on ManiSkill3: one normalized action drives every joint.

2021 semantics (docs/spec_2021.md §2.2-2.3): base xy velocity is ego-centric and re-rotated by the current yaw at every
100 Hz control tick; every velocity command passes a 40 Hz first-order low-pass filter; fingers take a
"position" target of 100*a metres through a PID, so in effect +1 opens and -1 squeezes with ~100 N.
Physics runs at 500 Hz, so one env step (0.05 s) = 25 physics steps = 5 control ticks.

CPU-sim only: it talks to the single PhysX articulation directly, which keeps the per-tick cost in
microseconds (this project runs physics on the CPU by design; cameras may use a GPU).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import torch
from gymnasium import spaces
from mani_skill.agents.controllers.base_controller import BaseController, ControllerConfig

from spec2021 import ARM_SIDES, ActionLayout

CONTROL_FREQ_HZ = 100
LPF_CUTOFF_HZ = 40.0
FINGER_PID_KP, FINGER_PID_KD = 1.0, 0.01
FINGER_PID_OUT_LIMIT = 100.0
BASE_DAMPING, ARM_DAMPING, FINGER_DAMPING = 1000.0, 100.0, 1.0
JOINT_FRICTION = 0.1
UNLIMITED_FORCE = 3.4e38


def lpf_alpha(cutoff_hz: float = LPF_CUTOFF_HZ, sample_hz: float = CONTROL_FREQ_HZ) -> float:
    """Coefficient of the 2021 first-order low-pass filter (alpha ~= 0.816 at 40 Hz / 100 Hz)."""
    y = 1.0 - math.cos(2.0 * math.pi * cutoff_hz / sample_hz)
    return -y + math.sqrt(y * y + 2.0 * y)


def base_joint_names() -> list[str]:
    return ["root_x_axis_joint", "root_y_axis_joint", "root_z_rotation_joint", "linear_actuator_height"]


def arm_joint_names(side: str) -> list[str]:
    return [f"{side}_panda_joint{i}" for i in range(1, 8)] + [f"{side}_panda_finger_joint{i}" for i in (1, 2)]


def controlled_joint_names(n_arms: int) -> list[str]:
    """Joint names in 2021 action order: base (4), then per arm 7 joints + 2 fingers."""
    names = base_joint_names()
    for side in ARM_SIDES[:n_arms]:
        names += arm_joint_names(side)
    return names


def ego_to_world(vx: float, vy: float, yaw: float) -> tuple[float, float]:
    c, s = math.cos(yaw), math.sin(yaw)
    return c * vx - s * vy, s * vx + c * vy


@dataclass
class Controller2021Config(ControllerConfig):
    n_arms: int = 1
    joint_names: list[str] = field(default_factory=list)

    def __post_init__(self):
        if not self.joint_names:
            self.joint_names = controlled_joint_names(self.n_arms)

    @property
    def controller_cls(self):
        return Controller2021


class Controller2021(BaseController):
    config: Controller2021Config

    def __init__(self, config, articulation, control_freq, sim_freq=None, scene=None):
        super().__init__(config, articulation, control_freq, sim_freq, scene)
        self.layout = ActionLayout(config.n_arms)
        self._high = self.layout.high
        self._finger = np.zeros(self.layout.dim, dtype=bool)
        self._finger[self.layout.finger_dims] = True
        self._px_joints = [j._objs[0] for j in self.joints]
        self._px_art = articulation._objs[0]
        self._qidx = self.active_joint_indices.cpu().numpy().reshape(-1)
        self._ticks_every = max(round(self._sim_steps * control_freq / CONTROL_FREQ_HZ), 1)
        self._alpha = lpf_alpha()
        self.reset()

    def _initialize_action_space(self):
        dim = len(self.config.joint_names)
        self.single_action_space = spaces.Box(-1.0, 1.0, shape=(dim,), dtype=np.float32)

    def set_drive_property(self):
        n_base = len(base_joint_names())
        for i, joint in enumerate(self.joints):
            if i < n_base:
                damping = BASE_DAMPING
            elif self._is_finger(i):
                damping = FINGER_DAMPING
            else:
                damping = ARM_DAMPING
            joint.set_drive_properties(0.0, damping, UNLIMITED_FORCE)
            joint.set_friction(JOINT_FRICTION)

    def _is_finger(self, i: int) -> bool:
        return "finger" in self.config.joint_names[i]

    def reset(self):
        dim = len(self.config.joint_names)
        self._command = np.zeros(dim)
        self._lpf = np.zeros(dim)
        self._prev_err = np.zeros(dim)
        self._has_prev_err = False
        self._substep = 0

    def set_action(self, action):
        a = action.detach().cpu().numpy() if isinstance(action, torch.Tensor) else np.asarray(action)
        a = np.clip(a.reshape(-1).astype(np.float64), -1.0, 1.0)
        self._command = a * self._high
        self._substep = 0

    def before_simulation_step(self):
        if self._substep % self._ticks_every == 0:
            self._tick()
        self._substep += 1

    def _tick(self):
        qpos = self._px_art.get_qpos()[self._qidx]
        target = self._command.copy()
        target[0], target[1] = ego_to_world(target[0], target[1], qpos[2])
        err = target - qpos
        if not self._has_prev_err:
            self._prev_err = err
            self._has_prev_err = True
        pid = FINGER_PID_KP * err + FINGER_PID_KD * (err - self._prev_err) * CONTROL_FREQ_HZ
        self._prev_err = err
        target[self._finger] = np.clip(pid[self._finger], -FINGER_PID_OUT_LIMIT, FINGER_PID_OUT_LIMIT)
        self._lpf += self._alpha * (target - self._lpf)
        for joint, v in zip(self._px_joints, self._lpf):
            joint.set_drive_velocity_target(float(v))

    # Controller state is part of the env state so that replaying recorded states reproduces trajectories.
    def get_state(self) -> dict:
        return {
            "lpf": torch.tensor(self._lpf[None], dtype=torch.float64),
            "prev_err": torch.tensor(self._prev_err[None], dtype=torch.float64),
            "has_prev_err": torch.tensor([[float(self._has_prev_err)]], dtype=torch.float64),
        }

    def set_state(self, state: dict):
        self._lpf = np.asarray(state["lpf"], dtype=np.float64).reshape(-1).copy()
        self._prev_err = np.asarray(state["prev_err"], dtype=np.float64).reshape(-1).copy()
        self._has_prev_err = bool(np.asarray(state["has_prev_err"]).reshape(-1)[0])
