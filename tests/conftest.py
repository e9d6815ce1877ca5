import os
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
os.environ.setdefault("XDG_RUNTIME_DIR", os.path.join(tempfile.gettempdir(), f"xdg-runtime-{os.getuid()}"))
os.makedirs(os.environ["XDG_RUNTIME_DIR"], exist_ok=True)
