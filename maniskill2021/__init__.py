"""The SAPIEN ManiSkill Challenge 2021 tasks, re-implemented on ManiSkill3.

Importing this package registers every task of the registry (`spec2021.TASKS`: OpenCabinetDoor,
OpenCabinetDrawer, PushChair, MoveBucket) with gymnasium under its 2021 id (2021-format observations, the
2021 wrapper); the raw ManiSkill3 env is registered as `ms3/<Task>-v0` once `maniskill2021.tasks` is imported
(by the first `make`).
"""
from __future__ import annotations

import os
import tempfile
import warnings

# SAPIEN's Vulkan renderer wants a runtime dir; headless machines and containers often have none, and a
# container run with `--user` inherits one that belongs to the image's user.
_given_runtime = os.environ.get("XDG_RUNTIME_DIR")
if not (_given_runtime and os.path.isdir(_given_runtime) and os.access(_given_runtime, os.W_OK | os.X_OK)):
    _runtime = os.path.join(tempfile.gettempdir(), f"xdg-runtime-{os.getuid()}")
    os.makedirs(_runtime, mode=0o700, exist_ok=True)
    os.environ["XDG_RUNTIME_DIR"] = _runtime

import gymnasium as gym  # noqa: E402 (after the runtime-dir set-up above)

from spec2021 import env_ids, task_spec  # noqa: E402

ENV_IDS = env_ids()

# The simulator side (mani_skill, sapien, torch: ~4 s and ~400 MB) is imported on first use, so that a process
# that only needs the registry or the evaluation plumbing (an entry's sandboxed process) does not pay for it.
_LAZY = {"TASK_CLASSES": ".tasks", "env_class": ".tasks", "Wrapper2021": ".wrappers"}


def __getattr__(name: str):
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name], __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def make(env_id: str, obs_mode: str = "pointcloud", split: str = "train", objects: str = "procedural",
         reward_mode: str = "dense", **kwargs):
    """Build a 2021-format env: numpy unbatched obs, 10-step success rule, 200-step episodes.

    kwargs go to the ManiSkill3 env (e.g. `render_mode="rgb_array"`, `model_ids=[...]`,
    `simplified_robot_visuals=False` for the full robot meshes).
    """
    from .tasks import env_class
    from .wrappers import Wrapper2021

    env_cls = env_class(task_spec(env_id).name)  # an unknown id is a ValueError listing the known ones
    return Wrapper2021(env_cls(obs_mode=obs_mode, split=split, objects=objects, reward_mode=reward_mode, **kwargs))


def register_gym_ids() -> None:
    """Register every task of the registry with gymnasium under its 2021 id (idempotent: a task registered
    later with spec2021.register_task gets its id by calling this again)."""
    for env_id in env_ids():
        if env_id in gym.envs.registry:
            continue
        gym.register(id=env_id, entry_point=make, kwargs={"env_id": env_id}, disable_env_checker=True,
                     order_enforce=False)
    # mani-skill ships a different OpenCabinetDrawer-v1 (Fetch); ours is the 2021 v0 on purpose.
    warnings.filterwarnings("ignore", message=r".*OpenCabinetDrawer-v\d+.* is out of date.*")


register_gym_ids()

__all__ = ["ENV_IDS", "make", "register_gym_ids", "Wrapper2021", "TASK_CLASSES"]
