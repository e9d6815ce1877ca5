"""tools/ship_members.py: a task's members move from a training folder into a weights folder, or nothing moves."""
import json
import shutil

import pytest

from submission.learned.checkpoints import WEIGHTS_DIR, WeightsError, members_for, read_manifest
from submission.learned.probe import PROBE_FILE, PROBE_STEPS
from tools.ship_members import ship


@pytest.fixture
def folders(tmp_path):
    shipped = tmp_path / "weights"
    shutil.copytree(WEIGHTS_DIR, shipped, ignore=shutil.ignore_patterns("recipes", ".*"))
    trained = tmp_path / "trained"
    trained.mkdir()
    door = members_for("OpenCabinetDoor", shipped)
    for entry in door:
        shutil.copy2(shipped / entry["file"], trained / entry["file"].replace("_s0", "_s1"))
    renamed = [dict(e, file=e["file"].replace("_s0", "_s1")) for e in door]
    (trained / "manifest.json").write_text(json.dumps({"members": renamed}))
    return shipped, trained


def test_shipping_replaces_the_tasks_members_and_records_only_its_probes(folders):
    shipped, trained = folders
    recorded = {"OpenCabinetDrawer": {"ensemble": [[0.25]]}}  # stands for another task's probes, recorded elsewhere
    (shipped / PROBE_FILE).write_text(json.dumps(recorded))
    before = sorted(m["file"] for m in members_for("OpenCabinetDoor", shipped))
    names = ship(trained, "OpenCabinetDoor-v0", shipped)
    assert names == [f.replace("_s0", "_s1") for f in before] and len(names) == len(before) >= 2
    door = [m["file"] for m in read_manifest(shipped)["members"] if m["task"] == "OpenCabinetDoor"]
    assert sorted(door) == names and not any((shipped / f).exists() for f in before)
    assert {m["task"] for m in read_manifest(shipped)["members"]} == {"OpenCabinetDoor", "OpenCabinetDrawer",
                                                                       "PushChair", "MoveBucket"}
    probes = json.loads((shipped / PROBE_FILE).read_text())
    assert probes["OpenCabinetDrawer"] == recorded["OpenCabinetDrawer"], "another task's probes were recomputed"
    assert set(probes["OpenCabinetDoor"]) >= {"il", "ensemble"} and len(probes["OpenCabinetDoor"]["ensemble"]) == PROBE_STEPS


def test_a_corrupt_member_is_refused_before_anything_changes(folders):
    shipped, trained = folders
    before = (shipped / "manifest.json").read_text()
    il = next(m["file"] for m in members_for("OpenCabinetDoor", trained) if m["kind"] == "il")
    (trained / il).write_bytes(b"not a checkpoint")
    with pytest.raises(WeightsError, match=il):
        ship(trained, "OpenCabinetDoor-v0", shipped)
    assert (shipped / "manifest.json").read_text() == before and not (shipped / il).exists()
