#!/usr/bin/env python
"""Where the milliseconds of one point-cloud env step go, per task.

    python benchmarks/step_profile.py [--steps 100] [--tasks ...] [--out results/bench]

Times, in one process, the parts of `Wrapper2021.step` on zero actions, by wrapping the methods that do them:

| part | what is timed |
|---|---|
| physics | the simulator's substeps (`scene.step`, 25 per control step at 500 Hz), the controller's per-substep work included |
| render | `scene.update_render` and the three cameras' `take_picture` |
| readback | `get_picture` of the Color and PositionSegmentation textures |
| points | building the fused 2021 cloud from the textures (`fuse_pointcloud`), masks excluded |
| masks | the task's mask function (`_point_masks`) |
| evaluate | the task's success flags (`evaluate`) |
| reward | the reward the env was made with: `compute_sparse_reward` as in the evaluator's envs (`--reward-mode dense`: the dense one) |
| rest of ManiSkill step | everything else inside the ManiSkill3 env's `step` (action handling, info, bookkeeping) |
| wrapper | `Wrapper2021` itself: action checks, the 2021 info and success latching |

Writes <out>/step_profile.md and .json. Exclusive times: each part's own time, what it calls that is timed
separately is subtracted.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from collections import defaultdict
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from spec2021 import env_ids

PARTS = ("physics", "render", "readback", "points", "masks", "evaluate", "reward", "rest of ManiSkill step", "wrapper")


class Profile:
    """Exclusive wall time per label over one step; `timed` regions may nest."""

    def __init__(self):
        self.totals: dict[str, float] = defaultdict(float)
        self._stack: list[list] = []

    @contextmanager
    def region(self, label: str):
        frame = [label, time.perf_counter(), 0.0]  # label, start, time of timed children
        self._stack.append(frame)
        try:
            yield
        finally:
            elapsed = time.perf_counter() - frame[1]
            self._stack.pop()
            self.totals[label] += elapsed - frame[2]
            if self._stack:
                self._stack[-1][2] += elapsed

    def wrap(self, owner, name: str, label: str) -> None:
        original = getattr(owner, name)

        def timed(*args, **kwargs):
            with self.region(label):
                return original(*args, **kwargs)

        setattr(owner, name, timed)


class TimedCamera:
    """A render camera whose take_picture / get_picture are timed (the C++ component's methods are read-only)."""

    def __init__(self, camera, profile: Profile):
        self._camera, self._profile = camera, profile

    def take_picture(self):
        with self._profile.region("render"):
            return self._camera.take_picture()

    def get_picture(self, name: str):
        with self._profile.region("readback"):
            return self._camera.get_picture(name)

    def __getattr__(self, name):
        return getattr(self._camera, name)


def instrument(env, profile: Profile) -> None:
    import maniskill2021.tasks.base as base_module
    import maniskill2021.tasks.pointcloud as pointcloud

    unwrapped = env.unwrapped
    profile.wrap(unwrapped.scene, "step", "physics")
    profile.wrap(unwrapped.scene, "update_render", "render")
    unwrapped._cameras = [TimedCamera(cam, profile) for cam in unwrapped._cameras]
    profile.wrap(unwrapped, "_point_masks", "masks")
    profile.wrap(unwrapped, "evaluate", "evaluate")
    profile.wrap(unwrapped, "compute_dense_reward", "reward")
    profile.wrap(unwrapped, "compute_sparse_reward", "reward")
    # fuse_pointcloud is looked up in base's namespace at call time
    fuse = pointcloud.fuse_pointcloud

    def timed_fuse(*args, **kwargs):
        with profile.region("points"):
            return fuse(*args, **kwargs)

    base_module.fuse_pointcloud = timed_fuse
    inner_step = unwrapped.step

    def timed_inner(*args, **kwargs):
        with profile.region("rest of ManiSkill step"):
            return inner_step(*args, **kwargs)

    unwrapped.step = timed_inner  # the wrapper calls its env's step through the instance


def profile_task(env_id: str, n_steps: int, reward_mode: str = "sparse") -> dict:
    import maniskill2021

    env = maniskill2021.make(env_id, obs_mode="pointcloud", reward_mode=reward_mode)
    env.reset(seed=1000)
    profile = Profile()
    instrument(env, profile)
    action = np.zeros(env.action_space.shape, dtype=np.float32)
    total = 0.0
    for _ in range(n_steps):
        t = time.perf_counter()
        with profile.region("wrapper"):
            env.step(action)
        total += time.perf_counter() - t
    env.close()
    ms = {part: 1000 * profile.totals.get(part, 0.0) / n_steps for part in PARTS}
    ms["step"] = 1000 * total / n_steps
    return ms


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=100)
    parser.add_argument("--tasks", nargs="*", default=list(env_ids()))
    parser.add_argument("--reward-mode", default="sparse",
                        help="sparse (default, as the evaluator makes its envs) or dense (what training envs pay)")
    parser.add_argument("--out", type=Path, default=Path("results/bench"))
    args = parser.parse_args(argv)
    rows = {}
    for env_id in args.tasks:
        rows[env_id] = profile_task(env_id, args.steps, args.reward_mode)
        print(f"done {env_id}", file=sys.stderr)
    lines = ["| part (ms per step) | " + " | ".join(rows) + " |", "|---|" + "---|" * len(rows)]
    for part in PARTS + ("step",):
        label = "**whole step**" if part == "step" else part
        lines.append(f"| {label} | " + " | ".join(f"{rows[e][part]:.2f}" for e in rows) + " |")
    lines += ["", f"{args.steps} zero-action steps per task from level 1000, one process, point-cloud observations, "
              f"{args.reward_mode} reward."]
    table = "\n".join(lines)
    print(table)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "step_profile.md").write_text(table + "\n")
    (args.out / "step_profile.json").write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
