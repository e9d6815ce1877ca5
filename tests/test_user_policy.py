"""The UserPolicy contract: 2021 names, obs_mode, config dispatch, clear construction errors, safe fallback."""
import json
import logging

import numpy as np
import pytest

import submission.user_policy as up
from spec2021 import TASKS, action_layout, env_ids
from submission import UserPolicy
from submission.policies import PolicyKind, register_policy, unregister_policy


class ScriptedImpl:
    """Stands in for a policy: returns a fixed action, or raises on demand."""

    def __init__(self, env_name):
        self.dim = action_layout(env_name).dim
        self.raise_next = False
        self.resets = 0

    def reset(self):
        self.resets += 1

    def act(self, obs):
        if self.raise_next:
            raise KeyError("pointcloud")
        a = np.full(self.dim, 2.0, dtype=np.float64)  # out of range on purpose: UserPolicy clips
        a[action_layout("PushChair").finger_dims if self.dim == 22 else [11, 12]] = -1.0
        return a


@pytest.fixture
def scripted():
    register_policy(PolicyKind("scripted", ScriptedImpl))
    yield "scripted"
    unregister_policy("scripted")


@pytest.mark.parametrize("env_name", list(env_ids()))
def test_contract_for_every_task(env_name, scripted):
    p = UserPolicy(env_name, policy=scripted)
    assert p.obs_mode == "pointcloud"
    p.reset()
    a = p.act({})
    assert a.dtype == np.float32 and a.shape == (action_layout(env_name).dim,)
    assert a.min() >= -1 and a.max() <= 1


def test_config_file_selects_the_policy(tmp_path, scripted):
    cfg = tmp_path / "config.json"
    cfg.write_text(json.dumps({"policies": {"PushChair": "scripted"}}))
    assert UserPolicy("PushChair-v0", config_path=cfg).policy_name == "scripted"
    assert UserPolicy("MoveBucket-v0", config_path=cfg).policy_name == "hrm"  # not listed: its HRM
    cfg.write_text(json.dumps({"policies": {"PushChair": 3}}))
    with pytest.raises(RuntimeError, match="not a policy name"):
        UserPolicy("PushChair-v0", config_path=cfg)
    cfg.write_text(json.dumps({"policies": ["hrm"]}))
    with pytest.raises(RuntimeError, match="no valid 'policies' table"):
        UserPolicy("PushChair-v0", config_path=cfg)
    with pytest.raises(RuntimeError, match="missing"):
        UserPolicy("MoveBucket-v0", config_path=tmp_path / "nope.json")


def test_shipped_config_names_a_known_policy_for_every_task():
    for task in TASKS:
        assert up.configured_policy(task) in up.available_policies()


def test_unknown_names_fail_at_construction():
    with pytest.raises(ValueError, match="unknown task"):
        UserPolicy("OpenCabinetWindow-v0")
    with pytest.raises(ValueError, match="unknown policy 'dreamer'"):
        UserPolicy("PushChair-v0", policy="dreamer")


def test_learned_policy_without_weights_fails_at_construction(monkeypatch, tmp_path):
    import submission.learned.ensemble as ensemble

    monkeypatch.setattr(ensemble, "WEIGHTS_DIR", tmp_path)
    with pytest.raises(RuntimeError, match="manifest"):
        UserPolicy("PushChair-v0", policy="ensemble")
    (tmp_path / "manifest.json").write_text('{"members": []}')
    with pytest.raises(RuntimeError, match="no members of kind dt for PushChair"):
        UserPolicy("PushChair-v0", policy="dt")


def test_errors_inside_an_episode_give_the_safe_action_and_one_warning(scripted, caplog):
    p = UserPolicy("PushChair-v0", policy=scripted)
    p.reset()
    first = p.act({})
    p.impl.raise_next = True
    with caplog.at_level(logging.WARNING, logger="submission"):
        safe = [p.act({"agent": np.full(68, np.nan)}) for _ in range(3)]
    assert len([r for r in caplog.records if "safe action" in r.message]) == 1
    assert p.fallbacks == 3
    lay = action_layout("PushChair")
    for a in safe:
        assert np.all(a[[i for i in range(22) if i not in lay.finger_dims]] == 0)
        assert np.array_equal(a[lay.finger_dims], first[lay.finger_dims])  # keeps the grasp it had
    p.reset()
    assert p.fallbacks == 0


def test_invalid_action_from_the_policy_falls_back(scripted, monkeypatch):
    p = UserPolicy("MoveBucket-v0", policy=scripted)
    monkeypatch.setattr(p.impl, "act", lambda obs: np.zeros(5))
    assert p.act({}).shape == (22,) and p.fallbacks == 1


@pytest.mark.slow  # a fresh process that imports torch
def test_the_kits_policies_register_again_after_its_submission_modules_are_dropped():
    """The evaluator drops the kit's `submission` modules when an entry ships a package of that name; importing the
    kit again must find its policies again (registries are filled on import, not remembered)."""
    import subprocess
    import sys

    code = ("import sys\nfrom submission.policies import policy_kind\npolicy_kind('hrm')\n"
            "for m in [m for m in sys.modules if m == 'submission' or m.startswith('submission.')]:\n"
            "    del sys.modules[m]\n"
            "from submission.policies import policy_kind\nprint(policy_kind('hrm').name, policy_kind('ensemble').name)\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0 and proc.stdout.split() == ["hrm", "ensemble"], proc.stderr[-2000:]
