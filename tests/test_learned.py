"""Learned-policy parts: sampler quotas and determinism, network shapes, loss, checkpoints and manifest
errors, and a tiny end-to-end training run (synthetic demos) whose loss goes down."""
import json
from pathlib import Path

import h5py
import numpy as np
import pytest
import torch

from submission.learned import sampler
from submission.learned.checkpoints import WeightsError, load_member, members_for, save_member
from submission.learned.ensemble import EnsemblePolicy
from submission.learned.networks import DTConfig, DTNet, ILConfig, ILNet, action_loss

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


def il_config(agent=38, action=13, masks=3, arms=1):
    return ILConfig(agent_dim=agent, action_dim=action, n_masks=masks, n_arms=arms, embed=16, width=32, layers=1, heads=2)


def batch(b=2, n=64, k=3, agent=38):
    return [torch.randn(b, n, 3), torch.rand(b, n, 3), torch.rand(b, n, k) > 0.5, torch.ones(b, n, dtype=torch.bool), torch.randn(b, agent)]


def test_network_shapes_and_range():
    net = ILNet(il_config())
    out = net(*batch())
    assert out.shape == (2, 13) and out.abs().max() <= 1
    dt = DTNet(DTConfig(il=il_config(), context=4), net)
    seq = [x[:, None].expand(-1, 3, *x.shape[1:]) for x in batch()]
    assert dt(*seq).shape == (2, 3, 13)
    dual = ILNet(il_config(68, 22, 2, 2))
    assert dual(*batch(k=2, agent=68)).shape == (2, 22)


def test_dt_on_cached_features_matches_the_full_window():
    torch.manual_seed(0)
    dt = DTNet(DTConfig(il=il_config(), context=4), ILNet(il_config())).eval()
    frames = [batch(b=1) for _ in range(4)]
    seq = [torch.stack([f[i][0] for f in frames])[None] for i in range(5)]
    with torch.no_grad():
        full = dt(*seq)
        cached = dt.from_features(torch.stack([dt.il.features(*f)[0] for f in frames])[None])
    assert torch.allclose(full, cached, atol=1e-6)
    # causality: the prediction for step 2 ignores step 3
    with torch.no_grad():
        assert torch.allclose(dt.from_features(torch.stack([dt.il.features(*f)[0] for f in frames[:3]])[None])[0, -1], full[0, 2], atol=1e-6)


def test_velocity_free_state_ignores_velocities_and_empty_parts_stay_finite():
    from spec2021 import AgentLayout

    torch.manual_seed(0)
    net = ILNet(ILConfig(**dict(il_config().to_dict(), state_velocities=False))).eval()
    x = batch()
    moved = [t.clone() for t in x]
    moved[4][:, AgentLayout(1).velocity_dims] += 5.0
    with torch.no_grad():
        assert torch.allclose(net(*x), net(*moved), atol=1e-6)
        x[2][:] = False  # no point in any mask: the part tokens pool nothing
        assert torch.isfinite(net(*x)).all()
    with_velocities = ILNet(il_config()).eval()
    x = batch()
    moved = [t.clone() for t in x]
    moved[4][:, AgentLayout(1).velocity_dims] += 5.0
    with torch.no_grad():
        assert not torch.allclose(with_velocities(*x), with_velocities(*moved))


def test_loss_is_l2_plus_beta_l1():
    pred, target = torch.tensor([[3.0, 4.0]]), torch.zeros(1, 2)
    assert action_loss(pred, target, beta=0.5).item() == pytest.approx(5.0 + 0.5 * 7.0)


def test_checkpoint_round_trip_and_manifest_errors(tmp_path):
    net = ILNet(il_config())
    entry = save_member(net, "il", il_config().to_dict(), "OpenCabinetDoor", tmp_path, "door_il.pt", {"val_loss": 0.1})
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
    entry = save_member(ILNet(il_config()), "il", il_config().to_dict(), "OpenCabinetDoor", tmp_path, "x.pt", {})
    entry["config"] = dict(entry["config"], width=64)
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


def test_tiny_training_run_lowers_the_loss_and_feeds_the_ensemble(tmp_path):
    from tools import train_dt, train_il

    data = tmp_path / "samples.h5"
    write_synthetic_demos(data)
    args = train_il.TrainILArgs(data=(data,), name="door_il.pt", out_dir=tmp_path / "w", run_dir=tmp_path / "run",
                                iters=60, batch=16, lr=3e-3, eval_every=20, embed=16, width=32, layers=1, heads=2, device="cpu")
    entry = train_il.train(args)
    history = [json.loads(l) for l in (tmp_path / "run" / "history.jsonl").read_text().splitlines()]
    assert history[-1]["train_loss"] < history[0]["train_loss"] * 0.9 or entry["val_loss"] < history[0]["val_loss"]
    assert (tmp_path / "run" / "loss.png").exists() and entry["dataset"]["samples"] == 72 and entry["sha256"]
    dt_args = train_dt.TrainDTArgs(data=(data,), il="door_il.pt", name="door_dt.pt", out_dir=tmp_path / "w",
                                   run_dir=tmp_path / "run_dt", context=3, iters=10, batch=4, eval_every=5, device="cpu")
    train_dt.train(dt_args)
    policy = EnsemblePolicy("OpenCabinetDoor-v0", weights_dir=tmp_path / "w")
    assert [e["kind"] for e, _ in policy.members] == ["il", "dt"]
    xyz, rgb, seg = cloud()
    obs = {"agent": np.zeros(38, np.float32), "pointcloud": {"xyz": xyz, "rgb": rgb, "seg": seg}}
    policy.reset()
    for _ in range(4):
        a = policy.act(obs)
    assert a.shape == (13,) and a.dtype == np.float32 and np.all(np.abs(a) <= 1)

    # a DAgger round: fine-tune the IL member on the demos plus a second file; the architecture is the member's
    more = tmp_path / "round1.h5"
    write_synthetic_demos(more)
    tuned = train_il.train(train_il.TrainILArgs(data=(data, more), init="door_il.pt", name="door_il_r1.pt",
                                                out_dir=tmp_path / "w", run_dir=tmp_path / "run_r1", iters=5,
                                                batch=16, eval_every=5, embed=64, width=128, device="cpu"))
    assert tuned["config"] == entry["config"] and tuned["init_from"] == "door_il.pt"
    assert tuned["dataset"]["samples"] == 144 and tuned["dataset"]["path"] == [str(data), str(more)]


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


def test_finger_lookahead_shifts_only_finger_labels_within_each_episode():
    from submission.learned import training as _training

    action = np.zeros((6, 3), np.float32)
    action[:, 2] = [1, 1, -1, 1, 1, -1]  # finger dim; two episodes of 3 steps, stored out of order below
    action[:, 0] = np.arange(6)
    episode = np.array([0, 0, 0, 1, 1, 1])
    t = np.array([0, 1, 2, 0, 1, 2])
    out = _training.lookahead_fingers(action, episode, t, [2], k=1)
    assert out[:, 2].tolist() == [1, -1, -1, 1, -1, -1]  # never borrows from the next episode
    assert np.array_equal(out[:, 0], action[:, 0])
    assert _training.lookahead_fingers(action, episode, t, [2], k=0) is action


def test_robot_frame_network_is_invariant_to_moving_the_whole_scene():
    from spec2021 import AgentLayout

    torch.manual_seed(0)
    layout = AgentLayout(1)
    net = ILNet(ILConfig(**dict(il_config().to_dict(), frame="robot", state_velocities=False))).eval()
    xyz, rgb, seg, valid, agent = batch()
    agent[:, layout.base_yaw] = torch.tensor([0.3, -2.0])

    def moved(theta, shift):
        c, s = np.cos(theta), np.sin(theta)
        rot = torch.tensor([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]], dtype=torch.float32)
        move = lambda p: p @ rot.T + torch.tensor([shift[0], shift[1], 0.0])
        a = agent.clone()
        a[:, layout.all_tips] = move(agent[:, layout.all_tips].reshape(2, -1, 3)).reshape(2, -1)
        base = torch.cat([agent[:, layout.base_xy], torch.zeros(2, 1)], -1)
        a[:, layout.base_xy] = move(base[:, None])[:, 0, :2]
        a[:, layout.base_yaw] = agent[:, layout.base_yaw] + theta
        return move(xyz), a

    with torch.no_grad():
        out = net(xyz, rgb, seg, valid, agent)
        xyz2, agent2 = moved(1.1, (2.0, -0.5))
        assert torch.allclose(out, net(xyz2, rgb, seg, valid, agent2), atol=1e-4)
    with pytest.raises(ValueError, match="unknown frame 'camera'"):
        ILNet(ILConfig(**dict(il_config().to_dict(), frame="camera")))


def test_residual_dt_starts_as_its_il_net():
    torch.manual_seed(0)
    il = ILNet(il_config()).eval()
    dt = DTNet(DTConfig(il=il_config(), context=4, residual_from_il=True), il).eval()
    frames = [batch(b=1) for _ in range(3)]
    seq = [torch.stack([f[i][0] for f in frames])[None] for i in range(5)]
    with torch.no_grad():
        assert torch.allclose(dt(*seq)[0], torch.cat([il(*f) for f in frames]), atol=1e-6)


def test_shipped_weights_act_as_recorded_for_every_task():
    """The committed weights/manifest.json: every task has IL and DT members, files match their sha256, each
    file is <= 20 MB and all <= 100 MB, and each kind of member and the ensemble take, on the fixed probe
    observations, the actions recorded when the weights were shipped (weights/probe_actions.json)."""
    from spec2021 import TASKS
    from submission.learned.checkpoints import WEIGHTS_DIR, read_manifest
    from submission.learned.probe import POLICIES, PROBE_FILE, probe_actions

    members = read_manifest(WEIGHTS_DIR)["members"]
    sizes = [(WEIGHTS_DIR / m["file"]).stat().st_size for m in members]
    assert max(sizes) <= 20e6 and sum(sizes) <= 100e6
    recorded = json.loads((WEIGHTS_DIR / PROBE_FILE).read_text())
    for task in TASKS:
        assert {m["kind"] for m in members if m["task"] == task and m.get("enabled", True)} == {"il", "dt"}, task
        for name, kinds in POLICIES.items():
            actions = np.array(probe_actions(task, kinds))
            assert np.all(np.abs(actions) <= 1)
            np.testing.assert_allclose(actions, recorded[task][name], atol=1e-5,
                                       err_msg=f"{task} {name}: shipped weights act differently than recorded")
