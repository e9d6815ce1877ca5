"""Where generated files live (patched URDFs, simplified meshes, procedural objects). Never inside site-packages."""
from __future__ import annotations

import os
from pathlib import Path


def cache_root() -> Path:
    root = os.environ.get("MS2021_CACHE")
    return Path(root) if root else Path.home() / ".cache" / "maniskill2021"
