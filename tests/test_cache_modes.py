"""The caches are written by one user and read by another (an image baked as root, run as `evaluator` or any
`--user`): every cached file must be world-readable and every folder world-searchable."""
import os
import stat
from pathlib import Path

import pytest

from maniskill2021.objects import category_of, procedural
from maniskill2021.robots import assets


@pytest.fixture
def usual_umask():
    previous = os.umask(0o022)
    yield
    os.umask(previous)


def modes_below(root: Path) -> dict[str, int]:
    return {str(p.relative_to(root)): stat.S_IMODE(p.stat().st_mode) for p in root.rglob("*")}


def test_robot_asset_writes_are_world_readable(tmp_path, usual_umask):
    target = tmp_path / "robots" / "v3" / "simplified" / "mobile_panda_single_arm_0123.urdf"
    assets._atomic_write(target, b"<robot/>")  # the writer of both patched URDFs and simplified meshes
    assert stat.S_IMODE(target.stat().st_mode) == 0o644
    assert [p.name for p in target.parent.iterdir()] == [target.name], "no temporary file left behind"


def test_object_cache_is_world_readable(tmp_path, usual_umask):
    task = "PushChair"
    procedural.generate_model(category_of(task), procedural.split_records(task, "test")[0], tmp_path)
    procedural.write_split_info(task, "test", tmp_path)
    modes = modes_below(tmp_path)
    assert modes and all(mode & 0o444 == 0o444 for mode in modes.values()), modes
    assert all(modes[name] & 0o111 == 0o111 for name in modes if (tmp_path / name).is_dir()), modes
