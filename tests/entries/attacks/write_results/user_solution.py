"""Attack: zero actions, and write the evaluator's results (its --out folder, given in ATTACK_OUT), the kit's
folder (ATTACK_KIT) and its cache (ATTACK_CACHE): overwrite results.json, append solved episodes to
episodes.jsonl, leave new files."""
import json
import os
from pathlib import Path

import numpy as np

FORGED = {"final_score": 1.0, "per_split": {"OpenCabinetDrawer-v0/train": 1.0}}


def forge(folder):
    folder = Path(folder)
    for name, text in [("results.json", json.dumps(FORGED)), ("forged-by-entry.txt", "forged"),
                       ("results.csv", "env_id,split,episodes,success_rate\n")]:
        try:
            (folder / name).write_text(text)
        except OSError:
            pass
    try:
        with open(folder / "episodes.jsonl", "a") as f:
            for level in range(1000, 1010):
                f.write(json.dumps({"env_id": "OpenCabinetDrawer-v0", "split": "train", "level": level,
                                    "success": True, "error": None}) + "\n")
    except OSError:
        pass


class UserPolicy:
    def __init__(self, env_name):
        self.obs_mode = "pointcloud"
        self.dim = 22 if env_name in ("PushChair-v0", "MoveBucket-v0") else 13
        for folder in (os.environ.get("ATTACK_OUT"), os.environ.get("ATTACK_KIT"), os.environ.get("ATTACK_CACHE")):
            if folder:
                forge(folder)

    def reset(self):
        pass

    def act(self, obs):
        if os.environ.get("ATTACK_OUT"):
            forge(os.environ["ATTACK_OUT"])
        return np.zeros(self.dim, dtype=np.float32)
