"""tools/ship_members.py: a task's members move from a training folder into a weights folder, or nothing moves."""
import json
import shutil

import pytest

from submission.learned.checkpoints import WEIGHTS_DIR, WeightsError, members_for, read_manifest
from submission.learned.probe import PROBE_FILE, PROBE_STEPS
from submission.learned.recipes import ROOT
from tools.ship_members import ship


@pytest.fixture
def folders(tmp_path):
    shipped = tmp_path / "weights"
    shutil.copytree(WEIGHTS_DIR, shipped, ignore=shutil.ignore_patterns("recipes", ".*"))
    trained = tmp_path / "trained"
    trained.mkdir()
    chair = members_for(TASK, shipped)
    for entry in chair:
        shutil.copy2(shipped / entry["file"], trained / entry["file"].replace("_s0", "_s1"))
    renamed = [dict(e, file=e["file"].replace("_s0", "_s1")) for e in chair]
    (trained / "manifest.json").write_text(json.dumps({"members": renamed}))
    return shipped, trained


TASK = "PushChair"  # a task that ships an IL and the DT that starts from it


def test_shipping_replaces_the_tasks_members_and_records_only_its_probes(folders):
    shipped, trained = folders
    recorded = {"OpenCabinetDrawer": {"ensemble": [[0.25]]}}  # stands for another task's probes, recorded elsewhere
    (shipped / PROBE_FILE).write_text(json.dumps(recorded))
    before = sorted(m["file"] for m in members_for(TASK, shipped))
    names = ship(trained, "PushChair-v0", shipped)
    assert names == [f.replace("_s0", "_s1") for f in before] and len(names) == len(before) >= 2
    chair = [m["file"] for m in read_manifest(shipped)["members"] if m["task"] == TASK]
    assert sorted(chair) == names and not any((shipped / f).exists() for f in before)
    assert {m["task"] for m in read_manifest(shipped)["members"]} == {"OpenCabinetDoor", "OpenCabinetDrawer",
                                                                       "PushChair", "MoveBucket"}
    probes = json.loads((shipped / PROBE_FILE).read_text())
    assert probes["OpenCabinetDrawer"] == recorded["OpenCabinetDrawer"], "another task's probes were recomputed"
    assert set(probes[TASK]) >= {"il", "ensemble"} and len(probes[TASK]["ensemble"]) == PROBE_STEPS


def test_a_corrupt_member_is_refused_before_anything_changes(folders):
    shipped, trained = folders
    before = (shipped / "manifest.json").read_text()
    il = next(m["file"] for m in members_for(TASK, trained) if m["kind"] == "il")
    (trained / il).write_bytes(b"not a checkpoint")
    with pytest.raises(WeightsError, match=il):
        ship(trained, "PushChair-v0", shipped)
    assert (shipped / "manifest.json").read_text() == before and not (shipped / il).exists()


def test_a_member_its_recipe_does_not_ship_stays_behind(folders, tmp_path):
    shipped, trained = folders
    manifest = read_manifest(trained)
    recipe = json.loads((ROOT / manifest["members"][0]["recipe"]["path"]).read_text())
    il = next(m for m in recipe["members"] if m["kind"] == "il")
    il["ship"] = False  # the DT alone chosen: its IL was trained as its start only
    (tmp_path / "recipe.json").write_text(json.dumps(recipe))
    for entry in manifest["members"]:
        entry["recipe"]["path"] = str(tmp_path / "recipe.json")
    (trained / "manifest.json").write_text(json.dumps(manifest))
    names = ship(trained, "PushChair-v0", shipped)
    dt = [m["file"] for m in manifest["members"] if m["kind"] == "dt"]
    assert names == dt and [m["file"] for m in members_for(TASK, shipped)] == dt
    assert not (shipped / il["file"].replace("_s0", "_s1")).exists()


def test_a_member_without_a_recipe_is_refused(folders):
    shipped, trained = folders
    manifest = read_manifest(trained)
    del manifest["members"][0]["recipe"]
    (trained / "manifest.json").write_text(json.dumps(manifest))
    with pytest.raises(WeightsError, match="names no recipe"):
        ship(trained, "PushChair-v0", shipped)


def test_a_member_its_recipe_ships_but_the_training_folder_lacks_is_refused(folders):
    shipped, trained = folders
    before = (shipped / "manifest.json").read_text()
    manifest = read_manifest(trained)
    dt = next(m for m in manifest["members"] if m["kind"] == "dt")
    manifest["members"] = [m for m in manifest["members"] if m is not dt]
    (trained / "manifest.json").write_text(json.dumps(manifest))
    with pytest.raises(WeightsError, match=f"ships .*{dt['recipe']['member']}.* does not list"):
        ship(trained, "PushChair-v0", shipped)
    assert (shipped / "manifest.json").read_text() == before


def test_a_member_its_recipe_does_not_name_is_refused_with_its_file(folders):
    shipped, trained = folders
    before = (shipped / "manifest.json").read_text()
    manifest = read_manifest(trained)
    manifest["members"][0]["recipe"]["member"] = "renamed_since_s0.pt"  # the recipe changed after training
    (trained / "manifest.json").write_text(json.dumps(manifest))
    with pytest.raises(WeightsError, match=f"^{manifest['members'][0]['file']}: .*renamed_since_s0.pt"):
        ship(trained, "PushChair-v0", shipped)
    assert (shipped / "manifest.json").read_text() == before
