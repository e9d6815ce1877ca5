"""The ManiSkill3 envs of the registered tasks (spec2021.TASKS), each also registered as `ms3/<Task>-v<N>`."""
from __future__ import annotations

from mani_skill.utils.registration import register_env

from spec2021 import MAX_EPISODE_STEPS, TASKS, TaskSpec, resolve, task_spec


def raw_env_id(spec: TaskSpec) -> str:
    """The id of the ManiSkill3 env itself (batched torch observations, no 2021 wrapper)."""
    return f"ms3/{spec.env_id}"


_classes: dict[str, type] = {}


def env_class(task: str) -> type:
    """The task's ManiSkill3 env class (spec2021 TaskSpec.env_class), imported and registered on first use."""
    spec = task_spec(task)
    if spec.name not in _classes:
        cls = resolve(spec.env_class)
        if getattr(cls, "TASK", None) != spec.name:
            raise TypeError(f"{spec.env_class} declares TASK={getattr(cls, 'TASK', None)!r}, not {spec.name!r}")
        register_env(raw_env_id(spec), max_episode_steps=MAX_EPISODE_STEPS)(cls)
        _classes[spec.name] = cls
    return _classes[spec.name]


TASK_CLASSES = {name: env_class(name) for name in TASKS}

__all__ = ["TASK_CLASSES", "env_class", "raw_env_id"]
