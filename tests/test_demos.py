"""Demo pipeline end to end on one short HRM episode: rollout -> trajectory files + point samples; replay gives the same samples."""
import argparse
import json
from pathlib import Path

import h5py
import numpy as np
import pytest

from submission.learned.sample_file import SAMPLE_KEYS
from tools import generate_demos

pytestmark = pytest.mark.slow  # episodes in the simulator or in subprocesses: `make test` only

ROOT = Path(__file__).resolve().parents[1]

ENV = "OpenCabinetDoor-v0"  # no dynamic actors: the case ManiSkill 3.0.1's own set_state cannot restore


def args(out: Path, convert: bool, **kw) -> argparse.Namespace:
    base = dict(env=ENV, episodes=1, policy="hrm", out=out, workers=1, ray=None, convert=convert, noise=0.0,
                level_base=generate_demos.DEMO_LEVEL_BASE, learner=None, beta=0.0, samples=True, object_draws=None,
                arm_dynamics="2021", target_styles=None, objects="procedural")
    return argparse.Namespace(**{**base, **kw})


def test_rollout_samples_equal_replay_samples_and_replay_resumes(tmp_path):
    generate_demos.generate(args(tmp_path, convert=False))
    index = json.loads((tmp_path / "trajectories.json").read_text())
    assert index["tried_levels"] == [generate_demos.DEMO_LEVEL_BASE]
    assert len(index["episodes"]) == 1, "the HRM should open this door"
    ep = index["episodes"][0]
    assert ep["reset_kwargs"]["seed"] == generate_demos.DEMO_LEVEL_BASE and ep["info"]["success"]
    with h5py.File(tmp_path / "trajectories.h5") as h5:
        g = h5["traj_0"]
        steps = len(g["actions"])
        assert g["env_states"].shape[0] == steps + 1 and g["success"][-1]
        labels = g["expert_actions"][()]
    samples = tmp_path / "samples.h5"
    with h5py.File(samples) as f:  # written by the rollout itself
        assert f["xyz"].shape == (steps, 1200, 3) and f["action"].shape == (steps, 13) and f.attrs["rows"] == steps
        assert f.attrs["arm_dynamics"] == "2021"  # the robot the demos came from, for the members trained on them
        during_rollout = {k: f[k][()] for k in SAMPLE_KEYS}
    np.testing.assert_array_equal(during_rollout["action"], labels)
    np.testing.assert_array_equal(during_rollout["t"], np.arange(steps))

    samples.rename(tmp_path / "rollout_samples.h5")
    generate_demos.convert(args(tmp_path, convert=True))
    with h5py.File(samples) as f:
        assert f.attrs["max_agent_deviation"] < 0.1  # replayed states reproduce the recorded agent vector
        replayed = {k: f[k][()] for k in SAMPLE_KEYS}
    for k in ("valid", "action", "episode", "t"):  # the same rows, with the same labels
        np.testing.assert_array_equal(replayed[k], during_rollout[k], err_msg=k)
    # A state restore reproduces poses to ~1e-4 m (agent vector), so a few of the 1 mm quantized points round
    # the other way (measured: 7e-5 of the coordinates, by one quantum) and a rare pixel changes colour. A rare
    # pixel on a part's outline also changes mask, and the per-mask quotas then draw other points in that step:
    # measured on version 3's default door, 3 of 147 steps.
    xyz_diff = np.abs(replayed["xyz"].astype(np.float32) - during_rollout["xyz"].astype(np.float32))
    redrawn = (xyz_diff > 1.5e-3).reshape(len(xyz_diff), -1).any(axis=1)
    assert redrawn.mean() <= 0.05, f"{redrawn.sum()} of {len(redrawn)} steps drew other points"
    same = ~redrawn
    assert (xyz_diff[same] > 0).mean() < 1e-3
    assert (replayed["seg"][same] != during_rollout["seg"][same]).mean() < 1e-3
    assert (replayed["rgb"][same] != during_rollout["rgb"][same]).mean() < 1e-3
    assert np.abs(replayed["agent"] - during_rollout["agent"]).max() < 1e-3

    # a run that stopped mid-episode leaves uncommitted rows: the next run drops them, and skips done episodes
    with h5py.File(samples, "a") as f:
        for k in SAMPLE_KEYS:
            f[k].resize(f[k].shape[0] + 5, axis=0)
    generate_demos.convert(args(tmp_path, convert=True))
    with h5py.File(samples) as f:
        assert all(f[k].shape[0] == steps for k in SAMPLE_KEYS)
        assert json.loads(f.attrs["converted_episodes"]) == [0]


def test_dagger_round_keeps_learner_episodes_with_expert_labels(tmp_path):
    """The shipped members drive (beta 0.5), the HRM labels; the episode is kept whatever its outcome."""
    generate_demos.generate(args(tmp_path, convert=False, learner=ROOT / "weights", beta=0.5, level_base=7000))
    index = json.loads((tmp_path / "trajectories.json").read_text())
    assert index["tried_levels"] == [7000] and len(index["episodes"]) == 1
    assert index["learner"] == str(ROOT / "weights") and index["beta"] == 0.5
    with h5py.File(tmp_path / "trajectories.h5") as h5:
        executed, labels = h5["traj_0/actions"][()], h5["traj_0/expert_actions"][()]
    driven_by_learner = np.abs(executed - labels).max(axis=1) > 1e-6
    assert 0.2 < driven_by_learner.mean() < 0.8  # about half the steps are the learner's
    # resuming a round with another mixing rate would mix two data distributions in one file
    with pytest.raises(SystemExit, match="--beta"):
        generate_demos.generate(args(tmp_path, convert=False, learner=ROOT / "weights", beta=0.3, level_base=7000))


def test_demo_levels_never_overlap_evaluation_levels():
    generate_demos.check_levels(5000, 50)
    generate_demos.check_levels(900, 100)
    for base, n in ((1000, 1), (2999, 5), (950, 51)):
        with pytest.raises(SystemExit, match="overlap the evaluation levels"):
            generate_demos.check_levels(base, n)
    for base, n, name in ((6000, 1, "validation"), (5990, 20, "validation"), (8990, 20, "reserved")):
        with pytest.raises(SystemExit, match=name):
            generate_demos.check_levels(base, n)


def test_demo_objects_and_robot_are_recorded_and_a_resume_must_keep_them(tmp_path):
    assert generate_demos.demo_draws(None) is None and generate_demos.demo_draws("30-299") == [30, 300]
    for bad in ("300-310", "0-700"):  # validation and reserved draws never become demos
        with pytest.raises(SystemExit, match="train split draws|reserved"):
            generate_demos.demo_draws(bad)
    index = generate_demos.load_index(tmp_path / "trajectories.json", ENV, "procedural-v3")
    assert generate_demos.index_world(index) == (None, "mani_skill3", "procedural-v3")
    del index["objects"]  # a folder from before the robot and the object set were recorded
    assert generate_demos.index_world(index) == (None, "mani_skill3", "procedural-v1")
    index.update(tried_levels=[generate_demos.DEMO_LEVEL_BASE], object_draws=[30, 60], arm_dynamics="2021",
                 objects="procedural-v3")
    (tmp_path / "trajectories.json").write_text(json.dumps(index))
    assert generate_demos.index_world(index) == ((30, 60), "2021", "procedural-v3")
    for other in (dict(object_draws=None), dict(object_draws="30-59", arm_dynamics="mani_skill3"),
                  dict(object_draws="30-59", objects="procedural-v2")):
        with pytest.raises(SystemExit, match="resume with the same values"):
            generate_demos.generate(args(tmp_path, convert=False, **other))


def test_results_finishing_in_any_order_are_written_in_level_order():
    levels = [5003, 5001, 5002, 5007]
    finished = [{"level": lv} for lv in (5002, 5007, 5003, 5001)]  # as two workers might hand them back
    assert [r["level"] for r in generate_demos.in_job_order(iter(finished), levels, lambda r: r["level"])] == levels
    lost = generate_demos.in_job_order(iter(finished[:3]), levels, lambda r: r["level"])
    assert next(lost) == {"level": 5003}
    with pytest.raises(RuntimeError, match="no result for job 5001"):
        list(lost)


def test_levels_whose_target_has_another_handle_style_are_tried_but_not_rolled_out(tmp_path):
    # knobs are held out of the door's train split, so no door demo level has a knob target
    generate_demos.generate(args(tmp_path, convert=False, episodes=2, target_styles="knob"))
    index = json.loads((tmp_path / "trajectories.json").read_text())
    assert index["tried_levels"] == index["skipped_levels"] == [5000, 5001] and index["episodes"] == []
    assert index["target_styles"] == ["knob"]
    with pytest.raises(SystemExit, match="resume with the same value"):
        generate_demos.generate(args(tmp_path, convert=False, episodes=3, target_styles="bar_h"))
    assert generate_demos.checked_target_styles(ENV, " knob,bar_h ") == ["bar_h", "knob"]
    with pytest.raises(SystemExit, match="unknown handle style"):
        generate_demos.checked_target_styles(ENV, "doorknob")
    with pytest.raises(SystemExit, match="have none"):
        generate_demos.checked_target_styles("PushChair-v0", "knob")


def test_a_demo_set_is_the_same_to_the_bit_whatever_the_number_of_workers(tmp_path):
    # one worker runs both levels in one env, two workers one each: a set (and so the members trained on it)
    # must not depend on which worker ran what, or in what order they finished
    one, two = tmp_path / "one", tmp_path / "two"
    generate_demos.generate(args(one, convert=False, episodes=2))
    generate_demos.generate(args(two, convert=False, episodes=2, workers=2))
    index_one, index_two = (json.loads((d / "trajectories.json").read_text()) for d in (one, two))
    assert index_one["episodes"] == index_two["episodes"] and len(index_one["episodes"]) == 2
    for name in ("trajectories.h5", "samples.h5"):
        with h5py.File(one / name) as a, h5py.File(two / name) as b:
            datasets = dataset_names(a)
            assert datasets and datasets == dataset_names(b)
            for key in datasets:
                np.testing.assert_array_equal(a[key][()], b[key][()], err_msg=f"{name}:{key}")


def dataset_names(h5) -> list[str]:
    names = []
    h5.visititems(lambda key, item: names.append(key) if isinstance(item, h5py.Dataset) else None)
    return sorted(names)
