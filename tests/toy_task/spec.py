"""The toy task's 2021 facts: dual-arm, the robot mask only, a box found among the unmasked points."""
from spec2021 import MOBILE_MASKS, UNMASKED, TaskSpec, register_task

TASK = "ToyBox"
CATEGORY = "toy_box"

SPEC = register_task(TaskSpec(TASK, 2, MOBILE_MASKS, CATEGORY, "ToyBox", (UNMASKED,)))
