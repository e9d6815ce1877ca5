"""The four SAPIEN ManiSkill Challenge 2021 tasks, re-implemented on ManiSkill3.

Importing this package registers `OpenCabinetDoor-v0`, `OpenCabinetDrawer-v0`, `PushChair-v0` and
`MoveBucket-v0` with gymnasium (2021-format observations) and the raw ManiSkill3 envs as `MS1<Task>-v0`.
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

import gymnasium as gym

from .layout import TASK_ARMS, task_name

from .tasks import TASK_CLASSES
from .wrappers import MS1Wrapper

ENV_IDS = tuple(f"{t}-v0" for t in TASK_ARMS)


def make(env_id: str, obs_mode: str = "pointcloud", split: str = "train", objects: str = "procedural",
         reward_mode: str = "dense", **kwargs) -> MS1Wrapper:
    """Build a 2021-format env: numpy unbatched obs, 10-step success rule, 200-step episodes.

    kwargs go to the ManiSkill3 env (e.g. `render_mode="rgb_array"`, `model_ids=[...]`,
    `simplified_robot_visuals=False` for the full robot meshes).
    """
    if env_id not in ENV_IDS and env_id not in TASK_ARMS:
        raise ValueError(f"unknown env id {env_id!r}; available: {list(ENV_IDS)}")
    env_cls = TASK_CLASSES[task_name(env_id)]
    return MS1Wrapper(env_cls(obs_mode=obs_mode, split=split, objects=objects, reward_mode=reward_mode, **kwargs))


def _register_2021_ids() -> None:
    for env_id in ENV_IDS:
        gym.register(id=env_id, entry_point=make, kwargs={"env_id": env_id}, disable_env_checker=True,
                     order_enforce=False)
    # mani-skill ships a different OpenCabinetDrawer-v1 (Fetch); ours is the 2021 v0 on purpose.
    warnings.filterwarnings("ignore", message=r".*OpenCabinetDrawer-v0.* is out of date.*")


_register_2021_ids()

__all__ = ["ENV_IDS", "make", "MS1Wrapper", "TASK_CLASSES"]
