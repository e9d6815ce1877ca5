"""Policies the evaluator can run: the shipped UserPolicy, a forced choice, random, or any 2021 user_solution.py."""
from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np

from ..layout import action_layout

POLICY_KINDS = ("user_solution", "hrm", "ensemble", "il", "dt", "random")
REPO_ROOT = Path(__file__).resolve().parents[2]


class RandomPolicy:
    obs_mode = "pointcloud"

    def __init__(self, env_name: str, seed: int = 0):
        self.dim = action_layout(env_name).dim
        self.seed = seed
        self.rng = np.random.RandomState(seed)

    def reset(self):
        self.rng = np.random.RandomState(self.seed)  # same actions every episode, whichever worker runs it

    def act(self, obs):
        return self.rng.uniform(-1, 1, self.dim).astype(np.float32)


def import_user_solution(solution_dir: Path):
    """Import UserPolicy from `<solution_dir>/user_solution.py` the way the 2021 evaluator did (dir on sys.path)."""
    solution_dir = Path(solution_dir).resolve()
    path = solution_dir / "user_solution.py"
    if not path.exists():
        raise FileNotFoundError(f"no user_solution.py in {solution_dir}")
    if str(solution_dir) not in sys.path:
        sys.path.insert(0, str(solution_dir))
    spec = importlib.util.spec_from_file_location(f"user_solution_{abs(hash(str(solution_dir)))}", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    if not hasattr(module, "UserPolicy"):
        raise AttributeError(f"{path} defines no UserPolicy")
    return module.UserPolicy


def load_policy(kind: str, env_name: str, solution_dir: Path | None = None):
    if kind not in POLICY_KINDS:
        raise ValueError(f"unknown policy {kind!r}; choose one of {list(POLICY_KINDS)}")
    if kind == "random":
        return RandomPolicy(env_name)
    if kind == "user_solution":
        return import_user_solution(solution_dir or REPO_ROOT)(env_name)
    from submission import UserPolicy

    return UserPolicy(env_name, policy=kind)
