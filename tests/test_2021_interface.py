"""A controller written only against the 2021 interface (tests/legacy/drawer_2021.py: raw indices, mask order,
finger semantics) runs unchanged and opens a drawer. Level 5 has a drawer handle within reach of the lift and
short enough (2.5 cm) for the vertically opened fingers to pass around it: on handles 7-10 cm tall that
controller's grasp is a matter of millimetres (levels 0-7: 5 of 8 with mani-skill 3.0.1's arm, 2 of 8 with the
2021 arm, docs/spec_2021.md §2.3), and this test checks the interface, not that grasp."""
import importlib.util
from pathlib import Path

import pytest

import maniskill2021

pytestmark = pytest.mark.slow  # episodes in the simulator or in subprocesses: `make test` only


def _load_legacy_controller():
    spec = importlib.util.spec_from_file_location("drawer_2021", Path(__file__).parent / "legacy" / "drawer_2021.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.UserPolicy


UserPolicy = _load_legacy_controller()


def test_2021_style_drawer_controller_succeeds_unchanged():
    env = maniskill2021.make("OpenCabinetDrawer-v0", obs_mode=UserPolicy("OpenCabinetDrawer-v0").obs_mode)
    policy = UserPolicy("OpenCabinetDrawer-v0")
    try:
        policy.reset()
        obs, _ = env.reset(seed=5)
        for _ in range(200):
            obs, _, terminated, truncated, info = env.step(policy.act(obs))
            if terminated or truncated:
                break
        assert terminated and info["eval_info"]["success"], (policy.stage, info["eval_info"])
        assert info["elapsed_steps"] < 150
    finally:
        env.close()
