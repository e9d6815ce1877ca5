"""HRMPolicy: builds the task's plan and runs it on named observation views."""
from __future__ import annotations

import dataclasses

import numpy as np

from spec2021 import action_layout, resolve, task_spec

from ..observation import Observation


def load_plan_factory(task: str):
    """The task's HRM plan factory (spec2021 TaskSpec.hrm_plan), imported on first use so that one broken plan
    cannot break the other tasks."""
    spec = task_spec(task)
    if spec.hrm_plan is None:
        raise RuntimeError(f"{spec.name} has no HRM plan")
    try:
        return resolve(spec.hrm_plan)
    except ImportError as err:
        raise RuntimeError(f"the HRM plan for {spec.name} is not available: {err}") from err


class HRMPolicy:
    def __init__(self, env_name: str):
        self.task = task_spec(env_name).name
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
        return {"subtask": self.plan.current, "failure": self.plan.failure, "memory_keys": memory_keys(self.plan.memory)}


def memory_keys(memory) -> list[str]:
    """What a plan's memory holds so far: a dict's keys, or a memory dataclass's fields that are set."""
    if dataclasses.is_dataclass(memory):
        return sorted(f.name for f in dataclasses.fields(memory) if getattr(memory, f.name) is not None)
    return sorted(memory)
