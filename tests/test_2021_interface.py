"""A controller written only against the 2021 interface (tests/legacy/drawer_2021.py: raw indices, mask order,
finger semantics) runs unchanged and opens a drawer. Level 3 has a drawer handle within reach of the lift."""
import sys
from pathlib import Path

import maniskill2021

sys.path.insert(0, str(Path(__file__).parent / "legacy"))
from drawer_2021 import UserPolicy  # noqa: E402


def test_2021_style_drawer_controller_succeeds_unchanged():
    env = maniskill2021.make("OpenCabinetDrawer-v0", obs_mode=UserPolicy("OpenCabinetDrawer-v0").obs_mode)
    policy = UserPolicy("OpenCabinetDrawer-v0")
    try:
        policy.reset()
        obs, _ = env.reset(seed=3)
        for _ in range(200):
            obs, _, terminated, truncated, info = env.step(policy.act(obs))
            if terminated or truncated:
                break
        assert terminated and info["eval_info"]["success"], (policy.stage, info["eval_info"])
        assert info["elapsed_steps"] < 150
    finally:
        env.close()
