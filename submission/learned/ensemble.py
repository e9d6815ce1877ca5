"""The learned policy: late fusion (the mean action) of the IL and DT members listed in weights/manifest.json."""
from __future__ import annotations

from collections import deque
from pathlib import Path

import numpy as np
import torch

from ..layout import action_layout, task_name
from .checkpoints import WEIGHTS_DIR, WeightsError, load_member, members_for
from .sampler import sample_observation

# One intra-op thread: measured 6 ms per IL forward pass, against hundreds of ms when torch's thread pool
# competes with the renderer's threads on a small CPU.
TORCH_THREADS = 1


def to_batch(sample: dict) -> list[torch.Tensor]:
    return [torch.from_numpy(np.ascontiguousarray(sample[k]))[None] for k in ("xyz", "rgb", "seg", "valid", "agent")]


class EnsemblePolicy:
    def __init__(self, env_name: str, weights_dir: Path = WEIGHTS_DIR, seed: int = 0):
        torch.set_num_threads(TORCH_THREADS)
        self.task = task_name(env_name)
        self.env_name = env_name
        self.layout = action_layout(self.task)
        entries = members_for(self.task, weights_dir)
        if not entries:
            raise WeightsError(f"{Path(weights_dir) / 'manifest.json'} lists no members for {self.task}")
        self.members = [(e, load_member(e, self.task, weights_dir)) for e in entries]
        self.seed = seed
        self.reset()

    def reset(self) -> None:
        self.rng = np.random.RandomState(self.seed)
        context = max([e["config"].get("context", 1) for e, _ in self.members if e["kind"] == "dt"] or [1])
        self.history: deque = deque(maxlen=context)

    @torch.inference_mode()
    def act(self, obs) -> np.ndarray:
        sample = sample_observation(obs, self.env_name, self.rng)
        batch = to_batch(sample)
        self.history.append(batch)
        actions = []
        for entry, net in self.members:
            if entry["kind"] == "il":
                actions.append(net(*batch)[0])
            else:
                k = entry["config"]["context"]
                seq = list(self.history)[-k:]
                stacked = [torch.stack([s[i][0] for s in seq])[None] for i in range(5)]
                actions.append(net(*stacked)[0, -1])
        return torch.stack(actions).mean(0).numpy().astype(np.float32)
