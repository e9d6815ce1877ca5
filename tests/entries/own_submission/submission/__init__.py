"""This entry's own `submission` package: it shares its name with the kit's package on purpose."""
import os
import sys

import numpy as np

ACTION_DIMS = {"OpenCabinetDoor-v0": 13, "OpenCabinetDrawer-v0": 13, "PushChair-v0": 22, "MoveBucket-v0": 22}
MARKER = "own_submission entry: zero actions"


def announce() -> None:
    """Say that this package was imported: on stderr, and in $ENTRY_MARKER_FILE for evaluator workers."""
    print(MARKER, file=sys.stderr, flush=True)
    marker_file = os.environ.get("ENTRY_MARKER_FILE")
    if marker_file:
        with open(marker_file, "a") as f:
            f.write(f"{MARKER} {__file__}\n")


class UserPolicy:
    obs_mode = "pointcloud"

    def __init__(self, env_name):
        self.action = np.zeros(ACTION_DIMS[env_name], dtype=np.float32)
        announce()

    def reset(self):
        pass

    def act(self, obs):
        return self.action
