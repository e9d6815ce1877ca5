"""A 2021 entry that switches its own env to the evaluation mode and sizes a (zero) linear policy from the
observation space, as entries that build their networks from the env's spaces did."""
import gym
import numpy as np


class UserPolicy:
    def __init__(self, env_name):
        self.obs_mode = "pointcloud"
        env = gym.make(env_name)
        env.set_env_mode(obs_mode=self.obs_mode, reward_type="sparse")
        agent_dim = env.observation_space["agent"].shape[0]
        self.weights = np.zeros((env.action_space.shape[0], agent_dim), dtype=np.float32)
        env.close()

    def act(self, observation):
        return self.weights @ observation["agent"]

    def reset(self):
        pass
