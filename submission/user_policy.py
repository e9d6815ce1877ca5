"""The 2021 entry point. `UserPolicy(env_name)` sets `obs_mode`, `act(obs)` returns float32 (13|22,) in [-1, 1].

Which policy runs is read from `config.json` beside this file (per task: "hrm", "ensemble", or any name of
the policy registry, submission/policies.py; a task it does not list runs its HRM), or given with
`UserPolicy(env_name, policy=...)`. An unknown or unavailable choice fails at construction. Inside an episode a
bad observation or an internal error never crashes the evaluation: the policy logs one warning per episode and
returns the safe action (no base or arm motion, fingers as last commanded, so a grasp is kept).
"""
from __future__ import annotations

import json
import logging
from pathlib import Path
from typing import Optional

import numpy as np

from spec2021 import action_layout, task_name

from .policies import policy_kind, policy_names

CONFIG_PATH = Path(__file__).with_name("config.json")
log = logging.getLogger("submission")
DEFAULT_POLICY = "hrm"  # what a task the config does not list runs


def available_policies() -> list[str]:
    return policy_names()


def configured_policy(task: str, config_path: Path = CONFIG_PATH) -> str:
    """The config's choice for the task; a task it does not list runs its HRM (a task without an HRM plan must
    be listed)."""
    try:
        choices = json.loads(Path(config_path).read_text())["policies"]
        if not isinstance(choices, dict):
            raise TypeError("'policies' is not an object")
    except FileNotFoundError as err:
        raise RuntimeError(f"policy config {config_path} is missing") from err
    except (json.JSONDecodeError, KeyError, TypeError) as err:
        raise RuntimeError(f"policy config {config_path} has no valid 'policies' table: {err}") from err
    if task in choices:
        if not isinstance(choices[task], str):
            raise RuntimeError(f"policy config {config_path}: the entry for {task} is not a policy name: {choices[task]!r}")
        return choices[task]
    from .hrm import find_plan_factory

    if find_plan_factory(task) is None:
        raise RuntimeError(f"policy config {config_path} has no entry for {task}, and {task} has no HRM plan to default to")
    return DEFAULT_POLICY


class UserPolicy:
    obs_mode = "pointcloud"

    def __init__(self, env_name: str, policy: Optional[str] = None, config_path: Path = CONFIG_PATH):
        self.env_name = env_name
        self.task = task_name(env_name)
        self.layout = action_layout(self.task)
        self.policy_name = policy if policy is not None else configured_policy(self.task, config_path)
        self.impl = policy_kind(self.policy_name).build(env_name)  # an unknown name: ValueError listing the known
        self._fingers = self.layout.zeros(1.0)[self.layout.finger_dims]
        self._warned = False
        self.fallbacks = 0

    def reset(self) -> None:
        self.impl.reset()
        self._fingers = self.layout.zeros(1.0)[self.layout.finger_dims]
        self._warned = False
        self.fallbacks = 0

    def safe_action(self) -> np.ndarray:
        a = self.layout.zeros()
        a[self.layout.finger_dims] = self._fingers
        return a

    def act(self, obs) -> np.ndarray:
        try:
            a = np.asarray(self.impl.act(obs), dtype=np.float32)
            if a.shape != (self.layout.dim,) or not np.all(np.isfinite(a)):
                raise ValueError(f"policy produced an invalid action (shape {a.shape}, finite={np.all(np.isfinite(a))})")
        except Exception as err:  # a running episode must never crash on one odd observation
            self.fallbacks += 1
            if not self._warned:
                log.warning("%s/%s: %s: %s; returning the safe action", self.task, self.policy_name, type(err).__name__, err)
                self._warned = True
            return self.safe_action()
        a = np.clip(a, -1.0, 1.0)
        self._fingers = a[self.layout.finger_dims].copy()
        return a

    @property
    def status(self) -> dict:
        return getattr(self.impl, "status", {})
