#!/usr/bin/env python
"""Where the milliseconds of one point-cloud env step go, per task.

    python benchmarks/step_profile.py [--steps 100] [--tasks ...] [--policy zero|hrm] [--level 1000] [--out results/bench]

Times, in one process, the parts of `Wrapper2021.step` by wrapping the methods that do them, on zero actions
(`--policy zero`) or along the HRM's own episode (`--policy hrm`: what an evaluation pays, contacts included;
the episode ends at its `done` or after `--steps`, and the policy's decision time is its own row):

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
| policy | the policy's `act` (`--policy hrm` only; not part of the step) |

Writes <out>/step_profile.md and .json (`--policy hrm`: step_profile_hrm.md and .json). Exclusive times: each
part's own time, what it calls that is timed separately is subtracted.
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
POLICIES = ("zero", "hrm")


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


def profile_task(env_id: str, n_steps: int, reward_mode: str = "sparse", policy_kind: str = "zero",
                 level: int = 1000) -> dict:
    """Mean ms per step of each part, the whole step, and (hrm) the policy's decision; `steps` taken."""
    import maniskill2021
    from maniskill2021.evaluation.policies import load_policy

    if policy_kind not in POLICIES:
        raise ValueError(f"unknown policy {policy_kind!r}; choose one of {POLICIES}")
    env = maniskill2021.make(env_id, obs_mode="pointcloud", reward_mode=reward_mode)
    policy = load_policy("hrm", env_id) if policy_kind == "hrm" else None
    if policy is not None:
        policy.reset()
    obs, _ = env.reset(seed=level)
    profile = Profile()
    instrument(env, profile)
    zero = np.zeros(env.action_space.shape, dtype=np.float32)
    total, decide, steps = 0.0, 0.0, 0
    for _ in range(n_steps):
        t = time.perf_counter()
        action = zero if policy is None else policy.act(obs)
        decide += time.perf_counter() - t
        t = time.perf_counter()
        with profile.region("wrapper"):
            obs, _, terminated, truncated, _ = env.step(action)
        total += time.perf_counter() - t
        steps += 1
        if policy is not None and (terminated or truncated):
            break
    env.close()
    ms = {part: 1000 * profile.totals.get(part, 0.0) / steps for part in PARTS}
    ms["step"] = 1000 * total / steps
    ms["policy"] = 1000 * decide / steps
    ms["steps"] = steps
    return ms


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=100)
    parser.add_argument("--tasks", nargs="*", default=list(env_ids()))
    parser.add_argument("--reward-mode", default="sparse",
                        help="sparse (default, as the evaluator makes its envs) or dense (what training envs pay)")
    parser.add_argument("--policy", default="zero", choices=POLICIES,
                        help="zero actions, or the HRM's own episode (ends at done or after --steps)")
    parser.add_argument("--level", type=int, default=1000)
    parser.add_argument("--out", type=Path, default=Path("results/bench"))
    args = parser.parse_args(argv)
    rows = {}
    for env_id in args.tasks:
        rows[env_id] = profile_task(env_id, args.steps, args.reward_mode, args.policy, args.level)
        print(f"done {env_id}", file=sys.stderr)
    lines = ["| part (ms per step) | " + " | ".join(rows) + " |", "|---|" + "---|" * len(rows)]
    shown = PARTS + ("step",) + (("policy", "steps") if args.policy == "hrm" else ())
    for part in shown:
        label = {"step": "**whole step**", "policy": "policy decision (not in the step)", "steps": "steps"}.get(part, part)
        fmt = "{:d}" if part == "steps" else "{:.2f}"
        lines.append(f"| {label} | " + " | ".join(fmt.format(rows[e][part]) for e in rows) + " |")
    what = (f"{args.steps} zero-action steps" if args.policy == "zero"
            else f"the HRM's episode (at most {args.steps} steps)")
    lines += ["", f"{what} per task from level {args.level}, one process, point-cloud observations, "
              f"{args.reward_mode} reward."]
    table = "\n".join(lines)
    print(table)
    args.out.mkdir(parents=True, exist_ok=True)
    stem = "step_profile" if args.policy == "zero" else f"step_profile_{args.policy}"
    (args.out / f"{stem}.md").write_text(table + "\n")
    (args.out / f"{stem}.json").write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
