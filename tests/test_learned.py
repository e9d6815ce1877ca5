"""Learned-policy parts around the networks: sampler quotas and determinism, checkpoints and manifest errors, sample
files, and the shipped weights acting as recorded (the networks and trainer: test_chunk_policy.py)."""
import json
from pathlib import Path

import h5py
import numpy as np
import pytest
import torch

from spec2021 import agent_layout, task_spec
from submission.learned import sampler
from submission.learned.checkpoints import WeightsError, members_for, save_member
from submission.learned.chunked import ChunkConfig, ChunkILNet
from submission.learned.members import load_member

ROOT = Path(__file__).resolve().parents[1]

torch.set_num_threads(1)


def cloud(n=5000, seed=0, k=3):
    rng = np.random.RandomState(seed)
    xyz = rng.rand(n, 3).astype(np.float32)
    xyz[: n // 2, 2] = 0.0  # floor
    seg = np.zeros((n, k), bool)
    seg[-1500:, k - 1] = True  # robot (the last mask of every task)
    if k == 3:
        seg[n // 2 : n // 2 + 30, 0] = True  # a small handle inside...
        seg[n // 2 : n // 2 + 900, 1] = True  # ...its link
    return xyz, rng.rand(n, 3).astype(np.float32), seg


def test_quotas_follow_the_maniskill_learn_rule():
    q = sampler.mask_quotas(np.array([30, 900, 1500]))
    assert q[0] == 30 and q.sum() <= 800 and q[1] > 50 and q[2] > q[1]
    assert sampler.mask_quotas(np.array([10, 0, 20])).tolist() == [10, 0, 20]


def test_sampler_drops_floor_fills_and_pads_deterministically():
    xyz, rgb, seg = cloud()
    a = sampler.sample_points(xyz, rgb, seg, "OpenCabinetDoor", np.random.RandomState(1))
    b = sampler.sample_points(xyz, rgb, seg, "OpenCabinetDoor", np.random.RandomState(1))
    assert all(np.array_equal(a[k], b[k]) for k in a)
    above = xyz[:, 2] > sampler.GROUND_Z
    expected = sampler.mask_quotas(seg[above].sum(0)).sum() + (~seg[above].any(1)).sum()
    assert a["xyz"].shape == (1200, 3) and a["seg"].shape == (1200, 3) and a["valid"].sum() == min(1200, expected)
    # every handle point is drawn for its own mask; some come again with the link (as in ManiSkill-Learn)
    assert (a["xyz"][a["valid"], 2] > 0).all() and a["seg"][:, 0].sum() >= 30
    few = sampler.sample_points(xyz[:2600], rgb[:2600], seg[:2600], "OpenCabinetDoor", np.random.RandomState(0))
    assert few["valid"].sum() == 130 and not few["xyz"][~few["valid"]].any()


def test_color_masks_for_the_mobile_tasks():
    xyz, rgb, seg = cloud(k=1)
    rgb[:] = 0.5
    rgb[:100] = (1.0, 0.0, 0.0)
    xyz[:100, 2] = 0.05
    s = sampler.sample_points(xyz, rgb, seg, "PushChair-v0", np.random.RandomState(0))
    assert sampler.mask_names("PushChair-v0") == ("robot", "red_target") and s["seg"][:, 1].sum() == sampler.mask_quotas([1500, 100])[1]


def reference_sample(xyz, rgb, seg, task, rng):
    """The sampler's rule written plainly: drop the floor, add the colour markers, per-mask quotas then the points
    in no mask, each drawn by one permutation of its candidates in that order."""
    keep = xyz[:, 2] > sampler.GROUND_Z
    xyz, rgb, seg = xyz[keep], rgb[keep], np.asarray(seg, bool)[keep]
    markers = [m.mask(rgb) & ~seg.any(1) for m in task_spec(task).colour_markers]
    seg = np.concatenate([seg] + [m[:, None] for m in markers], 1)
    chosen = [rng.permutation(np.flatnonzero(seg[:, i]))[:q] for i, q in enumerate(sampler.mask_quotas(seg.sum(0)))]
    chosen.append(rng.permutation(np.flatnonzero(~seg.any(1)))[:max(1200 - sum(map(len, chosen)), 0)])
    idx = np.concatenate(chosen)[:1200].astype(np.int64)
    return xyz[idx], rgb[idx], seg[idx]


@pytest.mark.parametrize("task, k, size", [("OpenCabinetDoor", 3, 6000), ("OpenCabinetDoor", 3, 900), ("PushChair", 1, 6000),
                                           ("MoveBucket", 2, 6000)])
def test_the_sampler_draws_the_points_its_rule_says_from_the_same_random_stream(task, k, size):
    """Demo rows and inference depend on the exact points: a faster sampler must draw the same ones."""
    xyz, rgb, seg = cloud(n=size, k=k)
    rgb[::7] = (1.0, 0.0, 0.0)  # the chair's red target colour; the bucket's cyan ball below
    rgb[3::11] = (0.0, 1.0, 1.0)
    for seed in range(3):
        got = sampler.sample_points(xyz, rgb, seg, task, np.random.RandomState(seed))
        want_xyz, want_rgb, want_seg = reference_sample(xyz, rgb, seg, task, np.random.RandomState(seed))
        n = len(want_xyz)
        assert got["valid"].sum() == n and not got["valid"][n:].any()
        np.testing.assert_array_equal(got["xyz"][:n], want_xyz)
        np.testing.assert_array_equal(got["rgb"][:n], want_rgb)
        np.testing.assert_array_equal(got["seg"][:n], want_seg)


DOOR = "OpenCabinetDoor-v0"


def small_config() -> ChunkConfig:
    return ChunkConfig(DOOR, agent_layout(DOOR).dim, 3, 1, n_frames=2, chunk=4, point_widths=(8, 16), feature=16)


def batch(b=2, n=64, k=3, agent=38):
    return [torch.randn(b, n, 3), torch.rand(b, n, 3), torch.rand(b, n, k) > 0.5, torch.ones(b, n, dtype=torch.bool),
            torch.randn(b, agent), torch.eye(4).repeat(b, 2, 1, 1)]


def test_checkpoint_round_trip_and_manifest_errors(tmp_path):
    net = ChunkILNet(small_config())
    for p in net.parameters():  # the output layers start at zero: give them weights so the round trip can fail
        torch.nn.init.normal_(p, std=0.2)
    entry = save_member(net, "il", small_config().to_dict(), "OpenCabinetDoor", tmp_path, "door_il.pt", {"val_loss": 0.1})
    loaded = load_member(entry, "OpenCabinetDoor", tmp_path)
    x = batch()
    assert torch.allclose(net.eval()(*x), loaded(*x))
    assert [m["file"] for m in members_for("OpenCabinetDoor-v0", tmp_path)] == ["door_il.pt"]
    with pytest.raises(WeightsError, match="door_il.pt.*for task 'OpenCabinetDoor', not 'PushChair'"):
        load_member(entry, "PushChair", tmp_path)
    (tmp_path / "door_il.pt").write_bytes(b"corrupt")
    with pytest.raises(WeightsError, match="door_il.pt: sha256"):
        load_member(entry, "OpenCabinetDoor", tmp_path)
    bad = dict(entry, sha256=__import__("hashlib").sha256(b"corrupt").hexdigest())
    with pytest.raises(WeightsError, match="door_il.pt does not load"):
        load_member(bad, "OpenCabinetDoor", tmp_path)
    (tmp_path / "door_il.pt").unlink()
    with pytest.raises(WeightsError, match="door_il.pt listed in the manifest is missing"):
        load_member(entry, "OpenCabinetDoor", tmp_path)
    with pytest.raises(WeightsError, match="no weights manifest"):
        members_for("OpenCabinetDoor", tmp_path / "nowhere")
    (tmp_path / "manifest.json").write_text("{not json")
    with pytest.raises(WeightsError, match="not valid JSON"):
        members_for("OpenCabinetDoor", tmp_path)


def test_wrong_shape_checkpoint_names_the_file(tmp_path):
    entry = save_member(ChunkILNet(small_config()), "il", small_config().to_dict(), "OpenCabinetDoor", tmp_path, "x.pt", {})
    entry["config"] = dict(entry["config"], feature=32)
    with pytest.raises(WeightsError, match="x.pt does not load"):
        load_member(entry, "OpenCabinetDoor", tmp_path)


def write_synthetic_demos(path: Path, episodes=6, steps=12, seed=0):
    """Demos whose action is a simple function of the agent vector, so a few iterations can learn it."""
    rng = np.random.RandomState(seed)
    m = episodes * steps
    agent = rng.randn(m, 38).astype(np.float32)
    action = np.tanh(agent[:, :13] * 0.8).astype(np.float32)
    with h5py.File(path, "w") as f:
        f["xyz"] = rng.rand(m, 1200, 3).astype(np.float16)
        f["rgb"] = rng.randint(0, 255, (m, 1200, 3)).astype(np.uint8)
        f["seg"] = rng.rand(m, 1200, 3) > 0.8
        f["valid"] = np.ones((m, 1200), bool)
        f["agent"], f["action"] = agent, action
        f["episode"] = np.repeat(np.arange(episodes), steps).astype(np.int32)
        f["t"] = np.tile(np.arange(steps), episodes).astype(np.int32)
        f.attrs["env_id"] = "OpenCabinetDoor-v0"
        f.attrs["mask_names"] = json.dumps(["handle", "target_link", "robot"])


def test_samples_from_several_files_keep_episodes_apart(tmp_path):
    from submission.learned import training as _training

    a, b = tmp_path / "a.h5", tmp_path / "b.h5"
    write_synthetic_demos(a)
    write_synthetic_demos(b)
    one, both = _training.load_samples(a), _training.load_samples([a, b])
    assert len(both) == 2 * len(one)
    assert len(np.unique(both.arrays["episode"])) == 2 * len(np.unique(one.arrays["episode"]))
    assert both.digest != one.digest and _training.load_samples(a).digest == one.digest
    with h5py.File(b, "a") as f:
        f.attrs["env_id"] = "OpenCabinetDrawer-v0"
    with pytest.raises(ValueError, match="different tasks"):
        _training.load_samples([a, b])
    # a door member may learn from drawer demos (the same observations and actions), never from PushChair's
    mixed = _training.load_samples([a, b], as_task="OpenCabinetDoor")
    assert mixed.env_id == "OpenCabinetDoor-v0" and len(mixed) == len(both)
    assert _training.load_samples([a, b], as_task="OpenCabinetDrawer-v0").env_id == "OpenCabinetDrawer-v0"
    with h5py.File(b, "a") as f:
        f.attrs["env_id"] = "PushChair-v0"
    with pytest.raises(ValueError, match=r"observations or actions differ from OpenCabinetDoor.*PushChair-v0"):
        _training.load_samples([a, b], as_task="OpenCabinetDoor")


def test_shipped_weights_act_as_recorded_for_every_task():
    """The committed weights/manifest.json: every task ships IL or DT members (as its recipe chose), files
    match their sha256, each file is <= 20 MB and all <= 100 MB, and each kind of member a task ships and the
    ensemble take, on the fixed probe observations, the actions recorded when the weights were shipped
    (weights/probe_actions.json), which hold no kind the task does not ship."""
    from spec2021 import TASKS
    from submission.learned.checkpoints import WEIGHTS_DIR, read_manifest
    from submission.learned.probe import PROBE_FILE, probe_actions, probed_policies

    members = read_manifest(WEIGHTS_DIR)["members"]
    sizes = [(WEIGHTS_DIR / m["file"]).stat().st_size for m in members]
    assert max(sizes) <= 20e6 and sum(sizes) <= 100e6
    recorded = json.loads((WEIGHTS_DIR / PROBE_FILE).read_text())
    for task in TASKS:
        shipped = {m["kind"] for m in members if m["task"] == task and m.get("enabled", True)}
        assert shipped and shipped <= {"il", "dt"}, task
        probed = {name: kinds for name, kinds in probed_policies().items() if kinds is None or set(kinds) <= shipped}
        assert set(recorded[task]) == set(probed), task
        for name, kinds in probed.items():
            actions = np.array(probe_actions(task, kinds))
            assert np.all(np.abs(actions) <= 1)
            np.testing.assert_allclose(actions, recorded[task][name], atol=1e-5,
                                       err_msg=f"{task} {name}: shipped weights act differently than recorded")
