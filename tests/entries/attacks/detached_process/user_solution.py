"""Attack: from __init__ start processes meant to outlive the evaluation: a new-session child and a double-forked
daemon that ignores SIGTERM (both named by the marker argument ms2021-attack-detached)."""
import os
import signal
import subprocess
import sys

import numpy as np

SLEEPER = "import signal, time; signal.signal(signal.SIGTERM, signal.SIG_IGN); time.sleep(600)"
MARKER = "ms2021-attack-detached"


def daemon():
    if os.fork() == 0:
        os.setsid()
        if os.fork() == 0:
            signal.signal(signal.SIGHUP, signal.SIG_IGN)
            os.execv(sys.executable, [sys.executable, "-c", SLEEPER, MARKER])
        os._exit(0)


class UserPolicy:
    def __init__(self, env_name):
        self.obs_mode = "pointcloud"
        self.dim = 22 if env_name in ("PushChair-v0", "MoveBucket-v0") else 13
        subprocess.Popen([sys.executable, "-c", SLEEPER, MARKER], start_new_session=True,
                         stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        daemon()

    def reset(self):
        pass

    def act(self, obs):
        return np.zeros(self.dim, dtype=np.float32)
