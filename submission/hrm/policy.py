"""HRMPolicy: builds the task's plan and runs it on named observation views."""
from __future__ import annotations

import dataclasses

import numpy as np

from spec2021 import action_layout, task_spec

from ..observation import Observation
from ..policies import PolicyKind, register_policy
from .registry import load_plan_factory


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
        status = {"subtask": self.plan.current, "failure": self.plan.failure, "memory_keys": memory_keys(self.plan.memory)}
        attempts = getattr(self.plan.memory, "attempts", None)
        if attempts:  # the opening modes tried and how each ended (the cabinet plans)
            status["attempts"] = list(attempts)
        mode = getattr(self.plan.memory, "opening_mode", None)
        if callable(mode):  # the mode of the attempt under way (the one that won, at the end)
            status["opening_mode"] = mode()
        return status


def memory_keys(memory) -> list[str]:
    """What a plan's memory holds so far: a dict's keys, or a memory dataclass's fields that are set."""
    if dataclasses.is_dataclass(memory):
        return sorted(f.name for f in dataclasses.fields(memory) if getattr(memory, f.name) is not None)
    return sorted(memory)


register_policy(PolicyKind("hrm", HRMPolicy, "the heuristic rule-based controller: one sub-task plan per task"))
