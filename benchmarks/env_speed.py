#!/usr/bin/env python
"""Env speed per task: ms per step (state and pointcloud), reset ms, RSS; the bare 3-camera render cost; the
ratio of a point-cloud step to the floor the simulator sets; seconds per evaluated episode.

    python benchmarks/env_speed.py [--steps 100] [--resets 5] [--tasks ...] [--out results/bench]

The "bare render" row renders the same three 400x160 cameras (minimal shader, the same two textures read
back) in a scene holding only the ground, in this same process. The floor of a point-cloud step is the same
env's state-mode step (physics and task logic) plus that bare render; "pc / floor" is the point-cloud step over
it, per task, all measured on one machine in one run. "s / episode" is one HRM episode (level 1000, point
clouds, `UserPolicy` included) timed end to end.
"""
from __future__ import annotations

import argparse
import json
import resource
import sys
import time
from pathlib import Path

import numpy as np

from spec2021 import env_ids


def rss_mb() -> float:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def bare_render_ms(n_frames: int) -> list[float]:
    """Three 2021 cameras over an otherwise empty scene: only the ground box and the same 2021 lights."""
    import sapien

    from maniskill2021.tasks import base as B

    sapien.render.set_camera_shader_dir("minimal")
    sapien.render.set_picture_format("Color", "r8g8b8a8unorm")
    sapien.render.set_picture_format("PositionSegmentation", "r16g16b16a16sint")
    scene = sapien.Scene()
    B.add_2021_lights(scene)
    builder = scene.create_actor_builder()
    builder.add_box_visual(sapien.Pose([0, 0, -1]), B.GROUND_VISUAL_HALF_SIZE, material=sapien.render.RenderMaterial(base_color=B.GROUND_COLOR))
    builder.build_static()
    mount = scene.create_actor_builder().build_kinematic()
    mount.set_pose(sapien.Pose([-1.7, 0.8, 0]))
    cams = []
    for q in B.CAMERA_QUATERNIONS:
        cam = sapien.render.RenderCameraComponent(B.CAMERA_WIDTH, B.CAMERA_HEIGHT)
        cam.set_fovy(B.CAMERA_FOVY, True)
        cam.near, cam.far = B.CAMERA_NEAR, B.CAMERA_FAR
        cam.local_pose = sapien.Pose([0, 0, 1.5], q)
        mount.add_component(cam)
        cams.append(cam)
    times = []
    for _ in range(n_frames):
        t = time.perf_counter()
        scene.update_render()
        for cam in cams:
            cam.take_picture()
        for cam in cams:
            cam.get_picture("Color"), cam.get_picture("PositionSegmentation")
        times.append((time.perf_counter() - t) * 1000)
    return times


def step_times(env, n_steps: int, seed: int) -> list[float]:
    rng = np.random.RandomState(seed)
    env.reset(seed=seed)
    times = []
    for _ in range(n_steps):
        a = rng.uniform(-1, 1, env.action_space.shape).astype(np.float32)
        t = time.perf_counter()
        _, _, term, trunc, _ = env.step(a)
        times.append((time.perf_counter() - t) * 1000)
        if term or trunc:
            env.reset(seed=seed + 1)
    return times


def reset_times(env, n: int) -> tuple[list[float], list[float]]:
    """Resets on the same model (no rebuild) and on a different model each time (scene rebuilt)."""
    same, switch = [], []
    base = env.unwrapped
    first = base.model_ids[0]
    for i in range(n):
        t = time.perf_counter()
        env.reset(seed=i, options={"model_id": first})
        same.append((time.perf_counter() - t) * 1000)
    for i in range(n):
        mid = base.model_ids[(i + 1) % len(base.model_ids)]
        t = time.perf_counter()
        env.reset(seed=i, options={"model_id": mid})
        switch.append((time.perf_counter() - t) * 1000)
    return same, switch


def episode_seconds(env_id: str) -> float:
    """Wall time of one evaluated HRM episode (the evaluator's episode runner, level 1000, train objects)."""
    import maniskill2021
    from maniskill2021.evaluation import load_policy
    from maniskill2021.evaluation.episodes import run_episode

    policy = load_policy("hrm", env_id)
    env = maniskill2021.make(env_id, obs_mode="pointcloud", reward_mode="sparse")
    t = time.perf_counter()
    run_episode(env, policy, env_id, "train", 1000)
    seconds = time.perf_counter() - t
    env.close()
    return seconds


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=100)
    parser.add_argument("--resets", type=int, default=5)
    parser.add_argument("--tasks", nargs="*", default=list(env_ids()))
    parser.add_argument("--reward-mode", default="sparse",
                        help="the envs' reward (default: sparse, as the evaluator makes them: 2021 read only success)")
    parser.add_argument("--full-robot-visuals", action="store_true", help="render the original robot meshes")
    parser.add_argument("--no-episodes", dest="episodes", action="store_false", help="skip the timed HRM episode per task")
    parser.add_argument("--out", type=Path, default=Path("results/bench"))
    args = parser.parse_args(argv)

    import maniskill2021

    rows = []
    bare = bare_render_ms(args.steps)
    rows.append({"config": "bare render, 3 cams, empty scene", "median_ms": np.median(bare), "p90_ms": np.percentile(bare, 90)})
    for env_id in args.tasks:
        for mode in ("state", "pointcloud"):
            env = maniskill2021.make(env_id, obs_mode=mode, reward_mode=args.reward_mode,
                                     simplified_robot_visuals=not args.full_robot_visuals)
            st = step_times(env, args.steps, seed=0)
            same, switch = reset_times(env, args.resets)
            rows.append({"config": f"{env_id} {mode}", "median_ms": np.median(st), "p90_ms": np.percentile(st, 90),
                         "reset_ms": np.median(same), "reset_new_model_ms": np.median(switch), "rss_mb": rss_mb()})
            env.close()
            print(f"done {env_id} {mode}", file=sys.stderr)
        state, pc = rows[-2]["median_ms"], rows[-1]["median_ms"]
        rows[-1]["pc_over_floor"] = pc / (state + rows[0]["median_ms"])
        if args.episodes:
            rows[-1]["s_per_episode"] = episode_seconds(env_id)
    pc = [r["median_ms"] for r in rows if r["config"].endswith("pointcloud")]
    ratio = max(pc) / rows[0]["median_ms"]

    header = "| config | step ms median | step ms p90 | reset ms | reset (new model) ms | RSS MB | pc / floor | s / episode |"
    lines = [header, "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        fmt = lambda k, d=1, r=r: f"{r[k]:.{d}f}" if k in r else "-"
        lines.append(f"| {r['config']} | {fmt('median_ms')} | {fmt('p90_ms')} | {fmt('reset_ms')} | {fmt('reset_new_model_ms')} "
                     f"| {fmt('rss_mb')} | {fmt('pc_over_floor', 2)} | {fmt('s_per_episode')} |")
    lines.append("")
    lines.append(f"pc / floor = point-cloud step / (state step + bare render), per task; slowest pointcloud step / bare "
                 f"render = {ratio:.2f}x; {args.steps} steps per row, random actions, {args.reward_mode} reward, robot visuals "
                 f"{'full' if args.full_robot_visuals else 'simplified'}")
    table = "\n".join(lines)
    print(table)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "env_speed.md").write_text(table + "\n")
    (args.out / "env_speed.json").write_text(json.dumps({"rows": rows, "ratio": ratio}, indent=1, default=float))
    return 0


if __name__ == "__main__":
    sys.exit(main())
