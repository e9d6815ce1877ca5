"""A 2021-API view of one task, registered with old `gym` under the 2021 ids.

`gym.make(env_id, obs_mode="pointcloud")` returns an `Env2021`: 4-tuple `step` (done =
terminated or truncated), `reset(level=L)` returning the observation, `set_env_mode(obs_mode, reward_type)`,
gym spaces, `seed`, `close`. It builds the simulator only when it first needs it (reset, or reading
`observation_space`): the 2021 example builds one env per task just to read its action space.
"""
from __future__ import annotations

import gym
import gymnasium
import numpy as np

import maniskill2021
from spec2021 import MAX_EPISODE_STEPS, action_layout, env_ids

OBS_MODES = ("state", "pointcloud", "rgbd")
REWARD_TYPES = ("dense", "sparse")
DEFAULT_OBS_MODE = "state"  # the 2021 envs' default; the 2021 evaluator switched it with set_env_mode
LEVEL_RANGE = 2**32  # 2021 drew a random level from [0, 2**32) when reset() was given none


def check_modes(obs_mode: str, reward_type: str) -> None:
    if obs_mode not in OBS_MODES:
        raise ValueError(f"obs_mode must be one of {OBS_MODES}, got {obs_mode!r}")
    if reward_type not in REWARD_TYPES:
        raise ValueError(f"reward_type must be one of {REWARD_TYPES}, got {reward_type!r}")


def to_gym_space(space):
    """The old-gym twin of one of our gymnasium spaces (2021 entries check against `gym.spaces`)."""
    if isinstance(space, gymnasium.spaces.Dict):
        return gym.spaces.Dict({key: to_gym_space(sub) for key, sub in space.spaces.items()})
    if isinstance(space, gymnasium.spaces.Box):
        return gym.spaces.Box(low=space.low, high=space.high, dtype=space.dtype)
    if isinstance(space, gymnasium.spaces.MultiBinary):
        return gym.spaces.MultiBinary(space.n)
    raise TypeError(f"no old-gym equivalent for {type(space).__name__}")


class Env2021(gym.Env):
    """One 2021 task with the 2021 env API; the simulator is built on first use."""

    metadata = {"render_modes": []}

    def __init__(self, env_id: str, obs_mode: str = DEFAULT_OBS_MODE, reward_type: str = "dense",
                 split: str = "train", objects: str = "procedural", **make_kwargs):
        if env_id not in env_ids():
            raise ValueError(f"unknown 2021 env id {env_id!r}; available: {list(env_ids())}")
        check_modes(obs_mode, reward_type)
        self.env_id = env_id
        self._obs_mode, self._reward_type = obs_mode, reward_type
        self._make_kwargs = dict(split=split, objects=objects, **make_kwargs)
        self.action_space = gym.spaces.Box(-1.0, 1.0, shape=(action_layout(env_id).dim,), dtype=np.float32)
        self._max_episode_steps = MAX_EPISODE_STEPS  # 2021 entries read the TimeLimit's attribute
        self._env = None
        self._observation_space = None
        self._level_rng = np.random.RandomState()
        self._in_episode = False
        self.level = None

    @property
    def obs_mode(self) -> str:
        return self._obs_mode

    @property
    def reward_type(self) -> str:
        return self._reward_type

    @property
    def observation_space(self):
        if self._observation_space is None:
            self._observation_space = to_gym_space(self._simulator().observation_space)
        return self._observation_space

    def _simulator(self):
        if self._env is None:
            self._env = maniskill2021.make(self.env_id, obs_mode=self._obs_mode, reward_mode=self._reward_type,
                                           **self._make_kwargs)
        return self._env

    def set_env_mode(self, obs_mode: str | None = None, reward_type: str | None = None) -> None:
        """Switch the observation mode and/or reward type; the next `reset` builds the env in the new mode."""
        obs_mode = self._obs_mode if obs_mode is None else obs_mode
        reward_type = self._reward_type if reward_type is None else reward_type
        check_modes(obs_mode, reward_type)
        if (obs_mode, reward_type) != (self._obs_mode, self._reward_type):
            self.close()
            self._obs_mode, self._reward_type = obs_mode, reward_type
            self._observation_space = None

    def seed(self, seed=None):
        """Seeds the level drawn by a `reset()` without a level (gym 0.18 API)."""
        self._level_rng = np.random.RandomState(seed)
        return [seed]

    def reset(self, level: int | None = None):
        if level is None:
            level = int(self._level_rng.randint(LEVEL_RANGE, dtype=np.int64))
        obs, _ = self._simulator().reset(seed=int(level))
        self.level = int(level)
        self._in_episode = True
        return obs

    def step(self, action):
        if not self._in_episode:
            raise RuntimeError(f"{self.env_id}: call reset() before step() (also after set_env_mode changed the mode)")
        obs, reward, terminated, truncated, info = self._env.step(action)
        return obs, reward, bool(terminated or truncated), info

    def render(self, mode: str = "human"):
        raise NotImplementedError("rendering is not part of the 2021 API provided here: use obs_mode='rgbd'")

    def close(self):
        if self._env is not None:
            self._env.close()
        self._env = None
        self._in_episode = False


def make_2021_env(env_id: str, **kwargs) -> Env2021:
    return Env2021(env_id, **kwargs)


def register_2021_ids() -> None:
    """Register the 2021 ids of the task registry with old gym (idempotent). No env checker: it uses numpy names that numpy 2
    removed (np.bool8), and it expects gym 0.26's 5-tuple step, not the 2021 4-tuple."""
    for env_id in env_ids():
        if env_id not in gym.envs.registry:
            gym.register(id=env_id, entry_point=make_2021_env, kwargs={"env_id": env_id}, order_enforce=False,
                         disable_env_checker=True)
