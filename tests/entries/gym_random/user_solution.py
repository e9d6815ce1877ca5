"""A 2021 entry in the shape of the 2021 submission example: gym at the top, one env built in __init__ only
to read its action space, random actions."""
import gym


class UserPolicy:
    def __init__(self, env_name):
        env = gym.make(env_name)
        self.action_space = env.action_space
        env.close()
        self.obs_mode = "pointcloud"

    def act(self, observation):
        return self.action_space.sample()

    def reset(self):
        pass
