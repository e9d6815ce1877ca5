"""HRMPolicy: builds the task's plan and runs it on named observation views."""
from __future__ import annotations

import importlib

import numpy as np

from ..layout import action_layout, task_name
from ..observation import Observation

# task -> "module:function" returning a fresh Plan; imported lazily so one broken plan cannot break the rest.
PLAN_FACTORIES = {
    "OpenCabinetDoor": "submission.hrm.cabinet:make_door_plan",
    "OpenCabinetDrawer": "submission.hrm.cabinet:make_drawer_plan",
    "PushChair": "submission.hrm.chair:make_plan",
    "MoveBucket": "submission.hrm.bucket:make_plan",
}


def load_plan_factory(task: str):
    module, fn = PLAN_FACTORIES[task].split(":")
    try:
        return getattr(importlib.import_module(module), fn)
    except (ImportError, AttributeError) as err:
        raise RuntimeError(f"the HRM plan for {task} ({PLAN_FACTORIES[task]}) is not available: {err}") from err


class HRMPolicy:
    def __init__(self, env_name: str):
        self.task = task_name(env_name)
        self.env_name = env_name
        self.layout = action_layout(self.task)
        self._factory = load_plan_factory(self.task)
        self.plan = self._factory()

    def reset(self) -> None:
        self.plan = self._factory()

    def act(self, obs) -> np.ndarray:
        return self.plan.act(Observation(obs, self.env_name))

    @property
    def status(self) -> dict:
        return {"subtask": self.plan.current, "failure": self.plan.failure, "memory_keys": sorted(self.plan.memory)}
