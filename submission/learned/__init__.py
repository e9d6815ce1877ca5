"""Learned policies (point sampler, IL network, Decision Transformer, ensemble): arrive with the learning issue."""
