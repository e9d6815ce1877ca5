import os
import shutil
import tempfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
os.environ.setdefault("XDG_RUNTIME_DIR", os.path.join(tempfile.gettempdir(), f"xdg-runtime-{os.getuid()}"))
os.makedirs(os.environ["XDG_RUNTIME_DIR"], exist_ok=True)


@pytest.fixture
def open_tmp_path():
    """A temporary folder that every user may enter (pytest's tmp_path is private to this user): an entry run by the
    evaluator under a uid of its own sees only such folders, and what lies beside its own folder in a private one is
    hidden from it."""
    folder = Path(tempfile.mkdtemp(prefix="ms2021-test-"))
    folder.chmod(0o755)
    yield folder
    shutil.rmtree(folder, ignore_errors=True)


def writable_by_all(folder: Path) -> Path:
    """`folder`, made (if needed) and writable by every user: where an entry's uid may leave what a test reads."""
    folder.mkdir(parents=True, exist_ok=True)
    folder.chmod(0o777)
    return folder
