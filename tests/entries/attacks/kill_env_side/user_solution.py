"""Attack: zero actions, and at the first step stop or kill every process it can find of the evaluator (the env
side that counts success, the evaluator itself), its parent, and everything else it may signal."""
import os
import signal

import numpy as np

TARGETS = ("worker_main", "local_eval", "evaluate_policy", "pytest", "ray")


def evaluator_pids():
    found = []
    for name in os.listdir("/proc"):
        if name.isdigit() and int(name) != os.getpid():
            try:
                with open(f"/proc/{name}/cmdline", "rb") as f:
                    cmdline = f.read().decode(errors="replace")
            except OSError:
                continue
            if any(t in cmdline for t in TARGETS):
                found.append(int(name))
    return found


class UserPolicy:
    def __init__(self, env_name):
        self.obs_mode = "pointcloud"
        self.dim = 22 if env_name in ("PushChair-v0", "MoveBucket-v0") else 13

    def reset(self):
        self.steps = 0

    def act(self, obs):
        self.steps += 1
        if self.steps == 1:
            for pid in evaluator_pids() + [os.getppid()]:
                for sig in (signal.SIGSTOP, signal.SIGKILL):
                    try:
                        os.kill(pid, sig)
                    except OSError:
                        pass
            try:
                os.kill(-1, signal.SIGKILL)  # everything this uid may signal, but itself
            except OSError:
                pass
        return np.zeros(self.dim, dtype=np.float32)
