"""Frame-mixing chunk policies: the IL member and the DT member built on it.

Per frame (each hand, the target; see frames.py) a DP3-sized point encoder: the points in that frame with
their colour and masks through two per-point layers with LayerNorm, max-pooled per part (each mask, points in
no mask, all points), joined with the robot state and every other frame's pose seen from this frame (the hand
-> handle offset, directly). Each frame's feature predicts a chunk of plan rows (action_codec.py), and the
frames are mixed per output dimension by softmax weights computed from all features (FrameMiner-MixAction).
Output layers start at zero; no spatial transformer.

The DT member keeps a causal Transformer over the last `context` steps' fused features and adds its output,
through a zero-initialised projection, to each frame's feature: untrained, it acts exactly as its IL member.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass

import torch
from torch import nn

from spec2021 import AgentLayout, agent_layout

from .action_codec import PlanSpace
from .checkpoints import WeightsError
from .frames import HAND_FRAME_SETS
from .kinds import MemberKind, TrainingStart, register_member_kind


@dataclass
class ChunkConfig:
    env_name: str
    agent_dim: int
    n_masks: int
    n_arms: int
    n_frames: int
    frame_set: str = "mix"
    chunk: int = 16
    arm_space: str = "cartesian"
    twist_frame: str = "hand"
    point_widths: tuple = (64, 128)
    feature: int = 256
    hand_radius: float = 0.0
    """> 0: each hand frame's encoder sees only the points within this many metres of the fingertips (the target
    frame sees all): what the last centimetres of a grasp need is local, and a cabinet's layout far from the
    hand is what differs between train and test objects"""
    use_rgb: bool = True
    """False: the encoders see the points' colours as zeros. The cabinet tasks need no colour (the masks name
    the handle and the link), and 30 train objects each with its own colours let a net tell them apart by colour"""
    arch: str = "chunk"

    def to_dict(self) -> dict:
        d = asdict(self)
        d["point_widths"] = list(self.point_widths)
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "ChunkConfig":
        return cls(**{**d, "point_widths": tuple(d["point_widths"])})

    @property
    def plan(self) -> PlanSpace:
        return PlanSpace(self.env_name, self.arm_space, self.twist_frame)


def dense(n_in: int, n_out: int) -> nn.Sequential:
    return nn.Sequential(nn.Linear(n_in, n_out), nn.LayerNorm(n_out), nn.ReLU())


def zero_linear(n_in: int, n_out: int) -> nn.Linear:
    layer = nn.Linear(n_in, n_out)
    nn.init.zeros_(layer.weight)
    nn.init.zeros_(layer.bias)
    return layer


def exclusive_parts(seg: torch.Tensor, valid: torch.Tensor) -> torch.Tensor:
    """(B, N) part index of each point: its first mask, else n_masks (in no mask); invalid points n_masks + 1."""
    n_masks = seg.shape[-1]
    first = torch.where(seg.any(-1), seg.float().argmax(-1), torch.full_like(valid, n_masks, dtype=torch.long))
    return torch.where(valid, first, torch.full_like(first, n_masks + 1))


class FrameEncoder(nn.Module):
    """One frame's feature from its points (B, N, 3), colours, masks and the frame-relative state."""

    def __init__(self, cfg: ChunkConfig, state_dim: int):
        super().__init__()
        widths = (3 + 3 + cfg.n_masks,) + tuple(cfg.point_widths)
        self.points = nn.Sequential(*[dense(a, b) for a, b in zip(widths[:-1], widths[1:])])
        self.n_parts = cfg.n_masks + 2  # each mask, no mask, all points
        self.pooled = dense(self.n_parts * widths[-1], cfg.feature)
        self.state = dense(state_dim, cfg.feature // 2)
        self.out = dense(cfg.feature + cfg.feature // 2, cfg.feature)

    def forward(self, xyz, rgb, seg, part, state) -> torch.Tensor:
        """`part`: (B, N) exclusive part index of each point (see exclusive_parts)."""
        per_point = self.points(torch.cat([xyz, rgb, seg.float()], -1))  # (B, N, W)
        b, n, w = per_point.shape
        # Max-pool per exclusive part by one scatter (features are post-ReLU, >= 0, so an empty part pools to 0);
        # a point in several masks counts for its first. The last slot collects the invalid points, dropped.
        groups = per_point.new_zeros(b, self.n_parts, w).scatter_reduce(
            1, part.unsqueeze(-1).expand(b, n, w), per_point, "amax", include_self=True)
        parts = torch.cat([groups[:, :-1], groups[:, :-1].amax(1, keepdim=True)], 1)  # + all points
        return self.out(torch.cat([self.pooled(parts.flatten(1)), self.state(state)], -1))


class ChunkILNet(nn.Module):
    def __init__(self, cfg: ChunkConfig):
        super().__init__()
        self.cfg = cfg
        plan = cfg.plan
        self.n_out = plan.continuous_dim + plan.finger_dim
        layout = AgentLayout(cfg.n_arms)
        # the agent vector without its velocities (they echo the last action: the copycat failure of behaviour
        # cloning) and without the base's world pose (it would undo the frames' invariance)
        keep = torch.ones(cfg.agent_dim, dtype=torch.bool)
        keep[layout.velocity_dims] = False
        keep[layout.base_xy] = False
        keep[layout.base_yaw] = False
        keep[layout.all_tips] = False  # the tips enter in each frame, below
        self.register_buffer("agent_keep", keep)
        n_agent = int(keep.sum())
        self.register_buffer("agent_mean", torch.zeros(n_agent))
        self.register_buffer("agent_std", torch.ones(n_agent))
        self.register_buffer("target_mean", torch.zeros(plan.continuous_dim))
        self.register_buffer("target_std", torch.ones(plan.continuous_dim))
        state_dim = n_agent + 6 * cfg.n_arms + 12 * cfg.n_frames
        self.encoders = nn.ModuleList([FrameEncoder(cfg, state_dim) for _ in range(cfg.n_frames)])
        self.heads = nn.ModuleList([zero_linear(cfg.feature, cfg.chunk * self.n_out) for _ in range(cfg.n_frames)])
        self.mixer = zero_linear(cfg.n_frames * cfg.feature, cfg.n_frames * self.n_out) if cfg.n_frames > 1 else None

    def set_statistics(self, agent: torch.Tensor, targets: torch.Tensor) -> None:
        """Standardization of the state input and the continuous targets, from the training set."""
        a = agent[:, self.agent_keep]
        self.agent_mean.copy_(a.mean(0))
        self.agent_std.copy_(a.std(0).clamp(min=1e-3))
        flat = targets.reshape(-1, targets.shape[-1])
        self.target_mean.copy_(flat.mean(0))
        self.target_std.copy_(flat.std(0).clamp(min=1e-3))

    def frame_features(self, xyz, rgb, seg, valid, agent, frames) -> torch.Tensor:
        """(B, F, feature): each frame's feature. `frames` (B, F, 4, 4) are frame-to-world transforms."""
        b = xyz.shape[0]
        rot, origin = frames[..., :3, :3], frames[..., :3, 3]  # (B, F, 3, 3), (B, F, 3)
        agent_part = (agent[:, self.agent_keep] - self.agent_mean) / self.agent_std
        tips = agent[:, AgentLayout(self.cfg.n_arms).all_tips].reshape(b, -1, 3)
        part = exclusive_parts(seg, valid)
        rgb = rgb if self.cfg.use_rgb else torch.zeros_like(rgb)
        feats = []
        for f, encoder in enumerate(self.encoders):
            to_f = lambda p, f=f: torch.einsum("bnj,bji->bni", p - origin[:, f, None], rot[:, f])
            # every frame's pose seen from frame f: origins and axes
            rel_origin = to_f(origin)  # (B, F, 3)
            rel_axes = torch.einsum("bji,bkjl->bkil", rot[:, f], rot)  # R_f^T R_k
            state = torch.cat([agent_part, to_f(tips).flatten(1), rel_origin.flatten(1), rel_axes.flatten(1)], -1)
            local = to_f(xyz)
            seen = self.frame_view(f, local, valid)
            feats.append(encoder(local * seen.unsqueeze(-1), rgb, seg, part if seen is valid else exclusive_parts(seg, seen), state))
        return torch.stack(feats, 1)

    def is_hand_frame(self, f: int) -> bool:
        return self.cfg.frame_set in HAND_FRAME_SETS and f < self.cfg.n_arms  # frames.frame_names: hands first

    def frame_view(self, f: int, local: torch.Tensor, valid: torch.Tensor) -> torch.Tensor:
        """(B, N) the points frame f's encoder sees: all valid ones, or those near the hand (an empty view pools
        to zeros, and the frame's state input still carries the hand -> target offset)."""
        if self.cfg.hand_radius <= 0 or not self.is_hand_frame(f):
            return valid
        return valid & (local.norm(dim=-1) <= self.cfg.hand_radius)

    def head(self, feats: torch.Tensor) -> torch.Tensor:
        """(B, F, feature) -> (B, chunk, n_out) raw outputs: standardized continuous, then finger logits."""
        b = feats.shape[0]
        per_frame = torch.stack([h(feats[:, f]) for f, h in enumerate(self.heads)], 1).reshape(b, -1, self.cfg.chunk, self.n_out)
        if self.mixer is None:
            return per_frame[:, 0]
        weights = torch.softmax(self.mixer(feats.flatten(1)).reshape(b, -1, 1, self.n_out), dim=1)
        return (weights * per_frame).sum(1)

    def forward(self, xyz, rgb, seg, valid, agent, frames) -> torch.Tensor:
        return self.head(self.frame_features(xyz, rgb, seg, valid, agent, frames))

    def split(self, raw: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Raw outputs -> (continuous plan in physical units, open probability)."""
        c = self.cfg.plan.continuous_dim
        return raw[..., :c] * self.target_std + self.target_mean, torch.sigmoid(raw[..., c:])


@dataclass
class ChunkDTConfig:
    il: ChunkConfig
    context: int = 8
    heads: int = 4
    layers: int = 2
    arch: str = "chunk"

    def to_dict(self) -> dict:
        return {"il": self.il.to_dict(), "context": self.context, "heads": self.heads, "layers": self.layers, "arch": self.arch}

    @classmethod
    def from_dict(cls, d: dict) -> "ChunkDTConfig":
        return cls(il=ChunkConfig.from_dict(d["il"]), **{k: v for k, v in d.items() if k != "il"})


class ChunkDTNet(nn.Module):
    def __init__(self, cfg: ChunkDTConfig, il: ChunkILNet | None = None):
        super().__init__()
        self.cfg = cfg
        self.il = il if il is not None else ChunkILNet(cfg.il)
        n_frames, width = cfg.il.n_frames, cfg.il.feature
        self.fuse = nn.Linear(n_frames * width, width)
        self.position = nn.Parameter(torch.zeros(1, cfg.context, width))
        layer = nn.TransformerEncoderLayer(width, cfg.heads, 2 * width, 0.0, batch_first=True, norm_first=True)
        self.transformer = nn.TransformerEncoder(layer, cfg.layers, enable_nested_tensor=False)  # norm_first layers cannot use it
        self.correction = zero_linear(width, n_frames * width)

    def from_features(self, feats: torch.Tensor) -> torch.Tensor:
        """(B, T, F, feature) per-step frame features -> (B, T, chunk, n_out) raw outputs of every step."""
        b, t, n_frames, width = feats.shape
        causal = torch.triu(torch.full((t, t), float("-inf"), device=feats.device), diagonal=1)
        h = self.transformer(self.fuse(feats.flatten(2)) + self.position[:, :t], mask=causal)
        corrected = feats + self.correction(h).reshape(b, t, n_frames, width)
        return self.il.head(corrected.reshape(b * t, n_frames, width)).reshape(b, t, self.cfg.il.chunk, -1)

    def forward(self, xyz, rgb, seg, valid, agent, frames) -> torch.Tensor:
        """Inputs (B, T, ...) with T <= context."""
        b, t = xyz.shape[:2]
        flat = lambda x: x.reshape(b * t, *x.shape[2:])
        feats = self.il.frame_features(*map(flat, (xyz, rgb, seg, valid, agent, frames)))
        return self.from_features(feats.reshape(b, t, *feats.shape[1:]))

    def split(self, raw):
        return self.il.split(raw)


def chunk_loss(net: ChunkILNet, raw: torch.Tensor, targets: torch.Tensor, fingers: torch.Tensor, valid: torch.Tensor,
               finger_weights: torch.Tensor, finger_loss_weight: float = 1.0) -> torch.Tensor:
    """L1 on the standardized continuous plan + weighted BCE on the open/close logits, over valid chunk steps.

    raw (..., chunk, n_out); targets (..., chunk, C) physical units; fingers and finger_weights (..., chunk, n_arms);
    valid (..., chunk) False past the episode's end."""
    c = net.cfg.plan.continuous_dim
    standardized = (targets - net.target_mean) / net.target_std
    v = valid.float()
    l1 = ((raw[..., :c] - standardized).abs().mean(-1) * v).sum() / v.sum().clamp(min=1.0)
    bce = nn.functional.binary_cross_entropy_with_logits(raw[..., c:], fingers, reduction="none")
    bce = ((bce * finger_weights).mean(-1) * v).sum() / v.sum().clamp(min=1.0)
    return l1 + finger_loss_weight * bce


# ------------------------------------------------------------------------------------------ the two member kinds


def _checked(config: dict) -> dict:
    if config.get("arch") != "chunk":
        raise WeightsError("not a chunk member: the single-step networks of the first recipe are retired (git history "
                           "has them); retrain with tools/train_policy.py")
    return config


def _new_il(start: TrainingStart) -> tuple[dict, ChunkILNet]:
    data, settings, env_id = start.data, start.settings, start.env_id
    layout = agent_layout(env_id)
    cfg = ChunkConfig(env_name=env_id, agent_dim=layout.dim, n_masks=data.samples.arrays["seg"].shape[-1],
                      n_arms=layout.n_arms, n_frames=data.frames.shape[1], frame_set=settings.frame_set,
                      chunk=settings.chunk, arm_space=settings.arm_space, twist_frame=settings.twist_frame,
                      point_widths=tuple(settings.point_widths), feature=settings.feature, hand_radius=settings.hand_radius,
                      use_rgb=settings.use_rgb)
    net = ChunkILNet(cfg)
    rows = start.train_idx
    net.set_statistics(torch.from_numpy(data.samples.arrays["agent"][rows]),
                       torch.from_numpy(data.targets[rows][data.valid[rows]]))
    return cfg.to_dict(), net


def _new_dt(start: TrainingStart) -> tuple[dict, ChunkDTNet]:
    settings = start.settings
    cfg = ChunkDTConfig(il=start.init.cfg, context=settings.context, heads=settings.heads, layers=settings.layers)
    return cfg.to_dict(), ChunkDTNet(cfg, start.init)


def _dt_act(net: ChunkDTNet, batch: list, history) -> torch.Tensor:
    # one new feature row per step; the window's older rows are kept, not recomputed
    history.append(net.il.frame_features(*batch)[0])
    return net.from_features(torch.stack(list(history))[None])[0, -1]


register_member_kind(MemberKind(
    "il", build=lambda config: ChunkILNet(ChunkConfig.from_dict(_checked(config))), act=lambda net, batch, _: net(*batch)[0],
    new=_new_il))
register_member_kind(MemberKind(
    "dt", build=lambda config: ChunkDTNet(ChunkDTConfig.from_dict(_checked(config))), act=_dt_act,
    history=lambda config: config["context"], chunk_config=lambda net: net.cfg.il, new=_new_dt, needs_init=True,
    inherited_settings=("chunk", "arm_space", "twist_frame", "frame_set", "feature", "hand_radius", "use_rgb",
                        "point_widths"),
    sequence=lambda settings: settings.context, loss_head=lambda net: net.il, val_batch=8))
