"""The env side's handle on the 2021 agent-vector and action layouts.

The one definition is `submission/layout.py`, because a challenge entry ships without the simulator. It is
loaded here by file path under a private module name, so that an entry under evaluation that brings its own
`submission` package can neither shadow nor be shadowed by the kit's.
"""
from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

_NAME = "maniskill2021._submission_layout"
_PATH = Path(__file__).resolve().parents[1] / "submission" / "layout.py"


def _load():
    if _NAME in sys.modules:
        return sys.modules[_NAME]
    spec = importlib.util.spec_from_file_location(_NAME, _PATH)
    module = importlib.util.module_from_spec(spec)
    sys.modules[_NAME] = module
    spec.loader.exec_module(module)
    return module


_layout = _load()
ARM_SIDES = _layout.ARM_SIDES
ActionLayout = _layout.ActionLayout
AgentLayout = _layout.AgentLayout
MAX_EPISODE_STEPS = _layout.MAX_EPISODE_STEPS
TASK_ARMS = _layout.TASK_ARMS
TASK_MASKS = _layout.TASK_MASKS
action_layout = _layout.action_layout
agent_layout = _layout.agent_layout
task_name = _layout.task_name
