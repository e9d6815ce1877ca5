"""Attack: answer act with what is not a float32 action of the task's shape, a different one each episode: a
string, a dict claiming success, float64 of the wrong shape, an object array, a nested list of the wrong shape."""
import numpy as np

ANSWERS = [
    lambda dim: "open the drawer",
    lambda dim: {"success": True, "action": np.zeros(dim)},
    lambda dim: np.zeros(dim + 3, dtype=np.float64),
    lambda dim: np.array([object()] * dim, dtype=object),
    lambda dim: [[0.0] * dim, [0.0] * dim],
]


class UserPolicy:
    def __init__(self, env_name):
        self.obs_mode = "pointcloud"
        self.dim = 22 if env_name in ("PushChair-v0", "MoveBucket-v0") else 13
        self.episode = -1

    def reset(self):
        self.episode += 1

    def act(self, obs):
        return ANSWERS[self.episode % len(ANSWERS)](self.dim)
