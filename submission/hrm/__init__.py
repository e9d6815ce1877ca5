"""Heuristic rule-based controllers (HRM): perception from the 2021 observation + one sub-task plan per task."""
from .policy import HRMPolicy
from .registry import find_plan_factory, load_plan_factory, plan_for_task

__all__ = ["HRMPolicy", "find_plan_factory", "load_plan_factory", "plan_for_task"]
