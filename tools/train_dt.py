#!/usr/bin/env python
"""Train the Decision Transformer on demo windows, starting from a trained IL checkpoint.

    python tools/train_dt.py --data demos/OpenCabinetDrawer-v0/samples.h5 --il drawer_il_s0.pt \
        --name drawer_dt_s0.pt --context 8 --iters 1500
"""
from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch

from submission.learned.training import (
    device_of,
    fit,
    load_il_member,
    load_samples,
    save_curve,
    split_episodes,
    subsample_points,
    write_history,
)

ROOT = Path(__file__).resolve().parents[1]


@dataclass
class TrainDTArgs:
    data: tuple[Path, ...]
    """samples.h5 files of one task from generate_demos.py --convert (the demos, plus any DAgger rounds)"""
    il: str
    """file name of the IL member in --out-dir to start from"""
    name: str = "dt.pt"
    out_dir: Path = Path("weights")
    run_dir: Path = Path("runs/dt")
    context: int = 8
    residual_from_il: bool = True
    """start as exactly the IL policy; the history adds a learned correction (see DTConfig)"""
    iters: int = 1500
    batch: int = 8
    lr: float = 1e-4
    beta: float = 0.5
    val_fraction: float = 0.1
    finger_lookahead: int = 0
    """label the finger dims with the command this many steps ahead (see _training.lookahead_fingers)"""
    train_points: int = 1200
    """points per sample seen in training (a random subset; inference uses all 1200)"""
    eval_every: int = 100
    seed: int = 0
    device: str = "auto"


def windows(episode: np.ndarray, t: np.ndarray, idx: np.ndarray, k: int) -> np.ndarray:
    """(W, k) index windows of consecutive steps of one episode, ending at every sample in idx with t >= k-1."""
    out = []
    pos = {(int(e), int(s)): i for i, (e, s) in enumerate(zip(episode, t))}
    for i in idx:
        e, s = int(episode[i]), int(t[i])
        if s >= k - 1 and all((e, s - j) in pos for j in range(k)):
            out.append([pos[(e, s - j)] for j in reversed(range(k))])
    return np.asarray(out, dtype=np.int64).reshape(-1, k)


def train(args: TrainDTArgs) -> dict:
    from submission.learned.checkpoints import save_member
    from submission.learned.networks import DTConfig, DTNet, ILConfig, action_loss

    torch.manual_seed(args.seed)
    data = load_samples(args.data, args.finger_lookahead)
    il_entry, il = load_il_member(args.il, data.env_id, args.out_dir)
    cfg = DTConfig(il=ILConfig(**il_entry["config"]), context=args.context, residual_from_il=args.residual_from_il)
    device = device_of(args.device)
    net = DTNet(cfg, il).to(device)
    train_idx, val_idx = split_episodes(data.arrays["episode"], args.val_fraction, args.seed)
    tw = windows(data.arrays["episode"], data.arrays["t"], train_idx, args.context)
    vw = windows(data.arrays["episode"], data.arrays["t"], val_idx, args.context)
    if len(tw) == 0:
        raise SystemExit(f"no training windows of length {args.context}: episodes are too short")
    opt = torch.optim.AdamW(net.parameters(), lr=args.lr)
    rng = np.random.RandomState(args.seed)
    args.run_dir.mkdir(parents=True, exist_ok=True)

    def seq_batch(w):
        xs, target = data.batch(w.reshape(-1))
        b = len(w)
        return [x.reshape(b, args.context, *x.shape[1:]).to(device) for x in xs], target.reshape(b, args.context, -1).to(device)

    def train_loss():
        xs, target = seq_batch(tw[rng.choice(len(tw), args.batch)])
        xs = subsample_points(xs, args.train_points, rng)
        return action_loss(net(*xs), target, args.beta)

    def val_loss():
        if not len(vw):
            return None
        total = 0.0
        for s in range(0, len(vw), 8):
            xs, target = seq_batch(vw[s:s + 8])
            total += float(action_loss(net(*xs), target, args.beta)) * len(xs[0])
        return total / len(vw)

    history, best, best_state = fit(net, opt, train_loss, val_loss, args.iters, args.eval_every, "train_dt")
    net.load_state_dict(best_state)
    save_curve(history, args.run_dir / "loss.png", f"DT {data.env_id}")
    write_history(history, args.run_dir / "history.jsonl")
    entry = save_member(net.cpu(), "dt", cfg.to_dict(), data.env_id, args.out_dir, args.name, {
        "val_loss": best, "init_from": args.il,
        "demo_arm_dynamics": data.arm_dynamics,
        "dataset": {"path": [str(d) for d in args.data], "samples": len(data), "windows": int(len(tw)), "sha256": data.digest},
        "train_args": {k: str(v) for k, v in asdict(args).items()}})
    print(f"saved {args.out_dir / args.name} (best loss {best:.4f}); curves in {args.run_dir}")
    return entry


if __name__ == "__main__":
    import tyro

    train(tyro.cli(TrainDTArgs))
