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
        self.state = nn.Sequential(nn.LayerNorm(cfg.agent_dim), mlp([cfg.agent_dim, w, e], last_act=True))
        self.point = mlp([3 * e, w, w], last_act=True)
        self.n_parts = cfg.n_masks + 2  # each mask, no mask, all points
        self.parts = nn.ModuleList([mlp([w, w, w]) for _ in range(self.n_parts)])
        self.state_token = mlp([e, w, w])
        self.task_token = nn.Parameter(torch.zeros(1, 1, w))
        layer = nn.TransformerEncoderLayer(w, cfg.heads, 4 * w, cfg.dropout, batch_first=True, norm_first=True)
        self.transformer = nn.TransformerEncoder(layer, cfg.layers)
        self.head = mlp([w, w, cfg.action_dim])

    def fingertip_center(self, agent: torch.Tensor) -> torch.Tensor:
        tips = agent[:, : 6 * self.cfg.n_arms].reshape(agent.shape[0], -1, 3)
        return tips.mean(dim=1)

    def features(self, xyz, rgb, seg, valid, agent) -> torch.Tensor:
        """(B, width) task-level feature of one observation batch."""
        v = valid.float().unsqueeze(-1)
        g_c = (xyz * v).sum(1) / v.sum(1).clamp(min=1.0)
        g_f = self.fingertip_center(agent)
        geo = torch.cat([xyz, xyz - g_f[:, None], xyz - g_c[:, None]], dim=-1)
        s = self.state(agent)
        per_point = self.point(torch.cat([self.geo(geo), self.color(rgb), s[:, None].expand(-1, xyz.shape[1], -1)], -1))
        groups = torch.cat([seg.float(), (~seg.any(-1)).float().unsqueeze(-1), torch.ones_like(v)], dim=-1) * v
        tokens = [self.state_token(s)]
        for i, part in enumerate(self.parts):
            g = groups[..., i : i + 1]
            pooled = (per_point * g).sum(1) / g.sum(1).clamp(min=1.0)
            tokens.append(part(pooled))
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

    def to_dict(self) -> dict:
        return {"il": self.il.to_dict(), "context": self.context, "heads": self.heads, "layers": self.layers}


class DTNet(nn.Module):
    """Causal Transformer over the IL features of the last `context` steps; predicts each step's action."""

    def __init__(self, cfg: DTConfig, il: ILNet | None = None):
        super().__init__()
        self.cfg = cfg
        self.il = il if il is not None else ILNet(cfg.il)
        w = cfg.il.width
        self.position = nn.Parameter(torch.zeros(1, cfg.context, w))
        layer = nn.TransformerEncoderLayer(w, cfg.heads, 4 * w, 0.0, batch_first=True, norm_first=True)
        self.transformer = nn.TransformerEncoder(layer, cfg.layers)
        self.head = mlp([w, w, cfg.il.action_dim])
        self.head.load_state_dict(self.il.head.state_dict())  # start from the IL policy's own mapping

    def forward(self, xyz, rgb, seg, valid, agent) -> torch.Tensor:
        """Inputs are (B, T, ...) with T <= context; returns (B, T, action_dim)."""
        b, t = xyz.shape[:2]
        flat = lambda x: x.reshape(b * t, *x.shape[2:])
        feats = self.il.features(flat(xyz), flat(rgb), flat(seg), flat(valid), flat(agent)).reshape(b, t, -1)
        causal = torch.triu(torch.full((t, t), float("-inf")), diagonal=1)
        h = self.transformer(feats + self.position[:, :t], mask=causal)
        return torch.tanh(self.head(h + feats))


def action_loss(pred: torch.Tensor, target: torch.Tensor, beta: float = 0.5) -> torch.Tensor:
    """||a_hat - a||_2 + beta * ||a_hat - a||_1, averaged over the batch."""
    diff = (pred - target).reshape(-1, pred.shape[-1])
    return (diff.norm(dim=-1) + beta * diff.abs().sum(-1)).mean()
