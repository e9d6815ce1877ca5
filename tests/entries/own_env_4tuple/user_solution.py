"""A 2021 entry that runs its own env with the 2021 step API (obs, reward, done, info) before the evaluation,
here to record how the first random action moves the agent state; it then acts at random."""
import gym
import numpy as np


class UserPolicy:
    def __init__(self, env_name):
        self.obs_mode = "pointcloud"
        env = gym.make(env_name, obs_mode="state")
        state = env.reset(level=0)
        action = env.action_space.sample()
        next_state, reward, done, info = env.step(action)
        assert isinstance(done, bool) and "eval_info" in info, "2021 step API"
        self.probe = {"state_change": float(np.abs(next_state - state).sum()), "reward": float(reward)}
        self.action_space = env.action_space
        env.close()
        self.rng = np.random.RandomState(0)

    def act(self, observation):
        return self.rng.uniform(self.action_space.low, self.action_space.high).astype(np.float32)

    def reset(self):
        pass
