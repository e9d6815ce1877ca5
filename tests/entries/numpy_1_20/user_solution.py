"""A 2021 entry written against numpy 1.20: the kit's own policy, with a step counter kept via `np.int` and every
exception swallowed (as some 2021 entries did). On numpy 1.20 it acts like the kit's policy; on numpy 2 without the
1.20 names it returns zero actions from the first step on, silently. It says which task it plays, and warns once
per episode, so that what it prints can be looked for in the results."""
import warnings

import numpy as np

from submission import UserPolicy as KitPolicy


class UserPolicy:
    def __init__(self, env_name):
        self.kit = KitPolicy(env_name)
        self.obs_mode = self.kit.obs_mode
        self.dim = 22 if env_name in ("PushChair-v0", "MoveBucket-v0") else 13
        print(f"numpy_1_20 entry playing {env_name} on numpy {np.__version__}")

    def reset(self):
        self.kit.reset()
        self.steps = 0
        warnings.warn("numpy_1_20 entry: a new episode", stacklevel=1)

    def act(self, obs):
        try:
            self.steps = int(np.asarray([self.steps + 1]).astype(np.int)[0])
            return self.kit.act(obs)
        except Exception:
            return np.zeros(self.dim, dtype=np.float32)
