"""Scale-out: the same levels on a local 2-worker Ray cluster give the same episodes as the local backend."""
import json
from pathlib import Path

import pytest

from tools import local_eval

pytestmark = pytest.mark.slow  # episodes in the simulator or in subprocesses: `make test` only

ROOT = Path(__file__).resolve().parents[1]

pytest.importorskip("ray")


def episodes(out: Path) -> dict:
    eps = [json.loads(l) for l in (out / "episodes.jsonl").read_text().splitlines() if l.strip()]
    return {e["level"]: (e["model_id"], e["steps"], e["success"], e["final_agent_sha1"]) for e in eps}


def test_ray_backend_matches_local_backend(tmp_path):
    common = ["--policy", "random", "--tasks", "PushChair-v0", "--splits", "train", "--episodes", "2", "--max-steps", "8"]
    assert local_eval.main(common + ["--out", str(tmp_path / "local")]) == 0
    assert local_eval.main(common + ["--out", str(tmp_path / "ray"), "--ray", "local", "--workers", "2"]) == 0
    local, ray = episodes(tmp_path / "local"), episodes(tmp_path / "ray")
    assert sorted(local) == [1000, 1001] and local == ray
    assert all(v[3] for v in local.values())
