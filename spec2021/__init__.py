"""The 2021 challenge as data: the task registry and the agent-vector / action layouts.

Pure Python and numpy, no simulator: the env side (`maniskill2021`) and a shipped entry (`submission`, which
is packed together with this package) both import it, so the two sides cannot disagree on a layout.
"""
from .layout import (
                     ARM_JOINT_SPEED,
                     ARM_JOINTS,
                     ARM_SIDES,
                     BASE_LINEAR_SPEED,
                     BASE_YAW_RATE,
                     DUAL_ARM_ACTION,
                     DUAL_ARM_AGENT,
                     ENV_STEP_HZ,
                     FINGER_CLOSE,
                     FINGER_OPEN,
                     FINGER_TARGET_RANGE,
                     FINGERS_PER_ARM,
                     HEIGHT_SPEED,
                     MAX_EPISODE_STEPS,
                     SINGLE_ARM_ACTION,
                     SINGLE_ARM_AGENT,
                     ActionLayout,
                     AgentLayout,
)
from .tasks import (
                     CABINET_MASKS,
                     MOBILE_MASKS,
                     ROBOT_MASK,
                     TASKS,
                     UNMASKED,
                     ColourMarker,
                     TaskSpec,
                     action_layout,
                     agent_layout,
                     colour_marker,
                     env_ids,
                     leaderboard_order,
                     register_task,
                     shares_observations_and_actions,
                     task_masks,
                     task_name,
                     task_spec,
                     unregister_task,
)

__all__ = ["ARM_JOINT_SPEED", "ARM_JOINTS", "ARM_SIDES", "BASE_LINEAR_SPEED", "BASE_YAW_RATE", "DUAL_ARM_ACTION",
           "DUAL_ARM_AGENT", "FINGER_CLOSE", "FINGER_OPEN", "FINGER_TARGET_RANGE", "FINGERS_PER_ARM", "HEIGHT_SPEED",
           "ENV_STEP_HZ", "MAX_EPISODE_STEPS", "SINGLE_ARM_ACTION", "SINGLE_ARM_AGENT", "ActionLayout", "AgentLayout",
           "TaskSpec", "ColourMarker", "TASKS", "CABINET_MASKS", "MOBILE_MASKS", "ROBOT_MASK",
           "UNMASKED", "action_layout", "agent_layout", "colour_marker", "env_ids", "leaderboard_order", "register_task",
           "shares_observations_and_actions",
           "task_masks", "task_name", "task_spec", "unregister_task"]
