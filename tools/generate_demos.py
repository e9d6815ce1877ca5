#!/usr/bin/env python
"""Demonstrations for imitation learning, in two resumable stages.

1. Roll the HRM out on TRAIN objects only and keep the successful episodes in ManiSkill3's trajectory format:
   OUT/trajectories.h5 (traj_<i>/actions, env_states, agent, success, terminated, truncated) and
   OUT/trajectories.json (env_info, and per episode its reset kwargs: seed and model id, elapsed steps, info).
       python tools/generate_demos.py --env OpenCabinetDrawer-v0 --episodes 40 --out demos/OpenCabinetDrawer-v0
2. Render observations by replaying the recorded env states and store fixed-size point samples (the same
   sampler as inference: 1200 points, per-mask quotas) with the agent vector and the action:
       python tools/generate_demos.py --env OpenCabinetDrawer-v0 --convert --out demos/OpenCabinetDrawer-v0

Demo levels are 5000+i (the evaluator uses 1000+i and 2000+i). --workers N processes or --ray ADDRESS.
"""
from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import numpy as np

DEMO_LEVEL_BASE = 5000
_state: dict = {}


def rollout(job: tuple[str, int, str]) -> dict:
    """One HRM episode on a train object; returns its arrays (kept by the caller only if successful)."""
    env_id, level, policy_kind = job
    import maniskill2021
    from maniskill2021.evaluation import load_policy

    if _state.get("env_id") != env_id:
        _state["env"] = maniskill2021.make(env_id, obs_mode="pointcloud", split="train")
        _state["policy"] = load_policy(policy_kind, env_id)
        _state["env_id"] = env_id
    env, policy = _state["env"], _state["policy"]
    base = env.unwrapped
    policy.reset()
    obs, info = env.reset(seed=level)
    states, actions, agents, success = [base.get_state().numpy()[0]], [], [obs["agent"]], []
    done, terminated, truncated = False, False, False
    while not done:
        a = np.asarray(policy.act(obs), dtype=np.float32)
        obs, _, terminated, truncated, step_info = env.step(a)
        actions.append(a)
        states.append(base.get_state().numpy()[0])
        agents.append(obs["agent"])
        success.append(step_info["eval_info"]["success"])
        done = terminated or truncated
    return {"level": level, "model_id": info["model_id"], "actions": np.stack(actions), "env_states": np.stack(states),
            "agent": np.stack(agents), "success": np.array(success), "terminated": terminated, "truncated": truncated,
            "eval_info": step_info["eval_info"]}


def load_index(path: Path, env_id: str) -> dict:
    if path.exists():
        return json.loads(path.read_text())
    return {"env_info": {"env_id": env_id, "max_episode_steps": 200,
                         "env_kwargs": {"obs_mode": "pointcloud", "split": "train", "objects": "procedural"}},
            "episodes": [], "tried_levels": []}


def generate(args) -> None:
    import h5py
    from tqdm import tqdm

    args.out.mkdir(parents=True, exist_ok=True)
    index_path, h5_path = args.out / "trajectories.json", args.out / "trajectories.h5"
    index = load_index(index_path, args.env)
    tried = set(index["tried_levels"])
    levels = [DEMO_LEVEL_BASE + i for i in range(args.episodes) if DEMO_LEVEL_BASE + i not in tried]
    jobs = [(args.env, lv, args.policy) for lv in levels]
    if args.ray:
        from maniskill2021.evaluation.ray_backend import map_on_ray

        results = map_on_ray(args.ray, rollout, jobs, args.workers, ROOT)
    elif args.workers > 1:
        pool = mp.get_context("spawn").Pool(args.workers)
        results = pool.imap_unordered(rollout, jobs)
    else:
        results = map(rollout, jobs)
    with h5py.File(h5_path, "a") as h5:
        for r in tqdm(results, total=len(jobs), desc=f"demos {args.env}"):
            index["tried_levels"].append(r["level"])
            if bool(r["success"][-1]):
                i = len(index["episodes"])
                g = h5.create_group(f"traj_{i}")
                for key in ("actions", "env_states", "agent", "success"):
                    g.create_dataset(key, data=r[key], compression="gzip")
                g.create_dataset("terminated", data=np.array([r["terminated"]]))
                g.create_dataset("truncated", data=np.array([r["truncated"]]))
                index["episodes"].append({"episode_id": i, "episode_seed": r["level"], "control_mode": "ms1_2021",
                                          "reset_kwargs": {"seed": r["level"], "options": {"model_id": r["model_id"]}},
                                          "model_id": r["model_id"], "elapsed_steps": len(r["actions"]),
                                          "info": {k: bool(v) for k, v in r["eval_info"].items()}})
            h5.flush()
            index_path.write_text(json.dumps(index, indent=1))
    print(f"{len(index['episodes'])} successful of {len(index['tried_levels'])} tried; {h5_path}")


def convert(args) -> None:
    """Replay env states, render point clouds, sample 1200 points per step."""
    import h5py
    from tqdm import tqdm

    import maniskill2021
    from submission.learned.sampler import mask_names, sample_observation

    index = json.loads((args.out / "trajectories.json").read_text())
    env = maniskill2021.make(args.env, obs_mode="pointcloud", split="train")
    base = env.unwrapped
    cols = {k: [] for k in ("xyz", "rgb", "seg", "valid", "agent", "action", "episode", "t")}
    max_dev = 0.0
    with h5py.File(args.out / "trajectories.h5", "r") as h5:
        for ep in tqdm(index["episodes"], desc=f"replay {args.env}"):
            g = h5[f"traj_{ep['episode_id']}"]
            env.reset(**ep["reset_kwargs"])
            rng = np.random.RandomState(ep["episode_seed"])
            states, actions, agents = g["env_states"][()], g["actions"][()], g["agent"][()]
            for t in range(len(actions)):
                base.set_state(states[t][None])
                obs = base.get_obs()
                max_dev = max(max_dev, float(np.abs(obs["agent"] - agents[t]).max()))
                s = sample_observation(obs, args.env, rng)
                cols["xyz"].append(s["xyz"].astype(np.float16))
                cols["rgb"].append((s["rgb"] * 255).round().astype(np.uint8))
                for k in ("seg", "valid", "agent"):
                    cols[k].append(s[k])
                cols["action"].append(actions[t])
                cols["episode"].append(ep["episode_id"])
                cols["t"].append(t)
    out = args.out / "samples.h5"
    with h5py.File(out, "w") as f:
        for k, v in cols.items():
            f.create_dataset(k, data=np.stack(v) if v else np.zeros(0), compression="gzip" if k in ("xyz", "rgb", "seg") else None)
        f.attrs["env_id"] = args.env
        f.attrs["mask_names"] = json.dumps(mask_names(args.env))
    print(f"{len(cols['action'])} samples from {len(index['episodes'])} episodes -> {out}; "
          f"replayed agent vector vs recorded: max deviation {max_dev:.2e}")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--env", required=True)
    p.add_argument("--episodes", type=int, default=40, help="levels to try (demo levels 5000+i)")
    p.add_argument("--policy", default="hrm")
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--workers", type=int, default=1)
    p.add_argument("--ray", default=None, metavar="ADDRESS")
    p.add_argument("--convert", action="store_true", help="stage 2: replay states into point samples")
    args = p.parse_args(argv)
    convert(args) if args.convert else generate(args)
    return 0


if __name__ == "__main__":
    sys.exit(main())
