"""The job every backend runs: one (task, split, level) episode, with the env and policy kept warm between jobs.

The in-process loop (`--workers 0`), the supervised worker processes and the Ray actors all run
`EpisodeJobRunner.run`, so for the same levels they produce the same episodes.
"""
from __future__ import annotations

import traceback
from pathlib import Path
from typing import Optional

from .episodes import EpisodeResult, Watch, run_episode

Job = tuple  # (env_id, split, level)


class EpisodeJobRunner:
    """Runs jobs with one config; rebuilds the env only when the task, split or observation mode changes."""

    def __init__(self, config: dict):
        self.config = config
        self.env = None
        self.env_key = None
        self.policy = None
        self.policy_key = None

    def run(self, job: Job, watch: Optional[Watch] = None) -> dict:
        env_id, split, level = job
        try:
            env, policy = self._env_and_policy(env_id, split)
        except Exception as err:  # e.g. a user_solution that fails to import: recorded, the run goes on
            self.policy, self.policy_key = None, None  # the next episode tries the import again
            return EpisodeResult(env_id, split, level, error=f"{type(err).__name__}: {err}", error_kind="error",
                                 error_stage="setup", traceback=traceback.format_exc()).to_json()
        frames = [] if self.config.get("video") else None
        result = run_episode(env, policy, env_id, split, level, max_steps=self.config.get("max_steps"),
                             frames=frames, watch=watch)
        if frames:
            self._write_video(frames, env_id, split, level)
        return result.to_json()

    def drop(self) -> None:
        """Let go of the env and policy (a worker out of memory frees what it can before it reports)."""
        self.policy = self.policy_key = None
        self.env = self.env_key = None

    def close(self) -> None:
        if self.env is not None:
            self.env.close()
        self.drop()

    def _env_and_policy(self, env_id: str, split: str):
        import maniskill2021

        from . import load_policy

        cfg = self.config
        if self.policy_key != env_id:
            # the policy comes first: its obs_mode decides the env's observations, as in the 2021 evaluator
            solution_dir = Path(cfg["solution_dir"]) if cfg.get("solution_dir") else None
            self.policy = load_policy(cfg["policy"], env_id, solution_dir)
            self.policy_key = env_id
        obs_mode = getattr(self.policy, "obs_mode", None) or "pointcloud"
        key = (env_id, split, obs_mode)
        if self.env_key != key:
            previous, self.env, self.env_key = self.env, None, None
            if previous is not None:
                previous.close()
            try:
                # the 2021 leaderboard read only success: no dense reward is computed for nobody to read it
                self.env = maniskill2021.make(env_id, obs_mode=obs_mode, split=split, reward_mode="sparse",
                                              objects=cfg.get("objects", "procedural"),
                                              render_mode="rgb_array" if cfg.get("video") else None)
            finally:
                # the closed env is let go only now: released before the build, it takes the renderer's shared
                # resources with it, and the build pays ~7 s to make them again (measured: 0.7 s kept, 7.5 s not)
                del previous
            self.env_key = key
        return self.env, self.policy

    def _write_video(self, frames: list, env_id: str, split: str, level: int) -> None:
        import imageio

        out = Path(self.config["out"]) / "videos" / f"{env_id}_{split}_{level}.mp4"
        out.parent.mkdir(parents=True, exist_ok=True)
        imageio.mimsave(out, frames, fps=20)
