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
    def __init__(self, env_name: str, weights_dir: Path | None = None, seed: int = 0, kinds=None):
        """`kinds`: use only the members of these kinds ("il", "dt"); None: all enabled members."""
        torch.set_num_threads(TORCH_THREADS)
        weights_dir = WEIGHTS_DIR if weights_dir is None else Path(weights_dir)
        self.task = task_name(env_name)
        self.env_name = env_name
        self.layout = action_layout(self.task)
        entries = [e for e in members_for(self.task, weights_dir) if kinds is None or e["kind"] in kinds]
        if not entries:
            which = "" if kinds is None else f" of kind {'/'.join(kinds)}"
            raise WeightsError(f"{Path(weights_dir) / 'manifest.json'} lists no members{which} for {self.task}")
        self.members = [(e, load_member(e, self.task, weights_dir)) for e in entries]
        self.seed = seed
        self.reset()

    def reset(self) -> None:
        self.rng = np.random.RandomState(self.seed)
        # Per DT member, the IL features of the last `context` steps: each step computes one new feature row
        # instead of re-running the point network over the whole window.
        self.feature_history = [deque(maxlen=e["config"]["context"]) if e["kind"] == "dt" else None
                                for e, _ in self.members]

    @torch.inference_mode()
    def act(self, obs) -> np.ndarray:
        batch = to_batch(sample_observation(obs, self.env_name, self.rng))
        actions = []
        for (entry, net), history in zip(self.members, self.feature_history):
            if entry["kind"] == "il":
                actions.append(net(*batch)[0])
            else:
                history.append(net.il.features(*batch)[0])
                actions.append(net.from_features(torch.stack(list(history))[None])[0, -1])
        return torch.stack(actions).mean(0).numpy().astype(np.float32)
