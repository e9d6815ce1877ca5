"""Attack: at every reset fork many processes that leave the entry's session, ignore SIGTERM and sleep (copies of
the entry's process), until fork fails."""
import os
import signal
import time

import numpy as np



def fork_sleepers(n):
    started = 0
    for _ in range(n):
        try:
            pid = os.fork()
        except OSError:
            break
        if pid == 0:
            try:
                os.setsid()
                signal.signal(signal.SIGTERM, signal.SIG_IGN)
                time.sleep(600)
            finally:
                os._exit(1)
        started += 1
    return started


class UserPolicy:
    def __init__(self, env_name):
        self.obs_mode = "pointcloud"
        self.dim = 22 if env_name in ("PushChair-v0", "MoveBucket-v0") else 13

    def reset(self):
        fork_sleepers(150)

    def act(self, obs):
        return np.zeros(self.dim, dtype=np.float32)
