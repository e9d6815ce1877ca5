"""Real models in PartNet-Mobility layout: the PartNet-Mobility models as downloaded by ManiSkill 3 ("partnet"),
and the real-object development set the kit converts from furniture other packages ship ("devset",
tools/make_real_objects.py).

For "partnet" the model lists are the meta json files mani-skill ships; the meshes are downloaded separately with
`python -m mani_skill.utils.download_asset partnet_mobility_<group>`. For "devset" both live under one folder,
$MS2021_DEVSET_DIR or <cache root>/devset: meta/info_<category>_train.json and dataset/<model id>/mobility.urdf.
Only a train split exists: the 2021 challenge's test objects were never released.
"""
from __future__ import annotations

import importlib.util
import json
import os
from functools import lru_cache
from pathlib import Path

from .generators import object_category

PARTNET_SPLITS = ("train",)
LAYOUT_SOURCES = ("partnet", "devset")
DEVSET_ENV = "MS2021_DEVSET_DIR"
# Preference order: convex-decomposed collisions load fastest and collide most faithfully.
URDF_CANDIDATES = ("mobility_cvx.urdf", "mobility_fixed.urdf", "mobility.urdf")
DATASET_SUBDIR = Path("partnet_mobility") / "dataset"


def download_command(category: str) -> str:
    group = object_category(category).download_group
    if group is None:
        return f"(category {category!r} has no PartNet-Mobility models to download)"
    return f"python -m mani_skill.utils.download_asset {group}"


def mani_skill_assets_dir() -> Path:
    # find_spec locates the package without importing it (importing mani_skill pulls in torch and more).
    spec = importlib.util.find_spec("mani_skill")
    if spec is None or spec.origin is None:
        raise FileNotFoundError("mani_skill is not installed; it ships the PartNet-Mobility model lists")
    return Path(spec.origin).parent / "assets"


def devset_dir() -> Path:
    if os.environ.get(DEVSET_ENV):
        return Path(os.environ[DEVSET_ENV])
    from ..cache import cache_root

    return cache_root() / "devset"


def meta_path(category: str, source: str = "partnet") -> Path:
    if source == "devset":
        return devset_dir() / "meta" / f"info_{category}_train.json"
    return mani_skill_assets_dir() / "partnet_mobility" / "meta" / f"info_{category}_train.json"


@lru_cache(maxsize=None)
def _meta(path: Path) -> dict:
    return json.loads(path.read_text())


def model_infos(category: str, source: str = "partnet") -> dict:
    path = meta_path(category, source)
    if not path.exists():
        if source == "devset":
            raise FileNotFoundError(f"development-set model list {path} not found: build the set with "
                                    "`make devset` (tools/make_real_objects.py)")
        raise FileNotFoundError(f"PartNet-Mobility model list {path} not found (is mani_skill installed?)")
    return _meta(path)


def check_split(split: str) -> None:
    if split not in PARTNET_SPLITS:
        raise ValueError(f"split {split!r} does not exist for the sources {list(LAYOUT_SOURCES)}: only "
                         f"{list(PARTNET_SPLITS)} is available (the ManiSkill 2021 test objects were never released); "
                         "use source='procedural' for a held-out test split")


def split_model_ids(category: str, split: str, source: str = "partnet") -> list[str]:
    check_split(split)
    return list(model_infos(category, source))


def dataset_dirs(source: str = "partnet") -> list[Path]:
    """Candidate dataset roots, most likely first.

    mani_skill 3 stores assets in $MS_ASSET_DIR/data (default ~/.maniskill/data); a tree that was laid out
    directly under $MS_ASSET_DIR is accepted as well.
    """
    if source == "devset":
        return [devset_dir() / "dataset"]
    root = os.environ.get("MS_ASSET_DIR")
    if root is None:
        return [Path.home() / ".maniskill" / "data" / DATASET_SUBDIR]
    return [Path(root) / "data" / DATASET_SUBDIR, Path(root) / DATASET_SUBDIR]


def find_urdf(category: str, model_id: str, source: str = "partnet") -> Path:
    searched = []
    for dataset in dataset_dirs(source):
        directory = dataset / model_id
        searched.append(directory)
        for name in URDF_CANDIDATES:
            if (directory / name).exists():
                return directory / name
    listed = " or ".join(str(p) for p in searched)
    if source == "devset":
        raise FileNotFoundError(f"development-set model {model_id} ({category}) not found at {listed}: build the "
                                "set with `make devset`")
    raise FileNotFoundError(f"PartNet-Mobility model {model_id} ({category}) not found at {listed}; "
                            f"download it with `{download_command(category)}` "
                            "(set MS_ASSET_DIR to choose where mani_skill stores assets)")


def model_entry(category: str, split: str, model_id: str, source: str = "partnet") -> tuple[Path, float, dict]:
    """(urdf path, loader scale, info entry) of one real model."""
    check_split(split)
    infos = model_infos(category, source)
    if model_id not in infos:
        ids = list(infos)
        raise ValueError(f"unknown {source} model id {model_id!r} for {category}; valid ids: {', '.join(ids)}")
    info = dict(infos[model_id])
    fixed_scale = object_category(category).partnet_scale
    scale = float(info.get("scale", 1.0)) if fixed_scale is None else fixed_scale
    info.setdefault("scale", scale)  # chair entries carry none; consumers can then always read info["scale"]
    return find_urdf(category, model_id, source), scale, info
