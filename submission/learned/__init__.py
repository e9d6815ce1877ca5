"""Learned policies: the shared point sampler, the IL network, the Decision Transformer, the ensemble."""
from .ensemble import EnsemblePolicy
from .checkpoints import WeightsError

__all__ = ["EnsemblePolicy", "WeightsError"]
