"""A 2021 entry that registers the ManiSkill envs itself, as the 2021 documentation showed
(`import mani_skill.env`), before making one."""
import gym
import mani_skill.env  # noqa: F401  (2021: registers the ManiSkill envs with gym)
import numpy as np


class UserPolicy:
    def __init__(self, env_name):
        self.obs_mode = "pointcloud"
        env = gym.make(env_name)
        self.action = np.zeros(env.action_space.shape, dtype=env.action_space.dtype)
        env.close()

    def act(self, observation):
        return self.action

    def reset(self):
        pass
