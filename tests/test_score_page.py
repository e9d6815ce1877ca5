"""The score report (index.html) on synthetic run folders: every picture and link it names exists, its numbers are
results.json's, every failed episode has its row, and a copied results folder still shows everything."""
import json
import shutil
from html.parser import HTMLParser
from pathlib import Path
from urllib.parse import unquote

import numpy as np
import pytest
from PIL import Image

from maniskill2021.evaluation import media
from maniskill2021.evaluation.page import RunView, failure_text, write_page
from maniskill2021.evaluation.report import summarize
from maniskill2021.objects import procedural
from tools import compare_runs, local_eval

DOOR, CHAIR = "OpenCabinetDoor-v0", "PushChair-v0"


class PageParts(HTMLParser):
    """The page's image sources, link targets, scored cells (data-split -> text) and failure rows."""

    def __init__(self):
        super().__init__()
        self.images, self.links, self.scores, self.failure_rows = [], [], {}, []
        self._split, self._in_failures, self._row = None, False, None

    def handle_starttag(self, tag, attrs):
        attrs = dict(attrs)
        if tag == "img":
            self.images.append(attrs["src"])
        if tag == "a":
            self.links.append(attrs["href"])
        if tag == "table":
            self._in_failures = attrs.get("class") == "failures"
        if tag == "tr" and self._in_failures:
            self._row = []
        if tag == "td":
            self._split = attrs.get("data-split")
            if self._row is not None:
                self._row.append("")

    def handle_endtag(self, tag):
        if tag == "tr" and self._row:
            self.failure_rows.append(self._row)
        if tag == "tr":
            self._row = None
        if tag == "table":
            self._in_failures = False

    def handle_data(self, data):
        if self._split:
            self.scores[self._split] = data.strip()
            self._split = None
        if self._row:
            self._row[-1] += data


def parse(page: Path) -> PageParts:
    parts = PageParts()
    parts.feed(page.read_text())
    return parts


def model(env_id: str, split: str, i: int = 0) -> str:
    return procedural.split_records(env_id, split, 1)[i]["model_id"]


def episode(env_id, split, level, success, **extra) -> dict:
    return {"env_id": env_id, "split": split, "level": level, "model_id": model(env_id, split), "success": success,
            "steps": 200 if not success else 80, "decision_ms_median": 2.0 + level % 7, **extra}


def synthetic_run(folder: Path) -> list[dict]:
    """Episodes of two tasks: solved ones, a failure with its picture and video, a crash with its picture, and a
    failure whose worker wrote no picture (e.g. a state-mode entry)."""
    folder.mkdir(parents=True)
    episodes = [episode(DOOR, "train", 1000, True), episode(DOOR, "train", 1001, False, failure="Close: gave up",
                                                            subtask="Grasp"),
                episode(DOOR, "test", 2000, True), episode(CHAIR, "train", 1000, True),
                episode(CHAIR, "test", 2000, False, error="RuntimeError: boom\nline 2\nline 3\nline 4\nline 5",
                        error_kind="crash", error_stage="act", decision_ms_median=None, steps=3),
                episode(CHAIR, "test", 2001, False)]
    for ep in episodes[1], episodes[4]:
        picture = np.full((160, 400, 3), 90, np.uint8)
        ep["thumbnail"] = media.write_thumbnail(folder, ep["env_id"], ep["split"], ep["level"], [picture] * 3)
    video = folder / media.video_name(DOOR, "train", 1001)
    video.parent.mkdir()
    video.write_bytes(b"not really an mp4")
    return episodes


def write_synthetic_run(folder: Path, policy: str = "ensemble") -> dict:
    episodes = synthetic_run(folder)
    (folder / "episodes.jsonl").write_text("".join(json.dumps(e) + "\n" for e in episodes))
    config = {"policy": policy, "objects": "procedural", "splits_version": 1, "levels": "evaluator",
              "solution_dir": None, "object_draws": None}
    return local_eval.write_reports(folder, episodes, config)


def assert_every_reference_exists(page: Path) -> PageParts:
    parts = parse(page)
    assert parts.images and parts.links
    for ref in parts.images + parts.links:
        assert not ref.startswith(("/", "file:", "http")), f"not a relative link: {ref}"
        assert (page.parent / unquote(ref)).exists(), f"{page.name} names {ref}, which is missing"
    return parts


def test_run_page_shows_results_json_numbers_pictures_and_one_row_per_failed_episode(tmp_path):
    run = tmp_path / "results" / "eval"
    summary = write_synthetic_run(run)
    page = run / "index.html"
    parts = assert_every_reference_exists(page)
    results = json.loads((run / "results.json").read_text())
    assert results["per_split"] == summary["per_split"]
    shown = {key: float(text) for key, text in parts.scores.items() if text != "-"}
    assert shown == {**{k: round(v, 3) for k, v in results["per_split"].items()}, "final": round(results["final_score"], 3)}
    assert parts.scores[f"{DOOR}/train"] == "0.500" and parts.scores["final"] == f"{results['final_score']:.3f}"
    assert len(parts.failure_rows) == 3  # the door failure, the chair crash, the chair failure without a picture
    crash = next(r for r in parts.failure_rows if "crashed" in "".join(r))
    assert "crashed in act: RuntimeError: boom" in "".join(crash) and "line 5" not in "".join(crash)
    thumbs = [src for src in parts.images if src.startswith(media.THUMBNAIL_DIR)]
    assert len(thumbs) == 2 and "videos/OpenCabinetDoor-v0_train_1001.mp4" in parts.links
    assert {"report/scores.png", "report/distributions.png"} <= set(parts.images)
    # the page is made from the records alone: a resumed run that wrote the same records writes the same page
    before = page.read_text()
    local_eval.write_reports(run, [json.loads(line) for line in (run / "episodes.jsonl").read_text().splitlines()],
                             results["config"])
    assert page.read_text() == before


def test_family_table_on_the_page_counts_per_family_and_uses_the_family_a_worker_recorded(tmp_path):
    run = tmp_path / "eval"
    write_synthetic_run(run)
    text = (run / "index.html").read_text()
    variation = procedural.split_records(DOOR, "train", 1)[0]["variation"]
    assert variation in text and ">1/2<" in text  # the door's train family: 1 of its 2 episodes solved
    recorded = [dict(episode(DOOR, "test", 2005, False), object_family="as the worker saw it")]
    write_page(tmp_path / "recorded", [RunView("x", tmp_path / "recorded", summarize(recorded), recorded)])
    assert "<td>as the worker saw it</td>" in (tmp_path / "recorded" / "index.html").read_text()


def test_compare_page_links_into_each_run_and_survives_a_copy(tmp_path):
    results = tmp_path / "results"
    write_synthetic_run(results / "eval_il", "il")
    write_synthetic_run(results / "eval_dt", "dt")
    assert compare_runs.main([str(results / "eval_il"), str(results / "eval_dt"),
                              "--html", str(results / "compare")]) == 0
    parts = assert_every_reference_exists(results / "compare" / "index.html")
    assert any(src.startswith("../eval_il/thumbnails/") for src in parts.images)
    assert len(parts.failure_rows) == 6 and {r[0] for r in parts.failure_rows} == {"il", "dt"}
    copied = tmp_path / "elsewhere" / "results"
    shutil.copytree(results, copied)
    shutil.rmtree(results)
    assert_every_reference_exists(copied / "compare" / "index.html")
    assert_every_reference_exists(copied / "eval_il" / "index.html")


def test_a_page_needs_a_run():
    with pytest.raises(ValueError, match="at least one run"):
        write_page(Path("unused"), [])


def test_failure_text_says_why():
    assert failure_text({"success": False, "failure": "Close: gave up"}) == "Close: gave up"
    assert failure_text({"success": False, "steps": 200}) == "no success in 200 steps"
    assert failure_text({"success": False, "error": "x", "error_kind": "timeout", "error_stage": "act"}) == \
        "timed out in act: x"


def test_thumbnail_is_the_cameras_side_by_side_shrunk_and_none_without_pictures(tmp_path):
    cams = [np.full((160, 400, 3), v, np.uint8) for v in (10, 20, 30)]
    name = media.write_thumbnail(tmp_path, DOOR, "test", 2003, cams)
    assert name == "thumbnails/OpenCabinetDoor-v0_test_2003.png"
    image = np.asarray(Image.open(tmp_path / name))
    assert image.shape == (160, 1200, 3) and image[0, 0, 0] == 10 and image[0, -1, 0] == 30  # three cameras, unshrunk
    wide = [np.zeros((100, 1000, 3), np.uint8)] * 2
    assert np.asarray(Image.open(tmp_path / media.write_thumbnail(tmp_path, DOOR, "test", 2005, wide))).shape == (50, 1000, 3)
    assert media.write_thumbnail(tmp_path, DOOR, "test", 2004, []) is None
    assert media.camera_strip([np.zeros((4, 5, 3), np.uint8), np.zeros((2, 5, 3), np.uint8)]).shape == (4, 10, 3)
    with pytest.raises(ValueError, match="no camera pictures"):
        media.camera_strip([])


def test_a_page_that_cannot_be_written_costs_only_the_page(tmp_path, monkeypatch, capsys):
    from maniskill2021.evaluation import page

    monkeypatch.setattr(page, "plot_scores", lambda runs, path: 1 / 0)
    write_synthetic_run(tmp_path / "eval")
    assert (tmp_path / "eval" / "results.json").exists() and not (tmp_path / "eval" / "index.html").exists()
    assert "score page" in capsys.readouterr().err
