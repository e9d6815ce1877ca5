"""2021 entries run unchanged: old `gym` with the 2021 ids, the 2021 env API, `import mani_skill.env`.

The entries under tests/entries/ are written against the 2021 documentation, not against this kit."""
import csv
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

pytestmark = pytest.mark.slow  # episodes in the simulator or in subprocesses: `make test` only

ROOT = Path(__file__).resolve().parents[1]
ENTRIES = ROOT / "tests" / "entries"
ENTRIES_2021 = ["gym_random", "set_env_mode", "mani_skill_env", "own_env_4tuple"]
# Both command lines import an entry through one path (maniskill2021/evaluation/entries.py), so each 2021 style is
# played on one of them, and one style on both.
ON_LOCAL_EVAL = ["gym_random", "set_env_mode"]
ON_EVALUATE_POLICY = ["mani_skill_env", "own_env_4tuple", "gym_random"]


@pytest.fixture
def api2021():
    from maniskill2021.api2021.imports import install_2021_imports, uninstall_2021_imports

    install_2021_imports()
    yield
    uninstall_2021_imports()


def run_python(code_or_args, cwd, pythonpath=None):
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    if pythonpath:
        env["PYTHONPATH"] = str(pythonpath)
    args = ["-c", code_or_args] if isinstance(code_or_args, str) else list(map(str, code_or_args))
    return subprocess.run([sys.executable, *args], cwd=cwd, env=env, capture_output=True, text=True, timeout=600)


def test_plain_import_needs_no_gym_and_adds_no_mani_skill_env():
    proc = run_python(
        "import sys, maniskill2021, maniskill2021.evaluation, maniskill2021.api2021.imports\n"
        "assert 'gym' not in sys.modules, 'maniskill2021 imported gym'\n"
        "try:\n    import mani_skill.env\nexcept ModuleNotFoundError:\n    print('NO-ALIAS')\n", ROOT)
    assert proc.returncode == 0 and "NO-ALIAS" in proc.stdout, proc.stderr[-2000:]


def test_gym_make_gives_a_lazy_env_with_the_2021_api(api2021):
    import gym

    start = time.perf_counter()
    env = gym.make("OpenCabinetDrawer-v0", obs_mode="state")
    made_in = time.perf_counter() - start
    try:
        assert isinstance(env, gym.Env) and env._env is None, "gym.make must build no simulator"
        assert made_in < 1.0, f"gym.make took {made_in:.2f} s"
        assert isinstance(env.action_space, gym.spaces.Box) and env.action_space.shape == (13,)
        assert env.action_space.dtype == np.float32 and env.obs_mode == "state" and env.reward_type == "dense"
        with pytest.raises(RuntimeError, match="reset"):
            env.step(env.action_space.sample())
        with pytest.raises(ValueError, match="obs_mode"):
            env.set_env_mode(obs_mode="depth")
        with pytest.raises(ValueError, match="reward_type"):
            env.set_env_mode(reward_type="shaped")
        obs = env.reset(level=3)
        assert env.level == 3 and isinstance(obs, np.ndarray) and env.observation_space.contains(obs.astype(np.float32))
        assert isinstance(env.observation_space, gym.spaces.Box)
        result = env.step(env.action_space.sample())
        assert len(result) == 4 and isinstance(result[2], bool) and "eval_info" in result[3]
        assert np.isfinite(result[1])
        env.set_env_mode(obs_mode="pointcloud", reward_type="sparse")  # a new mode: the next reset rebuilds
        assert env._env is None and (env.obs_mode, env.reward_type) == ("pointcloud", "sparse")
        with pytest.raises(RuntimeError, match="reset"):
            env.step(env.action_space.sample())
        env.seed(7)
        assert env.seed(7) == [7]
    finally:
        env.close()
    with pytest.raises(gym.error.Error):
        gym.make("OpenCabinetWindow-v0")


def test_2021_observation_space_is_made_of_gym_spaces(api2021):
    import gym
    import gymnasium

    from maniskill2021.api2021.env import to_gym_space

    ours = gymnasium.spaces.Dict({"agent": gymnasium.spaces.Box(-np.inf, np.inf, (38,), np.float32),
                                  "pointcloud": gymnasium.spaces.Dict({"seg": gymnasium.spaces.MultiBinary([5, 3])})})
    theirs = to_gym_space(ours)
    assert isinstance(theirs, gym.spaces.Dict) and isinstance(theirs["agent"], gym.spaces.Box)
    assert theirs["agent"].shape == (38,) and isinstance(theirs["pointcloud"]["seg"], gym.spaces.MultiBinary)


def test_mani_skill_env_alias_registers_the_ids_and_leaves_mani_skill_alone(api2021):
    import gym
    import mani_skill.env  # noqa: F401
    import mani_skill.envs  # ManiSkill3's own subpackage is untouched

    assert set(mani_skill.env.ENV_IDS) <= set(gym.envs.registry)
    assert Path(mani_skill.__file__).parent.name == "mani_skill"


def scores_of_local_eval(out: Path) -> list[dict]:
    return [json.loads(line) for line in (out / "episodes.jsonl").read_text().splitlines() if line.strip()]


def test_every_2021_style_is_played_on_a_command_line():
    assert set(ON_LOCAL_EVAL) | set(ON_EVALUATE_POLICY) == set(ENTRIES_2021)


# In this process, as the other evaluator tests: the entry runs in a process of its own either way, and a warm env
# side serves these runs (tests/conftest.py).
@pytest.mark.parametrize("entry", ON_LOCAL_EVAL)
def test_2021_entry_runs_unchanged_on_local_eval(entry, tmp_path):
    from tools import local_eval

    out = tmp_path / "run"
    assert local_eval.main(["--solution-dir", str(ENTRIES / entry), "--tasks", "OpenCabinetDrawer-v0", "--splits",
                            "test", "--episodes", "1", "--max-steps", "5", "--out", str(out)]) == 0
    episodes = scores_of_local_eval(out)
    assert len(episodes) == 1 and episodes[0]["error"] is None, episodes[0].get("traceback")
    assert episodes[0]["steps"] == 5 and not episodes[0]["success"]


@pytest.mark.parametrize("entry", ON_EVALUATE_POLICY)
def test_2021_entry_runs_unchanged_on_evaluate_policy(entry, tmp_path, monkeypatch):
    from tools import evaluate_policy

    monkeypatch.chdir(tmp_path)  # where the 2021 command line writes its files by default
    monkeypatch.setenv("PYTHONPATH", str(ENTRIES / entry))
    assert evaluate_policy.main(["--env", "OpenCabinetDrawer-v0", "--split", "test", "--level-list", "2000",
                                 "--max-steps", "5"]) == 0
    assert not (tmp_path / "error.log").exists(), (tmp_path / "error.log").read_text()
    with open(tmp_path / "eval_results.csv") as f:
        header, row = list(csv.reader(f))
    assert row[header.index("success")] == "0.0000"


def test_a_2021_entry_gets_numpy_1_20_names_in_its_own_process_only(tmp_path, monkeypatch):
    from tools import evaluate_policy, local_eval

    entry = ENTRIES / "numpy_1_20"
    source = (entry / "user_solution.py").read_text().splitlines()
    line = next(i for i, text in enumerate(source, 1) if "astype(np.int)" in text)
    out = tmp_path / "run"
    assert local_eval.main(["--solution-dir", str(entry), "--tasks", "OpenCabinetDrawer-v0", "--splits", "train",
                            "--episodes", "1", "--out", str(out)]) == 0
    [episode] = scores_of_local_eval(out)
    assert episode["success"], episode  # as on numpy 1.20: the kit's policy behind it opens the drawer
    assert episode["numpy_removed_names"] == [f"np.int at {entry / 'user_solution.py'}:{line}"]
    assert f"`np.int at {entry / 'user_solution.py'}:{line}`" in (out / "results.md").read_text()
    # what it printed, though it hides every error: its line, and its warning counted
    assert "numpy_1_20 entry playing OpenCabinetDrawer-v0" in episode["entry_output"], episode["entry_output"]
    assert episode["entry_warnings"] == 1 and episode["entry_output_lines"] >= 3
    assert "| OpenCabinetDrawer-v0/train | 1 of 1 |" in (out / "results.md").read_text()
    assert not hasattr(np, "int"), "the evaluator's own process must not get the removed names"
    monkeypatch.setenv("PYTHONPATH", str(entry))  # the 2021 command line: the same names, recorded its own way
    result, errors = tmp_path / "eval_results.csv", tmp_path / "error.log"
    assert evaluate_policy.main(["--env", "OpenCabinetDrawer-v0", "--split", "train", "--level-list", "1000",
                                 "--max-steps", "5", "--result-path", str(result), "--error-path", str(errors)]) == 0
    with open(result) as f:
        header, row = list(csv.reader(f))
    assert row[header.index("success")] == "0.0000"  # 5 steps: played, not yet opened
    assert "The entry used names numpy removed since 1.20 (answered with their 1.20 meaning): np.int at" in errors.read_text()
    printed = (tmp_path / "entry_output.log").read_text()
    assert "What the entry printed on OpenCabinetDrawer-v0 level 1000 (3 lines, 1 Python warnings):\nnumpy_1_20 entry " \
        "playing OpenCabinetDrawer-v0" in printed, printed


def test_numpy_1_20_names_mean_what_they_meant():
    import subprocess

    code = ("import numpy as np\nfrom maniskill2021.api2021 import numpy120\nnumpy120.install()\n"
            "assert np.array([1.7]).astype(np.int).dtype.kind == 'i' and np.float is float and np.object is object\n"
            "assert np.isnan(np.NaN) and np.asscalar(np.array([3])) == 3 and np.product([2, 3]) == 6\n"
            "assert np.alltrue([True]) and np.float_ is np.float64 and np.Inf == float('inf')\n"
            "try:\n    np.no_such_name\nexcept AttributeError:\n    pass\nelse:\n    raise SystemExit('no error')\n"
            "print(numpy120.uses())\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip().startswith("['np.int at <string>:4', 'np.float at <string>:4'")


VENV_2021_PYTHON = ROOT / ".venv-2021" / "bin" / "python"


def test_a_2021_entry_runs_on_the_interpreter_it_is_given(tmp_path, monkeypatch):
    """`make venv-2021` (numpy 1.23.5) as the entry's interpreter: the entry's own numpy answers np.int, so the kit
    has no removed name to record, and the entry plays as it did in 2021, through both command lines."""
    from tools import evaluate_policy, local_eval

    assert VENV_2021_PYTHON.exists(), "run `make venv-2021` (make test builds it)"
    entry, out = ENTRIES / "numpy_1_20", tmp_path / "run"
    assert local_eval.main(["--solution-dir", str(entry), "--entry-python", str(VENV_2021_PYTHON), "--tasks",
                            "OpenCabinetDrawer-v0", "--splits", "train", "--episodes", "1", "--out", str(out)]) == 0
    [episode] = scores_of_local_eval(out)
    assert episode["success"], episode
    assert "on numpy 1.23.5" in episode["entry_output"] and episode["numpy_removed_names"] == []
    assert json.loads((out / "results.json").read_text())["config"]["entry_python"]["numpy"] == "1.23.5"
    monkeypatch.setenv("PYTHONPATH", str(entry))
    result, errors = tmp_path / "eval_results.csv", tmp_path / "error.log"
    assert evaluate_policy.main(["--env", "OpenCabinetDrawer-v0", "--split", "train", "--level-list", "1000",
                                 "--max-steps", "3", "--entry-python", str(VENV_2021_PYTHON),
                                 "--result-path", str(result), "--error-path", str(errors)]) == 0
    assert "playing OpenCabinetDrawer-v0 on numpy 1.23.5" in (tmp_path / "entry_output.log").read_text()


@pytest.mark.parametrize("make_python, message", [
    (lambda d: d / "missing", "no executable file there"),
    (lambda d: _script(d / "fails", "echo 'No module named numpy' >&2; exit 1"),
     "needs numpy and gymnasium: No module named numpy"),
    (lambda d: _script(d / "silent", "exit 0"), "did not answer as a Python interpreter does"),
])
def test_an_unusable_entry_python_is_refused_before_any_episode(tmp_path, capsys, make_python, message):
    from tools import local_eval

    with pytest.raises(SystemExit) as exit_info:
        local_eval.main(["--solution-dir", str(ENTRIES / "numpy_1_20"), "--entry-python", str(make_python(tmp_path)),
                         "--out", str(tmp_path / "run")])
    assert exit_info.value.code == 2 and message in capsys.readouterr().err
    assert not (tmp_path / "run").exists()


def _script(path: Path, body: str) -> Path:
    path.write_text(f"#!/bin/sh\n{body}\n")
    path.chmod(0o755)
    return path
