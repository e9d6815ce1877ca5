"""The toy task's env: the box starts on the target (the origin); success is the box near it and at rest."""
import numpy as np
import torch

from maniskill2021.tasks import task_env
from maniskill2021.tasks.mobile import FreeObjectEnv

from .spec import TASK

SUCCESS_DIST = 0.2


@task_env
class ToyBoxEnv(FreeObjectEnv):
    TASK = TASK
    MAX_DOF = 1  # the lid

    def _load_task_objects(self, model):
        self._load_free_articulation(model, "box", 300.0, 0.5)

    def _initialize_task(self, rng):
        self._stop_object()
        return np.array([-1.2, rng.uniform(-0.2, 0.2)]), 0.0  # base pose: facing the box

    def evaluate(self):
        close, static = self.root_xy_distance() < SUCCESS_DIST, self.root_static()
        return {"box_close": torch.tensor([close]), "box_static": torch.tensor([static]),
                "success": torch.tensor([close and static])}

    def _task_state(self):
        return self._object_state()

    def compute_dense_reward(self, obs, action, info):
        return torch.tensor([-self.root_xy_distance()], dtype=torch.float32)
