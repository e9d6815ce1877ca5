"""Which HRM plan runs which task: each plan module registers its factory with `@plan_for_task("Task")`.

The plan modules of this package are imported on the first lookup that misses (spec2021.plugins), so a new
task's plan is one new module here; a module that fails to import breaks only the tasks it would have served.
"""
from __future__ import annotations

from typing import Callable

from spec2021 import task_spec
from spec2021.plugins import failure_note, import_package_modules

_factories: dict[str, Callable] = {}


def plan_for_task(task: str) -> Callable[[Callable], Callable]:
    """Decorator: the function returns a fresh Plan for the registered task `task`."""
    name = task_spec(task).name

    def register(factory: Callable) -> Callable:
        known = _factories.get(name)
        if known is not None and known is not factory:
            raise ValueError(f"{name} already has the HRM plan {known.__module__}.{known.__qualname__}")
        _factories[name] = factory
        return factory
    return register


def find_plan_factory(task: str) -> Callable | None:
    """The task's plan factory, or None when no module registered one."""
    name = task_spec(task).name
    if name not in _factories:
        import_package_modules(__package__)
    return _factories.get(name)


def load_plan_factory(task: str) -> Callable:
    factory = find_plan_factory(task)
    if factory is None:
        raise RuntimeError(f"{task_spec(task).name} has no HRM plan (register one with @plan_for_task)"
                           f"{failure_note(import_package_modules(__package__))}")
    return factory
