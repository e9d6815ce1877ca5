#!/usr/bin/env python
r"""Demonstrations for imitation learning, in two resumable stages.

1. Roll the HRM out on TRAIN objects only and keep the successful episodes in ManiSkill3's trajectory format:
   OUT/trajectories.h5 (traj_<i>/actions, env_states, agent, success, terminated, truncated) and
   OUT/trajectories.json (env_info, and per episode its reset kwargs: seed and model id, elapsed steps, info).
   The rollout renders every observation anyway, so it also stores the fixed-size point samples of each kept
   episode (the same sampler as inference: 1200 points, per-mask quotas) with the agent vector and the label
   in OUT/samples.h5: one demo costs one rendered episode.
       python tools/generate_demos.py --env ENV_ID --episodes 40 --out demos/ENV_ID
2. Optional: re-render the samples by replaying the recorded env states (e.g. for trajectories recorded with
   --no-samples, or after the sampler changed); gives the rows of stage 1 for the same episode, the same points
   to a millimetre, except in the rare step where a pixel on a part's outline changes mask in the restored state
   and the per-mask quotas draw other points (measured: 3 of 147 steps of one door):
       python tools/generate_demos.py --env ENV_ID --convert --out demos/ENV_ID

Demo levels are 5000+i by default; evaluator (1000-2999), validation (6000-6999) and reserved (9000+) levels are
refused. --object-draws FIRST-LAST draws the objects from more of the train split's generator schedule.
--workers N processes or --ray ADDRESS, in both stages; both resume where a run stopped.

With --ray on a multi-node cluster, stage 2 workers read OUT/trajectories.h5: OUT must be on storage every node sees.

DAgger (Ross et al. 2011) rounds: with --learner WEIGHTS_DIR the folder's learned policy (the ensemble of the task's
members, fed every step) drives (each step the HRM's action is executed instead with probability --beta) while the
HRM, run alongside on the same observations, labels every step; all episodes are kept, up to the step where the HRM
itself gives up. Use fresh levels per round:
       python tools/generate_demos.py --env ENV_ID --learner weights --beta 0.3 --level-base 7000 \
           --episodes 20 --out demos/ENV_ID-dagger1
Note: learner rollouts interact with the environment, so DAgger-trained weights are outside the 2021 "no
interaction" track (plain HRM demos are within it: they stand in for the demonstrations the organisers gave).
A recipe's demo set may be such a round ("learner", "beta"); two rounds with this HRM did not help (docs/experiments/).
"""
from __future__ import annotations

import json
import multiprocessing as mp
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]

DEMO_LEVEL_BASE = 5000
_state: dict = {}


def rollout(job: tuple) -> dict:
    """One episode on a train object; returns its arrays. The HRM drives (plain demos: kept by the caller only if
    successful) or, with a learner (DAgger), shadows it and labels every step (kept whatever the outcome).

    With noise > 0 the executed action is the expert's plus Gaussian noise (DART, Laskey et al. 2017) while the
    expert's own action is kept as the label: the demos then show how the expert recovers from the small
    deviations a learned policy makes, instead of only the expert's own narrow path.
    """
    env_id, level, policy_kind, noise, learner_dir, beta, with_samples, world, target_styles = job
    from maniskill2021.evaluation import load_policy
    from spec2021 import action_layout

    if _state.get("env_key") != (env_id, world):
        _state["env"] = demo_env(env_id, world)
        _state["policy"] = load_policy(policy_kind, env_id)
        _state["env_key"] = (env_id, world)
    if _state.get("learner_key") != (env_id, learner_dir):  # a worker may serve runs with and without a learner
        _state["learner"] = load_learner(env_id, learner_dir)
        _state["learner_key"] = (env_id, learner_dir)
    env, policy, learner = _state["env"], _state["policy"], _state["learner"]
    base = env.unwrapped
    policy.reset()
    if learner is not None:
        learner.reset()
    obs, info = env.reset(seed=level)
    style = base.target_handle_style if target_styles else None
    if target_styles and style not in target_styles:
        return {"level": level, "model_id": info["model_id"], "actions": np.zeros((0, 0), np.float32),
                "skipped_style": style}
    states, actions, labels, agents, success = [base.get_state().numpy()[0]], [], [], [obs["agent"]], []
    done, terminated, truncated = False, False, False
    noise_rng = np.random.RandomState(level)
    # Finger commands are position targets held at +-1: noise there loosens grasps instead of teaching recovery.
    layout = action_layout(env_id)
    noisy = np.ones(layout.dim, dtype=np.float32)
    noisy[layout.finger_dims] = 0.0
    mix_rng = np.random.RandomState(level + 1)
    expert_gave_up = False
    from submission.learned.sample_file import EpisodeSampler

    sampler = EpisodeSampler(env_id, level) if with_samples else None
    while not done:
        label = np.asarray(policy.act(obs), dtype=np.float32)
        if learner is not None and policy.status.get("failure"):
            expert_gave_up = True  # its labels from here on are "stand still", not a correction
            break
        if sampler is not None:
            sampler.add(obs, label)
        # the learner sees every step, also those the HRM drives: its history (a DT's) and its temporal ensemble
        # assume consecutive steps
        learned = None if learner is None else np.asarray(learner.act(obs), dtype=np.float32)
        if learned is not None and mix_rng.rand() >= beta:
            a = learned
        elif noise > 0:
            a = np.clip(label + noisy * noise_rng.normal(0, noise, label.shape), -1, 1).astype(np.float32)
        else:
            a = label
        obs, _, terminated, truncated, step_info = env.step(a)
        actions.append(a)
        labels.append(label)
        states.append(base.get_state().numpy()[0])
        agents.append(obs["agent"])
        success.append(step_info["eval_info"]["success"])
        done = terminated or truncated
    # reshape, not stack: an expert that gives up at once leaves zero steps
    return {"level": level, "model_id": info["model_id"], "actions": np.asarray(actions, np.float32).reshape(-1, layout.dim),
            "expert_actions": np.asarray(labels, np.float32).reshape(-1, layout.dim),
            "env_states": np.stack(states),
            "agent": np.stack(agents), "success": np.array(success), "terminated": terminated, "truncated": truncated,
            "eval_info": step_info["eval_info"] if actions else {}, "expert_gave_up": expert_gave_up,
            "samples": sampler.arrays() if sampler is not None else None}


def demo_env(env_id: str, world: tuple):
    """The demo env of world (draws, arm_dynamics, objects): the train split's models of that object source, or the
    train split's generator draws [start, stop); the robot of that arm dynamics."""
    import maniskill2021
    from maniskill2021.objects import procedural, splits_version

    draws, arm_dynamics, objects = world
    models = None if draws is None else procedural.draw_model_ids(env_id, "train", *draws, splits_version(objects))
    # no demo reads a reward: none is computed (the dense one cost PushChair 3 of its 22 ms per step here)
    return maniskill2021.make(env_id, obs_mode="pointcloud", split="train", objects=objects, model_ids=models,
                              arm_dynamics=arm_dynamics, reward_mode="sparse")


# The object set demo folders made before the index recorded one were drawn from (the default set then).
OBJECTS_BEFORE_RECORDED = "procedural-v1"


def index_world(index: dict) -> tuple:
    """(draws, arm_dynamics, objects) a demo folder's index was made with; folders from before these keys: (None, the
    robot without joint friction, version 1's objects)."""
    from submission.friction import FRICTIONLESS_ROBOT

    draws = index.get("object_draws")
    return (tuple(draws) if draws else None, index.get("arm_dynamics", FRICTIONLESS_ROBOT),
            index.get("objects", OBJECTS_BEFORE_RECORDED))


def load_learner(env_id: str, learner_dir):
    """A weights folder's learned policy, the ensemble of the task's members, as the DAgger learner (None: the expert
    drives): what that folder would ship."""
    if learner_dir is None:
        return None
    from submission.learned.ensemble import EnsemblePolicy

    return EnsemblePolicy(env_id, weights_dir=Path(learner_dir))


def map_jobs(fn, jobs: list, args):
    """fn over jobs on the backend both stages share: Ray (--ray), worker processes (--workers N) or in-process;
    results come as they finish (in_job_order puts them back in order)."""
    if args.ray:
        from maniskill2021.evaluation.ray_backend import map_on_ray

        return map_on_ray(args.ray, fn, jobs, args.workers, ROOT)
    if args.workers > 1:
        return mp.get_context("spawn").Pool(args.workers).imap_unordered(fn, jobs)
    return map(fn, jobs)


def in_job_order(results, order: list, key_of):
    """Results that arrive as their jobs finish (worker processes, Ray), yielded in `order` (of `key_of(result)`):
    episode ids and sample rows are then written in level order whichever worker finished first, so a demo set,
    and the members trained on it, do not depend on the number of workers. Results held back for an earlier job
    are lost if the run stops; the resumed run makes them again."""
    waiting, position = {}, 0
    for result in results:
        waiting[key_of(result)] = result
        while position < len(order) and order[position] in waiting:
            yield waiting.pop(order[position])
            position += 1
    if position < len(order):
        raise RuntimeError(f"no result for job {order[position]!r} ({len(waiting)} later results held back)")


def check_levels(level_base: int, episodes: int) -> None:
    """Demo levels must not be evaluation or validation levels: a policy trained on the levels it is scored or
    chosen on would be scored on its training data."""
    from maniskill2021.levels import demo_level_conflict

    conflict = demo_level_conflict(level_base, episodes)
    if conflict:
        raise SystemExit(conflict)


def demo_draws(text: str | None) -> list[int] | None:
    """--object-draws as [start, stop) of the train split's generator schedule, checked for demos' use."""
    if text is None:
        return None
    from maniskill2021.objects import procedural

    try:
        return list(procedural.checked_draw_range(text, ["train"], "demos"))
    except ValueError as err:
        raise SystemExit(str(err)) from None


def checked_target_styles(env_id: str, text: str | None) -> list[str] | None:
    """--target-styles as a sorted list of handle styles, for tasks whose target has a handle (the cabinets)."""
    if not text:
        return None
    from maniskill2021.objects.handles import HANDLE_STYLES
    from spec2021 import task_spec

    styles = sorted({style.strip() for style in text.split(",") if style.strip()})
    unknown = [style for style in styles if style not in HANDLE_STYLES]
    if unknown:
        raise SystemExit(f"--target-styles: unknown handle style(s) {unknown}; known: {', '.join(HANDLE_STYLES)}")
    if "handle" not in task_spec(env_id).masks:
        raise SystemExit(f"--target-styles selects targets by their handle; {env_id}'s have none")
    return styles


def load_index(path: Path, env_id: str, objects: str) -> dict:
    if path.exists():
        return json.loads(path.read_text())
    return {"env_info": {"env_id": env_id, "max_episode_steps": 200,
                         "env_kwargs": {"obs_mode": "pointcloud", "split": "train", "objects": objects}},
            "episodes": [], "tried_levels": [], "objects": objects}


def generate(args) -> None:
    import h5py
    from tqdm import tqdm

    from maniskill2021.robots import CONTROL_MODE

    check_levels(args.level_base, args.episodes)
    args.out.mkdir(parents=True, exist_ok=True)
    index_path, h5_path = args.out / "trajectories.json", args.out / "trajectories.h5"
    from maniskill2021.objects import resolved_source

    objects = resolved_source(args.objects)
    index = load_index(index_path, args.env, objects)
    tried = set(index["tried_levels"])
    levels = [args.level_base + i for i in range(args.episodes) if args.level_base + i not in tried]
    learner = None if args.learner is None else str(args.learner)
    target_styles = checked_target_styles(args.env, args.target_styles)
    for key, value in (("noise", args.noise), ("learner", learner), ("beta", args.beta if learner else None),
                       ("target_styles", target_styles)):
        if index.get(key, value) != value:
            raise SystemExit(f"{index_path} was made with --{key} {index[key]}; resume with the same value")
        index[key] = value
    draws = demo_draws(args.object_draws)
    world = index_world({"object_draws": draws, "arm_dynamics": args.arm_dynamics, "objects": objects})
    if index["tried_levels"] and index_world(index) != world:
        made = index_world(index)
        raise SystemExit(f"{index_path} was made with --object-draws {made[0]} --arm-dynamics {made[1]} --objects "
                         f"{made[2]}; resume with the same values")
    index["object_draws"], index["arm_dynamics"], index["objects"] = draws, args.arm_dynamics, objects
    index["env_info"]["env_kwargs"]["arm_dynamics"] = args.arm_dynamics  # what a replay needs to make the same env
    if draws:
        from maniskill2021.objects import procedural, splits_version

        index["env_info"]["env_kwargs"]["model_ids"] = procedural.draw_model_ids(args.env, "train", *draws,
                                                                                 splits_version(objects))
    jobs = [(args.env, lv, args.policy, args.noise, learner, args.beta, args.samples, world, target_styles)
            for lv in levels]
    results = in_job_order(map_jobs(rollout, jobs, args), levels, lambda r: r["level"])
    samples = open_sample_file(args.out / "samples.h5", args.env, world[1]) if args.samples else None
    start = time.perf_counter()
    with h5py.File(h5_path, "a") as h5:
        for r in tqdm(results, total=len(jobs), desc=f"demos {args.env}"):
            index["tried_levels"].append(r["level"])
            if "skipped_style" in r:  # tried, but its target's handle is of another style: not rolled out
                index.setdefault("skipped_levels", []).append(r["level"])
            if len(r["actions"]) and (learner is not None or bool(r["success"][-1])):
                i = len(index["episodes"])
                if f"traj_{i}" in h5:  # written by a run that stopped before its index was saved
                    del h5[f"traj_{i}"]
                g = h5.create_group(f"traj_{i}")
                for key in ("actions", "expert_actions", "env_states", "agent", "success"):
                    g.create_dataset(key, data=r[key], compression="gzip")
                g.create_dataset("terminated", data=np.array([r["terminated"]]))
                g.create_dataset("truncated", data=np.array([r["truncated"]]))
                index["episodes"].append({"episode_id": i, "episode_seed": r["level"], "control_mode": CONTROL_MODE,
                                          "reset_kwargs": {"seed": r["level"], "options": {"model_id": r["model_id"]}},
                                          "model_id": r["model_id"], "elapsed_steps": len(r["actions"]),
                                          "info": {k: bool(v) for k, v in r["eval_info"].items()},
                                          "expert_gave_up": r["expert_gave_up"]})
                h5.flush()
                if samples is not None:  # after the trajectory, so a sample row never lacks its trajectory
                    samples.add(i, {**r["samples"], "episode": np.full(len(r["actions"]), i, np.int32)})
            h5.flush()
            index_path.write_text(json.dumps(index, indent=1))
    if samples is not None:
        samples.close()
    seconds = time.perf_counter() - start
    kept = "kept" if learner else "successful"
    per_try = f"; {seconds / len(jobs):.1f} s per tried episode over {args.workers} worker(s)" if jobs else ""
    skipped = f" ({len(index['skipped_levels'])} skipped: target handle style)" if index.get("skipped_levels") else ""
    print(f"{len(index['episodes'])} {kept} of {len(index['tried_levels'])} tried{skipped}; {h5_path}{per_try}")


def open_sample_file(path: Path, env_id: str, arm_dynamics: str):
    """OUT/samples.h5 to append to (submission/learned/sample_file.py has its layout)."""
    from submission.learned.sample_file import SampleFile

    try:
        return SampleFile(path, env_id, arm_dynamics)
    except ValueError as err:  # demos of another robot in it
        raise SystemExit(str(err)) from None


def replay(job: tuple) -> dict:
    """Render one recorded episode by setting its env states; returns its point samples (one row per step)."""
    env_id, out, ep, world = job
    import h5py

    if _state.get("replay_env_key") != (env_id, world):
        _state["replay_env"] = demo_env(env_id, world)
        _state["replay_env_key"] = (env_id, world)
    env = _state["replay_env"]
    base = env.unwrapped
    with h5py.File(out / "trajectories.h5", "r") as h5:
        g = h5[f"traj_{ep['episode_id']}"]
        # the label is the expert's action; it differs from the executed one in noisy (DART) demos
        states, agents = g["env_states"][()], g["agent"][()]
        actions = g["expert_actions"][()] if "expert_actions" in g else g["actions"][()]
    env.reset(**ep["reset_kwargs"])
    from submission.learned.sample_file import EpisodeSampler

    sampler = EpisodeSampler(env_id, ep["episode_seed"])  # the sample of an episode does not depend on the worker
    max_dev = 0.0
    for t in range(len(actions)):
        base.set_flat_state(states[t])
        obs = base.get_obs()
        max_dev = max(max_dev, float(np.abs(obs["agent"] - agents[t]).max()))
        sampler.add(obs, actions[t])
    return {"episode_id": ep["episode_id"], "max_dev": max_dev, "arrays": sampler.arrays(ep["episode_id"])}


def convert(args) -> None:
    """Replay env states, render point clouds, sample 1200 points per step; resumable per episode."""
    from tqdm import tqdm

    index = json.loads((args.out / "trajectories.json").read_text())
    world = index_world(index)
    out = open_sample_file(args.out / "samples.h5", args.env, world[1])
    try:
        todo = [ep for ep in index["episodes"] if ep["episode_id"] not in out.done]
        jobs = [(args.env, args.out, ep, world) for ep in todo]
        replayed = in_job_order(map_jobs(replay, jobs, args), [ep["episode_id"] for ep in todo], lambda r: r["episode_id"])
        for r in tqdm(replayed, total=len(jobs), desc=f"replay {args.env}"):
            out.add(r["episode_id"], r["arrays"], r["max_dev"])
        n, done, max_dev = out.rows, len(out.done), float(out.f.attrs.get("max_agent_deviation", 0.0))
    finally:
        out.close()
    print(f"{n} samples from {done} episodes -> {args.out / 'samples.h5'}; replayed agent vector vs recorded: max deviation {max_dev:.2e}")


def main(argv=None) -> int:
    from maniskill2021 import cli
    from maniskill2021.objects import SOURCES
    from maniskill2021.robots.agents import ARM_DYNAMICS, DEFAULT_ARM_DYNAMICS

    p = cli.parser(__doc__)
    cli.add_env_argument(p)
    p.add_argument("--episodes", type=int, default=40, help="levels to try (demo levels 5000+i; default: %(default)s)")
    p.add_argument("--policy", default="hrm", help="the expert that acts and labels, a policy of the kit's entry")
    p.add_argument("--out", type=Path, required=True, help="the demo set's folder")
    p.add_argument("--noise", type=float, default=0.0,
                   help="std of Gaussian noise added to the executed action; the label stays the expert's (DART)")
    p.add_argument("--level-base", type=int, default=DEMO_LEVEL_BASE,
                   help="first level; give each DAgger round its own (the evaluator uses 1000+ and 2000+)")
    p.add_argument("--learner", type=Path, default=None, metavar="WEIGHTS_DIR",
                   help="DAgger: the ensemble of the task's members in this folder drives, the HRM labels")
    p.add_argument("--beta", type=float, default=0.0,
                   help="DAgger: probability per step that the HRM's action is executed instead of the learner's")
    p.add_argument("--object-draws", default=None, metavar="FIRST-LAST",
                   help="demos on generator draws FIRST..LAST of the train split's schedule (train variations only; "
                        "0-299) instead of the split's own 30 models")
    p.add_argument("--objects", default="procedural", choices=SOURCES,
                   help="the object source whose train split the demos use (default: %(default)s, the default set)")
    p.add_argument("--arm-dynamics", default=DEFAULT_ARM_DYNAMICS, choices=ARM_DYNAMICS,
                   help="the robot the demos are made on (mani_skill3: the robot without the 2021 masses and joint "
                        "friction, that older members were trained on)")
    p.add_argument("--target-styles", default=None, metavar="STYLE[,STYLE]",
                   help="cabinet tasks: keep only levels whose target handle has one of these styles (the others "
                        "count as tried, not rolled out); models that do not record their handle styles never match")
    p.add_argument("--workers", type=int, default=1, help="processes that roll out levels at once")
    p.add_argument("--ray", default=None, metavar="ADDRESS",
                   help="roll out as Ray tasks: 'local' starts a local cluster, else a cluster address")
    p.add_argument("--no-samples", dest="samples", action="store_false",
                   help="stage 1 records trajectories only (no point samples in OUT/samples.h5)")
    p.add_argument("--convert", action="store_true", help="stage 2: replay states into point samples")
    args = p.parse_args(argv)
    convert(args) if args.convert else generate(args)
    return 0


if __name__ == "__main__":
    sys.exit(main())
