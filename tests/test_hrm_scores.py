"""Score guards: the shipped HRM, closed loop on a few of the evaluator's own levels of every task, must solve
them. A change that drops the HRM's score sheet fails here before it reaches `make eval`. Slow (~10 s an
episode); `make test-fast` leaves them out."""
import pytest

import maniskill2021
from maniskill2021.evaluation import load_policy, run_episode
from spec2021 import env_ids

# (split, level): the evaluator's first train level and first test level, both solved in the shipped score sheet
GUARDED_LEVELS = (("train", 1000), ("test", 2000))


@pytest.mark.slow
@pytest.mark.parametrize("env_id", env_ids())
def test_hrm_solves_guarded_levels(env_id):
    policy = load_policy("hrm", env_id)
    failures = []
    for split in dict(GUARDED_LEVELS):
        env = maniskill2021.make(env_id, obs_mode="pointcloud", split=split)
        try:
            for level in (lvl for s, lvl in GUARDED_LEVELS if s == split):
                result = run_episode(env, policy, env_id, split, level)
                assert result.error is None, result.traceback
                if not result.success:
                    failures.append((split, level, result.model_id, result.steps, result.failure))
        finally:
            env.close()
    assert not failures, f"the HRM no longer solves {env_id} at {failures}"
