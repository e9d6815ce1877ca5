"""Learned policies: the shared point sampler, the IL network, the Decision Transformer, the ensemble."""
from .checkpoints import WeightsError
from .ensemble import EnsemblePolicy

__all__ = ["EnsemblePolicy", "WeightsError"]
