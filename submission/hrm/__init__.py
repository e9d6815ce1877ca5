"""Heuristic rule-based controllers (HRM): perception from the 2021 observation + one sub-task plan per task."""
from .policy import HRMPolicy, PLAN_FACTORIES

__all__ = ["HRMPolicy", "PLAN_FACTORIES"]
