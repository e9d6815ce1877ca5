#!/usr/bin/env python
"""Env speed per task: ms per step (state and pointcloud), reset ms, RSS; the bare 3-camera render cost; the
ratio of a point-cloud step to the floor the simulator sets; seconds per evaluated episode.

    python benchmarks/env_speed.py [--steps 100] [--resets 5] [--tasks ...] [--out results/bench]

The "bare render" renders the same three 400x160 cameras (minimal shader, the same two textures read back) in a
scene holding only the ground, in this same process. The floor of a point-cloud step is the same env's
state-mode step (physics and task logic) plus that bare render; "pc / floor" is the point-cloud step over it.
The three are measured interleaved, one step of each in turn with the same random action for both envs, so
that a machine whose speed drifts (a shared 2-core VM does, by 2x within an hour) slows all three alike: the
ratio is taken over all steps, and its spread over blocks of `BLOCK` steps is shown beside it. "s / episode"
is one HRM episode (level 1000, point clouds, `UserPolicy` included) timed end to end.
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


BLOCK = 20  # steps per block of the ratio's spread


def bare_cameras():
    """Three 2021 cameras over an otherwise empty scene: only the ground box and the same 2021 lights; returns a
    function that renders and reads back one frame of all three and returns its milliseconds."""
    import sapien

    from maniskill2021.tasks import base as B

    sapien.render.set_camera_shader_dir("minimal")
    sapien.render.set_picture_format("Color", "r8g8b8a8unorm")
    sapien.render.set_picture_format("PositionSegmentation", "r16g16b16a16sint")
    # the render device ManiSkill's envs use here: one process may hold render systems on one device only
    scene = sapien.Scene([sapien.physx.PhysxCpuSystem(), sapien.render.RenderSystem(sapien.Device("cpu"))])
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

    def frame_ms() -> float:
        t = time.perf_counter()
        scene.update_render()
        for cam in cams:
            cam.take_picture()
        for cam in cams:
            cam.get_picture("Color"), cam.get_picture("PositionSegmentation")
        return (time.perf_counter() - t) * 1000

    frame_ms()  # the first frame compiles pipelines
    return frame_ms


def timed_step(env, action, seed: int) -> float:
    t = time.perf_counter()
    _, _, term, trunc, _ = env.step(action)
    ms = (time.perf_counter() - t) * 1000
    if term or trunc:
        env.reset(seed=seed)
    return ms


def interleaved_step_times(state_env, pc_env, bare_frame, n_steps: int, seed: int) -> dict[str, np.ndarray]:
    """One state step, one point-cloud step (the same action) and one bare frame in turn, `n_steps` times."""
    rng = np.random.RandomState(seed)
    state_env.reset(seed=seed)
    pc_env.reset(seed=seed)
    times = {"state": [], "pointcloud": [], "bare": []}
    for _ in range(n_steps):
        a = rng.uniform(-1, 1, state_env.action_space.shape).astype(np.float32)
        times["state"].append(timed_step(state_env, a, seed + 1))
        times["pointcloud"].append(timed_step(pc_env, a, seed + 1))
        times["bare"].append(bare_frame())
    return {k: np.asarray(v) for k, v in times.items()}


def pc_over_floor(times: dict[str, np.ndarray]) -> float:
    return float(np.median(times["pointcloud"]) / (np.median(times["state"]) + np.median(times["bare"])))


def block_ratios(times: dict[str, np.ndarray], block: int = BLOCK) -> list[float]:
    n = len(times["state"]) // block
    return [pc_over_floor({k: v[i * block:(i + 1) * block] for k, v in times.items()}) for i in range(n)]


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

    rows, bare_all = [], []
    bare_frame = bare_cameras()
    for env_id in args.tasks:
        envs = {mode: maniskill2021.make(env_id, obs_mode=mode, reward_mode=args.reward_mode,
                                         simplified_robot_visuals=not args.full_robot_visuals)
                for mode in ("state", "pointcloud")}
        times = interleaved_step_times(envs["state"], envs["pointcloud"], bare_frame, args.steps, seed=0)
        bare_all.extend(times["bare"])
        for mode, env in envs.items():
            same, switch = reset_times(env, args.resets)
            rows.append({"config": f"{env_id} {mode}", "median_ms": np.median(times[mode]), "p90_ms": np.percentile(times[mode], 90),
                         "reset_ms": np.median(same), "reset_new_model_ms": np.median(switch), "rss_mb": rss_mb()})
            env.close()
        blocks = block_ratios(times)
        rows[-1]["bare_ms"] = float(np.median(times["bare"]))
        rows[-1]["pc_over_floor"] = pc_over_floor(times)
        rows[-1]["pc_over_floor_blocks"] = (min(blocks), max(blocks)) if blocks else None
        print(f"done {env_id}", file=sys.stderr)
        if args.episodes:
            rows[-1]["s_per_episode"] = episode_seconds(env_id)
    rows.insert(0, {"config": "bare render, 3 cams, empty scene", "median_ms": np.median(bare_all), "p90_ms": np.percentile(bare_all, 90)})
    pc = [r["median_ms"] for r in rows if r["config"].endswith("pointcloud")]
    ratio = max(pc) / rows[0]["median_ms"]

    header = ("| config | step ms median | step ms p90 | reset ms | reset (new model) ms | RSS MB | bare render ms "
              f"| pc / floor | pc / floor per {BLOCK} steps | s / episode |")
    lines = [header, "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        fmt = lambda k, d=1, r=r: f"{r[k]:.{d}f}" if k in r else "-"
        spread = r.get("pc_over_floor_blocks")
        spread = f"{spread[0]:.2f}-{spread[1]:.2f}" if spread else "-"
        lines.append(f"| {r['config']} | {fmt('median_ms')} | {fmt('p90_ms')} | {fmt('reset_ms')} | {fmt('reset_new_model_ms')} "
                     f"| {fmt('rss_mb')} | {fmt('bare_ms')} | {fmt('pc_over_floor', 2)} | {spread} | {fmt('s_per_episode')} |")
    lines.append("")
    lines.append(f"pc / floor = point-cloud step / (state step + bare render), medians over the task's {args.steps} interleaved "
                 f"steps (state step, point-cloud step, bare frame in turn); slowest pointcloud step / bare render = {ratio:.2f}x; "
                 f"random actions, {args.reward_mode} reward, robot visuals {'full' if args.full_robot_visuals else 'simplified'}")
    table = "\n".join(lines)
    print(table)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "env_speed.md").write_text(table + "\n")
    (args.out / "env_speed.json").write_text(json.dumps({"rows": rows, "ratio": ratio}, indent=1, default=float))
    return 0


if __name__ == "__main__":
    sys.exit(main())
