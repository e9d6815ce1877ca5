"""Heuristic rule-based controllers (HRM): perception from the 2021 observation + one sub-task plan per task."""
from .policy import HRMPolicy, load_plan_factory

__all__ = ["HRMPolicy", "load_plan_factory"]
