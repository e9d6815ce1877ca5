"""The toy task's HRM plan: one sub-task that keeps the robot still."""
from spec2021 import action_layout
from submission.hrm.core import Plan, SubTask
from submission.hrm.registry import plan_for_task

from .spec import TASK


class KeepStill(SubTask):
    def act(self, ctx):
        return ctx.layout.zeros(1.0)


@plan_for_task(TASK)
def make_plan() -> Plan:
    return Plan([KeepStill()], action_layout(TASK))
