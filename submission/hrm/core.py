"""The HRM sub-task library: a plan is an ordered list of sub-tasks; the first unfinished one acts each step.

Sub-tasks read the step's `Observation` and the plan's shared memory (estimates frozen by earlier sub-tasks: a
dataclass of the plan's own, with named, documented fields, made afresh for every episode), and return a full
normalized action, or None once finished. `Plan.act` then moves on to the next sub-task in the same step, so a
finished sub-task costs no idle step. A sub-task names the one to continue at by reference (its class), and says
why it gave up in `failure`: the plan keeps the first.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable, Optional, Union

import numpy as np

from spec2021 import ActionLayout

from ..friction import compensate_friction
from ..observation import Observation


@dataclass
class Context:
    obs: Observation
    layout: ActionLayout
    memory: Any  # the plan's memory dataclass
    step: int
    log: list = field(default_factory=list)  # the plan's log: kept for the whole episode
    plan: Optional["Plan"] = None

    def zeros(self, fingers: float = 1.0) -> np.ndarray:
        return self.layout.zeros(fingers)

    def goto(self, target: "SubTaskRef", why: str = "") -> None:
        """From the next step on, the plan continues at `target` (a sub-task class of the plan, or its name: a
        transition: a retry goes back, a give-up goes forward): the sub-tasks before it count as finished, it and
        those after start afresh."""
        if self.plan is None:
            raise RuntimeError("goto needs a plan")
        name = self.plan.request_goto(target)
        if why:
            self.log.append(f"step {self.step}: -> {name} ({why})")


class SubTask:
    """Base class: `act` returns an action, or None when the sub-task is finished."""

    def __init__(self, name: Optional[str] = None):
        self.name = name or type(self).__name__
        self.reset()  # a sub-task's per-attempt state is set in one place, `reset`

    def reset(self) -> None:
        self.steps, self.done = 0, False
        # why it gave up (or, for an opening motion, why it stopped); the plan keeps the first one, and the
        # evaluator reports it for an episode that ends unsuccessfully
        self.failure: Optional[str] = None
        self._last_step = False

    def finish_after(self, action: np.ndarray) -> np.ndarray:
        """Return `action` for this step and finish: the next sub-task acts from the next step on."""
        self._last_step = True
        return action

    def __call__(self, ctx: Context) -> Optional[np.ndarray]:
        if self.done:
            return None
        if self._last_step:
            self.done = True
            return None
        action = self.act(ctx)
        if action is None:
            self.done = True
        else:
            self.steps += 1
        return action

    def act(self, ctx: Context) -> Optional[np.ndarray]:
        raise NotImplementedError


SubTaskRef = Union[str, type, SubTask]


class Call(SubTask):
    """Run a function once (perception, freezing an estimate); takes no env step."""

    def __init__(self, fn: Callable[[Context], None], name: Optional[str] = None):
        super().__init__(name or getattr(fn, "__name__", "Call"))
        self.fn = fn

    def act(self, ctx):
        self.fn(ctx)
        return None


class Plan:
    """Ordered sub-tasks; the first unfinished one acts. Records where it is and why it stopped."""

    def __init__(self, subtasks: list[SubTask], layout: ActionLayout, idle_fingers: float = 1.0,
                 memory: Callable[[], Any] = dict):
        names = [t.name for t in subtasks]
        if len(set(names)) != len(names):
            raise ValueError(f"sub-task names must be unique in a plan: {names}")
        self.subtasks, self.layout, self.idle_fingers = subtasks, layout, idle_fingers
        self.new_memory = memory  # the plan's memory type: a fresh one per episode
        self.memory = memory()
        self.log: list[str] = []
        self.step_count = 0
        self.failure: Optional[str] = None
        self._pending_goto: Optional[str] = None

    def reset(self) -> None:
        for t in self.subtasks:
            t.reset()
        self.memory = self.new_memory()
        self.log.clear()
        self.step_count = 0
        self.failure = None
        self._pending_goto = None

    def request_goto(self, target: SubTaskRef) -> str:
        """Continue at `target` from the next step: a sub-task of the plan, its class (one of its kind in the
        plan) or its name. Returns its name."""
        if isinstance(target, SubTask):
            matches = [t for t in self.subtasks if t is target]
        elif isinstance(target, type):
            matches = [t for t in self.subtasks if type(t) is target]
        else:
            matches = [t for t in self.subtasks if t.name == target]
        if len(matches) != 1:
            what = getattr(target, "__name__", target)
            raise ValueError(f"{len(matches)} sub-tasks {what!r} in this plan (one is needed): "
                             f"{[t.name for t in self.subtasks]}")
        self._pending_goto = matches[0].name
        return matches[0].name

    def start_at(self, target: SubTaskRef) -> None:
        """Continue at `target` from the next step, at once: puts a plan in a state to drive it from there (tests,
        replays of a phase)."""
        self.request_goto(target)
        self._apply_goto()

    def _apply_goto(self) -> None:
        names = [t.name for t in self.subtasks]
        start = names.index(self._pending_goto)
        for i, t in enumerate(self.subtasks):
            if i < start:
                t.done = True
            else:
                t.reset()
        self._pending_goto = None

    @property
    def current(self) -> str:
        for t in self.subtasks:
            if not t.done:
                return t.name
        return "finished"

    def act(self, obs: Observation) -> np.ndarray:
        ctx = Context(obs, self.layout, self.memory, self.step_count, self.log, self)
        self.step_count += 1
        for t in self.subtasks:
            if t.done:
                continue
            action = t(ctx)
            if t.failure is not None and self.failure is None:
                self.failure = f"{t.name}: {t.failure}"
            if self._pending_goto is not None:
                self._apply_goto()
            if action is not None:
                return np.clip(compensate_friction(obs.yaw, self.layout, action), -1.0, 1.0).astype(np.float32)
        return self.layout.zeros(self.idle_fingers)
