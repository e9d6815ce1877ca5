"""Score-sheet tables that need no simulator: solved per object family, and compare_runs' --by-object."""
import json

import pytest

from maniskill2021.evaluation.report import family_table, summarize
from maniskill2021.objects import procedural

DOOR = "OpenCabinetDoor-v0"


def episode(split: str, model_id: str, success: bool, env_id: str = DOOR) -> dict:
    return {"env_id": env_id, "split": split, "model_id": model_id, "success": success}


def test_family_table_counts_solved_episodes_per_family_and_run():
    il = [episode("train", "a", True), episode("train", "b", False), episode("test", "c", True)]
    dt = [episode("train", "a", False), episode("test", "c", True), episode("test", "c", True)]
    family = {"a": "single, bar", "b": "single, bar", "c": "double, knob"}
    lines = family_table([("il", il), ("dt", dt)], lambda ep: family[ep["model_id"]]).splitlines()
    assert lines[0] == "| task | split | family | il | dt |"
    assert lines[2] == "| OpenCabinetDoor | train | single, bar | 1/2 | 0/1 |"
    assert lines[3] == "| OpenCabinetDoor | test | double, knob | 1/1 | 2/2 |"  # train rows before test rows
    only_il = family_table([("il", il), ("dt", [])], lambda ep: family[ep["model_id"]]).splitlines()
    assert only_il[2].endswith("| 1/2 | - |")  # no episode of that family in a run: "-", not 0/0


def write_run(folder, episodes, config):
    folder.mkdir()
    (folder / "episodes.jsonl").write_text("".join(json.dumps(e) + "\n" for e in episodes))
    (folder / "results.json").write_text(json.dumps(dict(summarize(episodes), config=config)))


def test_compare_runs_by_object_names_layout_and_handle_styles_and_tells_same_policy_runs_apart(tmp_path, capsys):
    from tools import compare_runs

    train, test = (procedural.split_records(DOOR, split, 1)[0] for split in ("train", "test"))
    episodes = [episode("train", train["model_id"], True), episode("test", test["model_id"], False)]
    config = {"policy": "ensemble", "objects": "procedural", "splits_version": 1}
    write_run(tmp_path / "run_a", episodes, config)
    write_run(tmp_path / "run_b", episodes[:1], config)
    assert compare_runs.main([str(tmp_path / "run_a"), str(tmp_path / "run_b"), "--by-object",
                              "--out", str(tmp_path / "table.md"), "--html", str(tmp_path / "page")]) == 0
    text = (tmp_path / "table.md").read_text()
    assert text == capsys.readouterr().out
    styles = procedural.split_info(DOOR, "test", 1)[test["model_id"]]["target_links"]
    family = ", ".join([test["variation"]] + sorted({t["handle_style"] for t in styles}))
    assert f"| OpenCabinetDoor | test | {family} | 0/1 | - |" in text
    assert "| task | split | family | run_a | run_b |" in text  # both ran "ensemble": labelled by folder
    with pytest.raises(SystemExit, match="labels repeat"):
        compare_runs.main([str(tmp_path / "run_a"), str(tmp_path / "run_b"), "--labels", "x", "x",
                           "--html", str(tmp_path / "page")])
    with pytest.raises(SystemExit, match="no episodes.jsonl"):
        (tmp_path / "run_b" / "episodes.jsonl").unlink()
        compare_runs.main([str(tmp_path / "run_a"), str(tmp_path / "run_b"), "--by-object", "--html", str(tmp_path / "page")])
