"""The IL network of the paper (point-, part- and task-level features) and the Decision Transformer on top.

Point level: geometry concat(p, p - g_f, p - g_c) (g_f: fingertip centre, g_c: cloud centroid) and RGB
through separate MLPs, plus the embedded robot state. Part level: the points of each mask (and of "no mask",
and all points) through a separate MLP per part, mean-pooled to one token per part. Task level: a
Transformer over [state, parts..., task] tokens, then an MLP to the action (tanh, the action space is [-1, 1]).
The DT is a causal Transformer over the IL features of the last K steps, initialized from a trained IL net.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass

import torch
from torch import nn

from spec2021 import AgentLayout

FRAMES = ("world", "robot")


@dataclass
class ILConfig:
    agent_dim: int
    action_dim: int
    n_masks: int
    n_arms: int
    embed: int = 64
    width: int = 128
    heads: int = 4
    layers: int = 2
    dropout: float = 0.0
    # False hides the velocity entries of the agent vector: they mostly echo the previous action, and a
    # cloned policy that reads them copies its own last action instead of reacting to the scene (the
    # "copycat" failure of behaviour cloning).
    state_velocities: bool = True
    # "robot": points and finger tips are expressed in the mobile base's frame (translated and rotated by the
    # base pose) and the base pose itself is hidden. The base action is ego-centric, so in this frame "the
    # chair is to my left" maps to one action whatever the robot's heading; in the world frame the network has
    # to learn that rotation from the demos. "world": the 2021 observation as it is.
    frame: str = "world"

    def to_dict(self) -> dict:
        return asdict(self)


def mlp(sizes: list[int], last_act: bool = False) -> nn.Sequential:
    layers: list[nn.Module] = []
    for i in range(len(sizes) - 1):
        layers.append(nn.Linear(sizes[i], sizes[i + 1]))
        if i < len(sizes) - 2 or last_act:
            layers.append(nn.ReLU())
    return nn.Sequential(*layers)


class ILNet(nn.Module):
    def __init__(self, cfg: ILConfig):
        super().__init__()
        self.cfg = cfg
        e, w = cfg.embed, cfg.width
        self.geo = mlp([9, e, e], last_act=True)
        self.color = mlp([3, e, e], last_act=True)
        # Per-dimension statistics of the training agent vectors: its entries mix metres, radians and
        # velocities, so they are standardized feature-wise (LayerNorm would mix them within one sample).
        self.register_buffer("agent_mean", torch.zeros(cfg.agent_dim))
        self.register_buffer("agent_std", torch.ones(cfg.agent_dim))
        if cfg.frame not in FRAMES:
            raise ValueError(f"unknown frame {cfg.frame!r}; expected one of {FRAMES}")
        layout = AgentLayout(cfg.n_arms)
        keep = torch.ones(cfg.agent_dim)
        if not cfg.state_velocities:
            keep[layout.velocity_dims] = 0.0
        if cfg.frame == "robot":
            keep[layout.base_xy] = 0.0
            keep[layout.base_yaw] = 0.0
        self.register_buffer("agent_keep", keep)
        self.state = mlp([cfg.agent_dim, w, e], last_act=True)
        # The point MLP sees concat(geometry, colour, state); its first layer is split so that the state
        # term is computed once per observation and broadcast, not once per point (same function, ~2x faster).
        self.point_in = nn.Linear(2 * e, w)
        self.point_state = nn.Linear(e, w, bias=False)
        self.point_out = mlp([w, w], last_act=True)
        self.n_parts = cfg.n_masks + 2  # each mask, no mask, all points
        # a part token sees the mean and the max of its points' features and its centroid relative to the
        # fingertips: the exact offset to a handle is what the last centimetres of an approach need
        self.parts = nn.ModuleList([mlp([2 * w + 3, w, w]) for _ in range(self.n_parts)])
        self.state_token = mlp([e, w, w])
        self.task_token = nn.Parameter(torch.zeros(1, 1, w))
        layer = nn.TransformerEncoderLayer(w, cfg.heads, 4 * w, cfg.dropout, batch_first=True, norm_first=True)
        self.transformer = nn.TransformerEncoder(layer, cfg.layers, enable_nested_tensor=False)  # norm_first layers cannot use it
        self.head = mlp([w, w, cfg.action_dim])

    def set_agent_statistics(self, agent: torch.Tensor) -> None:
        """Fix the standardization of the agent vector from the training set (N, agent_dim), in the net's frame."""
        agent = torch.as_tensor(agent, dtype=torch.float32)
        agent = self.in_frame(torch.zeros(len(agent), 1, 3), agent)[1]
        self.agent_mean.copy_(agent.mean(0))
        self.agent_std.copy_(agent.std(0).clamp(min=1e-3))

    def in_frame(self, xyz: torch.Tensor, agent: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(points, agent vector) in the configured frame; the world frame returns them unchanged."""
        if self.cfg.frame == "world":
            return xyz, agent
        layout = AgentLayout(self.cfg.n_arms)
        base = torch.zeros_like(agent[:, :3])
        base[:, :2] = agent[:, layout.base_xy]
        yaw = agent[:, layout.base_yaw]
        c, s = torch.cos(yaw), torch.sin(yaw)
        # rows of R(yaw)^T: world -> base frame, z unchanged
        rot = torch.stack([torch.stack([c, s, torch.zeros_like(c)], -1), torch.stack([-s, c, torch.zeros_like(c)], -1),
                           torch.tensor([0.0, 0.0, 1.0], device=agent.device, dtype=agent.dtype).expand(len(agent), 3)], 1)
        to_base = lambda p: torch.einsum("bij,bnj->bni", rot, p - base[:, None])
        tips = agent[:, layout.all_tips].reshape(len(agent), -1, 3)
        agent = agent.clone()
        agent[:, layout.all_tips] = to_base(tips).reshape(len(agent), -1)
        return to_base(xyz), agent

    def fingertip_center(self, agent: torch.Tensor) -> torch.Tensor:
        tips = agent[:, AgentLayout(self.cfg.n_arms).all_tips].reshape(agent.shape[0], -1, 3)
        return tips.mean(dim=1)

    def features(self, xyz, rgb, seg, valid, agent) -> torch.Tensor:
        """(B, width) task-level feature of one observation batch."""
        xyz, agent = self.in_frame(xyz, agent)
        v = valid.float().unsqueeze(-1)
        g_c = (xyz * v).sum(1) / v.sum(1).clamp(min=1.0)
        g_f = self.fingertip_center(agent)
        geo = torch.cat([xyz, xyz - g_f[:, None], xyz - g_c[:, None]], dim=-1)
        s = self.state((agent - self.agent_mean) / self.agent_std * self.agent_keep)
        hidden = torch.relu(self.point_in(torch.cat([self.geo(geo), self.color(rgb)], -1)) + self.point_state(s)[:, None])
        per_point = self.point_out(hidden)
        groups = torch.cat([seg.float(), (~seg.any(-1)).float().unsqueeze(-1), torch.ones_like(v)], dim=-1) * v
        counts = groups.sum(1).clamp(min=1.0).unsqueeze(-1)  # (B, parts, 1)
        members = groups.transpose(1, 2)  # (B, parts, N)
        mean = torch.bmm(members, per_point) / counts
        # features are post-ReLU (>= 0), so masking non-members to 0 gives the max over members (0 if empty)
        peak = (members.unsqueeze(-1) * per_point.unsqueeze(1)).amax(2)
        centroid = torch.bmm(members, xyz) / counts - g_f[:, None]
        pooled = torch.cat([mean, peak, centroid], -1)
        tokens = [self.state_token(s)] + [part(pooled[:, i]) for i, part in enumerate(self.parts)]
        x = torch.cat([self.task_token.expand(xyz.shape[0], -1, -1), torch.stack(tokens, 1)], 1)
        return self.transformer(x)[:, 0]

    def forward(self, xyz, rgb, seg, valid, agent) -> torch.Tensor:
        return torch.tanh(self.head(self.features(xyz, rgb, seg, valid, agent)))


@dataclass
class DTConfig:
    il: ILConfig
    context: int = 8
    heads: int = 4
    layers: int = 2
    # True: the history enters through a zero-initialized projection added to the current step's IL feature,
    # so an untrained DT acts exactly like the IL net it starts from and training learns only the correction.
    # False (the first DTs): head(transformer(feats) + feats), which starts far from the IL policy.
    residual_from_il: bool = False

    def to_dict(self) -> dict:
        return {"il": self.il.to_dict(), "context": self.context, "heads": self.heads, "layers": self.layers,
                "residual_from_il": self.residual_from_il}


class DTNet(nn.Module):
    """Causal Transformer over the IL features of the last `context` steps; predicts each step's action."""

    def __init__(self, cfg: DTConfig, il: ILNet | None = None):
        super().__init__()
        self.cfg = cfg
        self.il = il if il is not None else ILNet(cfg.il)
        w = cfg.il.width
        self.position = nn.Parameter(torch.zeros(1, cfg.context, w))
        layer = nn.TransformerEncoderLayer(w, cfg.heads, 4 * w, 0.0, batch_first=True, norm_first=True)
        self.transformer = nn.TransformerEncoder(layer, cfg.layers, enable_nested_tensor=False)  # norm_first layers cannot use it
        self.head = mlp([w, w, cfg.il.action_dim])
        self.head.load_state_dict(self.il.head.state_dict())  # start from the IL policy's own mapping
        if cfg.residual_from_il:
            self.history_proj = nn.Linear(w, w)
            nn.init.zeros_(self.history_proj.weight)
            nn.init.zeros_(self.history_proj.bias)

    def forward(self, xyz, rgb, seg, valid, agent) -> torch.Tensor:
        """Inputs are (B, T, ...) with T <= context; returns (B, T, action_dim)."""
        b, t = xyz.shape[:2]
        flat = lambda x: x.reshape(b * t, *x.shape[2:])
        feats = self.il.features(flat(xyz), flat(rgb), flat(seg), flat(valid), flat(agent)).reshape(b, t, -1)
        return self.from_features(feats)

    def from_features(self, feats: torch.Tensor) -> torch.Tensor:
        """(B, T, width) per-step IL features -> (B, T, action_dim). Inference caches the features of past steps."""
        t = feats.shape[1]
        causal = torch.triu(torch.full((t, t), float("-inf"), device=feats.device), diagonal=1)
        h = self.transformer(feats + self.position[:, :t], mask=causal)
        if self.cfg.residual_from_il:
            return torch.tanh(self.head(feats + self.history_proj(h)))
        return torch.tanh(self.head(h + feats))


def action_loss(pred: torch.Tensor, target: torch.Tensor, beta: float = 0.5) -> torch.Tensor:
    """||a_hat - a||_2 + beta * ||a_hat - a||_1, averaged over the batch."""
    diff = (pred - target).reshape(-1, pred.shape[-1])
    return (diff.norm(dim=-1) + beta * diff.abs().sum(-1)).mean()
