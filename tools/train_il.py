#!/usr/bin/env python
"""Train the IL network on converted demos; writes a checkpoint, a manifest entry, and loss curves.

    python tools/train_il.py --data demos/OpenCabinetDrawer-v0/samples.h5 --iters 3000 --seed 0 \
        --out-dir weights --name drawer_il_s0.pt --run-dir runs/drawer_il_s0
A DAgger round (see generate_demos.py) adds its samples file and fine-tunes the previous member:
    python tools/train_il.py --data demos/OpenCabinetDrawer-v0/samples.h5 demos/OpenCabinetDrawer-v0-dagger1/samples.h5 \
        --init drawer_il_s0.pt --name drawer_il_s0.pt --iters 1500 ...
"""
from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Optional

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
class TrainILArgs:
    data: tuple[Path, ...]
    """samples.h5 files of one task from generate_demos.py --convert (the demos, plus any DAgger rounds)"""
    name: str = "il.pt"
    out_dir: Path = Path("weights")
    run_dir: Path = Path("runs/il")
    iters: int = 3000
    batch: int = 32
    lr: float = 3e-4
    weight_decay: float = 1e-4
    beta: float = 0.5
    """weight of the L1 term of the loss"""
    val_fraction: float = 0.1
    finger_lookahead: int = 0
    """label the finger dims with the command this many steps ahead (see _training.lookahead_fingers)"""
    train_points: int = 1200
    """points per sample seen in training (a random subset; inference uses all 1200)"""
    eval_every: int = 200
    seed: int = 0
    device: str = "auto"
    embed: int = 64
    width: int = 128
    layers: int = 2
    heads: int = 4
    state_velocities: bool = False
    """feed the agent vector's velocity entries to the network (off: avoids copying the last action)"""
    frame: str = "robot"
    """"robot" (points in the mobile base's frame) or "world" (the 2021 observation as it is)"""
    init: Optional[str] = None
    """file name of an IL member in --out-dir to fine-tune (e.g. after a DAgger round): its network config and
    agent statistics are kept, so --embed/--width/--layers/--heads/--frame/--state-velocities are ignored"""


def train(args: TrainILArgs) -> dict:
    from spec2021 import action_layout, agent_layout
    from submission.learned.checkpoints import save_member
    from submission.learned.networks import ILConfig, ILNet, action_loss

    torch.manual_seed(args.seed)
    np.random.seed(args.seed)
    data = load_samples(args.data, args.finger_lookahead)
    train_idx, val_idx = split_episodes(data.arrays["episode"], args.val_fraction, args.seed)
    n_arms = agent_layout(data.env_id).n_arms
    device = device_of(args.device)
    if args.init is not None:
        entry, net = load_il_member(args.init, data.env_id, args.out_dir)
        cfg = ILConfig(**entry["config"])
    else:
        cfg = ILConfig(agent_dim=agent_layout(data.env_id).dim, action_dim=action_layout(data.env_id).dim,
                       n_masks=data.arrays["seg"].shape[-1], n_arms=n_arms, embed=args.embed, width=args.width,
                       layers=args.layers, heads=args.heads, state_velocities=args.state_velocities, frame=args.frame)
        net = ILNet(cfg)
        net.set_agent_statistics(torch.from_numpy(data.arrays["agent"][train_idx]))
    net = net.to(device)
    opt = torch.optim.AdamW(net.parameters(), lr=args.lr, weight_decay=args.weight_decay)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, args.iters)
    rng = np.random.RandomState(args.seed)
    args.run_dir.mkdir(parents=True, exist_ok=True)

    def train_loss():
        xs, target = data.batch(rng.choice(train_idx, args.batch))
        xs = subsample_points(xs, args.train_points, rng)
        return action_loss(net(*[x.to(device) for x in xs]), target.to(device), args.beta)

    history, best, best_state = fit(net, opt, train_loss, lambda: evaluate(net, data, val_idx, args, device) if len(val_idx) else None,
                                    args.iters, args.eval_every, "train_il", sched)
    net.load_state_dict(best_state)
    save_curve(history, args.run_dir / "loss.png", f"IL {data.env_id}")
    write_history(history, args.run_dir / "history.jsonl")
    entry = save_member(net.cpu(), "il", cfg.to_dict(), data.env_id, args.out_dir, args.name, {
        "val_loss": best, "init_from": args.init, "demo_arm_dynamics": data.arm_dynamics,
        "dataset": {"path": [str(d) for d in args.data], "samples": len(data), "train": int(len(train_idx)),
                                      "val": int(len(val_idx)), "sha256": data.digest},
        "train_args": {k: str(v) for k, v in asdict(args).items()}})
    print(f"saved {args.out_dir / args.name} (best {'validation' if len(val_idx) else 'train'} loss {best:.4f}); curves in {args.run_dir}")
    return entry


def evaluate(net, data, idx, args, device) -> float:
    from submission.learned.networks import action_loss

    losses = []
    for start in range(0, len(idx), 64):
        xs, target = data.batch(idx[start:start + 64])
        losses.append(float(action_loss(net(*[x.to(device) for x in xs]), target.to(device), args.beta)) * len(target))
    return sum(losses) / len(idx)


if __name__ == "__main__":
    import tyro

    train(tyro.cli(TrainILArgs))
