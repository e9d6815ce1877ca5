"""The 2021 entry point. `UserPolicy(env_name)` sets `obs_mode`, `act(obs)` returns float32 (13|22,) in [-1, 1].

Which policy runs is read from `config.json` beside this file (per task: "hrm" or "ensemble"), or given
with `UserPolicy(env_name, policy=...)`. An unknown or unavailable choice fails at construction. Inside an
episode a bad observation or an internal error never crashes the evaluation: the policy logs one warning per
episode and returns the safe action (no base or arm motion, fingers as last commanded, so a grasp is kept).
"""
from __future__ import annotations

import json
import logging
from pathlib import Path
from typing import Callable, Optional

import numpy as np

from spec2021 import action_layout, task_name

CONFIG_PATH = Path(__file__).with_name("config.json")
log = logging.getLogger("submission")


def _make_hrm(env_name: str):
    from .hrm import HRMPolicy

    return HRMPolicy(env_name)


def _learned(kinds: Optional[tuple[str, ...]]) -> Callable:
    """The ensemble of the manifest's members for the task, or only its members of the given kinds."""
    def build(env_name: str):
        try:
            from .learned import EnsemblePolicy
        except ImportError as err:
            raise RuntimeError("the learned ensemble is not available in this build (submission.learned has no "
                               "EnsemblePolicy); choose policy='hrm'") from err
        return EnsemblePolicy(env_name, kinds=kinds)
    return build


# "il" / "dt" run one kind of the ensemble's members alone (the ablation rows of the paper's Table 1).
POLICY_BUILDERS: dict[str, Callable] = {"hrm": _make_hrm, "ensemble": _learned(None),
                                        "il": _learned(("il",)), "dt": _learned(("dt",))}


def available_policies() -> list[str]:
    return sorted(POLICY_BUILDERS)


def configured_policy(task: str, config_path: Path = CONFIG_PATH) -> str:
    try:
        config = json.loads(Path(config_path).read_text())
        return config["policies"][task]
    except FileNotFoundError as err:
        raise RuntimeError(f"policy config {config_path} is missing") from err
    except (json.JSONDecodeError, KeyError, TypeError) as err:
        raise RuntimeError(f"policy config {config_path} has no valid entry for {task}: {err}") from err


class UserPolicy:
    obs_mode = "pointcloud"

    def __init__(self, env_name: str, policy: Optional[str] = None, config_path: Path = CONFIG_PATH):
        self.env_name = env_name
        self.task = task_name(env_name)
        self.layout = action_layout(self.task)
        self.policy_name = policy if policy is not None else configured_policy(self.task, config_path)
        if self.policy_name not in POLICY_BUILDERS:
            raise ValueError(f"unknown policy {self.policy_name!r} for {self.task}; choose one of {available_policies()}")
        self.impl = POLICY_BUILDERS[self.policy_name](env_name)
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
