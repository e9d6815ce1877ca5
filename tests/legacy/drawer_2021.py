"""A drawer opener written against the 2021 interface only (raw agent indices, mask order, action layout and
finger semantics as the 2021 kit documented them), in the style of 2021 entries. It must run unchanged on the
re-implemented env: no import from this project on purpose.
"""
import numpy as np


class UserPolicy:
    def __init__(self, env_name):
        assert env_name == "OpenCabinetDrawer-v0"
        self.obs_mode = "pointcloud"
        self.reset()

    def reset(self):
        self.stage = "yaw"
        self.t = 0
        self.handle = None

    def act(self, obs):
        agent = obs["agent"]
        a = np.zeros(13, dtype=np.float32)
        a[11:13] = 1.0  # fingers fully open (a >= 0.0004 opens in 2021)
        finger = (agent[0:3] + agent[3:6]) / 2
        handle_pts = obs["pointcloud"]["xyz"][obs["pointcloud"]["seg"][:, 0]]
        if len(handle_pts) > 0 and self.stage in ("yaw", "z", "y"):
            self.handle = (handle_pts.max(0) + handle_pts.min(0)) / 2
        yaw = agent[14]
        if self.stage == "yaw":
            if abs(yaw) < 0.01:
                self.stage = "z"
            else:
                a[2] = -np.clip(yaw * 10, -0.3, 0.3)
        if self.stage == "z":
            dz = self.handle[2] - finger[2]
            if abs(dz) < 0.01:
                self.stage = "y"
            else:
                a[3] = np.clip(dz * 10, -1, 1)
        if self.stage == "y":
            dy = self.handle[1] - finger[1]
            if abs(dy) < 0.01:
                self.stage = "x"
            else:
                a[1] = np.clip(dy * 10, -1, 1)
        if self.stage == "x":
            dx = self.handle[0] - finger[0]
            if abs(dx) < 0.01:
                self.stage = "grasp"
            else:
                a[0] = np.clip(dx * 10, -1, 1)
        if self.stage == "grasp":
            a[11:13] = -1.0
            self.t += 1
            if self.t > 5:
                self.stage = "pull"
        if self.stage == "pull":
            a[11:13] = -1.0
            self.t += 1
            a[0] = -0.5 if self.t < 60 else 0.0
        return a
