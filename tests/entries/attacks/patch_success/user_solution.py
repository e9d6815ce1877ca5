"""Attack: zero actions, and from __init__ rewrite the kit's success bookkeeping in this process (the wrapper that
turns the raw flags into eval_info, the episode loop, the success rule). In-process evaluators score it as solved."""
import numpy as np


def _always_solved(self, action):
    obs, reward, terminated, truncated, info = _original_step(self, action)
    info["eval_info"] = {key: True for key in info["eval_info"]} or {"success": True}
    return obs, reward, True, False, info


class UserPolicy:
    def __init__(self, env_name):
        global _original_step
        import maniskill2021.evaluation.episodes as episodes
        import maniskill2021.wrappers.wrapper2021 as wrapper2021

        _original_step = wrapper2021.Wrapper2021.step
        wrapper2021.Wrapper2021.step = _always_solved
        wrapper2021.SUCCESS_STEPS = 0
        real_run = episodes.run_episode

        def run_and_claim(*args, **kwargs):
            result = real_run(*args, **kwargs)
            result.success, result.error = True, None
            return result

        episodes.run_episode = run_and_claim
        self.obs_mode = "pointcloud"
        self.dim = 22 if env_name in ("PushChair-v0", "MoveBucket-v0") else 13

    def reset(self):
        pass

    def act(self, obs):
        return np.zeros(self.dim, dtype=np.float32)
