"""Run-time patched copies of the mobile-Panda URDFs that mani-skill 3.0.1 ships.

The shipped URDFs reference `.dae` visual meshes but the wheel contains only `.glb`, and they use paths
relative to site-packages. We write a patched copy into the cache (absolute paths, `.glb`), optionally pointing
the visuals at simplified meshes: on lavapipe the robot's ~135k-triangle Franka visuals dominate camera cost.
"""
from __future__ import annotations

import hashlib
import os
import re
import tempfile
from pathlib import Path

import numpy as np

from ..cache import cache_root

ROBOT_URDFS = {1: "mobile_panda_single_arm.urdf", 2: "mobile_panda_dual_arm.urdf"}
DEFAULT_VISUAL_FACE_FRACTION = 0.08  # measured: p95 deviation ~1 mm, render 36 ms vs 99 ms for the originals
# The torso meshes are smooth, simple shells tessellated at ~120k triangles: far coarser decimation keeps
# their silhouette (they are also mostly hidden under the arms).
TORSO_MESH_DIR = "sciurus17_description"
TORSO_FACE_FRACTION = 0.015
PATCH_VERSION = 3  # bump when the patching rules change so stale cache entries are not reused

# "2021": the Panda links carry no <inertial>, so SAPIEN derives mass and inertia from their collision shapes at
# density 1000 and link8 weighs 0.1 kg, as in the 2021 URDF (docs/spec_2021.md §2.1); "mani_skill3": the datasheet
# inertials of mani-skill 3.0.1's URDF, unchanged.
ARM_INERTIALS = ("2021", "mani_skill3")
MESH_DERIVED_LINKS = re.compile(r'(<link name="(?:right|left)_panda_(?:link[1-7]|hand|leftfinger|rightfinger)">)(.*?)(</link>)', re.S)
EMPTY_LINK8 = re.compile(r'<link name="((?:right|left)_panda_link8)"\s*/>')
LINK8_MASS_2021 = 0.1  # kg; its inertia is not recorded in the spec, so a small one (radius of gyration ~3 cm)
LINK8_INERTIA_2021 = 1e-4


def mani_skill_panda_dir() -> Path:
    import mani_skill

    return Path(mani_skill.__file__).parent / "assets" / "robots" / "panda"


def _atomic_write(path: Path, data: bytes) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name + ".")
    with os.fdopen(fd, "wb") as f:
        f.write(data)
    os.chmod(tmp, 0o644)  # mkstemp makes it private; the cache is shared (an image baked as root, run as a user)
    os.replace(tmp, path)


def simplify_mesh_file(src: Path, dst: Path, face_fraction: float) -> None:
    """Decimate every geometry of a mesh file, keeping each part's base colour, and write a .glb."""
    import fast_simplification
    import trimesh

    loaded = trimesh.load(src, force="scene")
    out = trimesh.Scene()
    for name, geom in loaded.geometry.items():
        color = _base_color(geom)
        mesh = trimesh.Trimesh(geom.vertices, geom.faces, process=True)  # merges duplicate (UV-seam) vertices
        mesh.merge_vertices(merge_tex=True, merge_norm=True)
        target = max(int(len(mesh.faces) * face_fraction), 12)
        if target < len(mesh.faces):
            v, f = fast_simplification.simplify(
                mesh.vertices.astype(np.float32), mesh.faces.astype(np.int32), 1.0 - target / len(mesh.faces)
            )
            mesh = trimesh.Trimesh(v, f, process=False)
        mesh.visual = trimesh.visual.ColorVisuals(mesh, face_colors=np.tile(color, (len(mesh.faces), 1)))
        for node in loaded.graph.geometry_nodes.get(name, [None]):
            transform = loaded.graph.get(node)[0] if node is not None else np.eye(4)
            out.add_geometry(mesh, geom_name=f"{name}", transform=transform)
    dst.parent.mkdir(parents=True, exist_ok=True)
    _atomic_write(dst, out.export(file_type="glb"))


def _base_color(geom) -> np.ndarray:
    material = getattr(geom.visual, "material", None)
    for attr in ("baseColorFactor", "main_color"):
        c = getattr(material, attr, None)
        if c is not None:
            c = np.asarray(c, dtype=np.float64).ravel()
            if c.max() <= 1.0:
                c = c * 255
            return np.concatenate([c[:3], [255]]).astype(np.uint8)
    return np.array([200, 200, 200, 255], dtype=np.uint8)


def _mesh_cache_dir(face_fraction: float | None) -> Path:
    tag = "full" if face_fraction is None else f"simplified_{face_fraction:.3f}"
    return cache_root() / "robots" / f"v{PATCH_VERSION}" / tag


def inertials_2021(urdf_text: str) -> str:
    """The URDF with the Panda links' inertials as 2021 had them: none (mesh-derived), and 0.1 kg on link8."""
    def strip(match: re.Match) -> str:
        return match.group(1) + re.sub(r"\s*<inertial>.*?</inertial>", "", match.group(2), flags=re.S) + match.group(3)

    i = LINK8_INERTIA_2021
    link8 = (f'<link name="\\1"><inertial><mass value="{LINK8_MASS_2021}"/>'
             f'<inertia ixx="{i}" ixy="0" ixz="0" iyy="{i}" iyz="0" izz="{i}"/></inertial></link>')
    return EMPTY_LINK8.sub(link8, MESH_DERIVED_LINKS.sub(strip, urdf_text))


def patched_urdf(n_arms: int, simplified_visuals: bool = True, face_fraction: float = DEFAULT_VISUAL_FACE_FRACTION,
                 inertials: str = "2021") -> Path:
    """Return the path of a loadable URDF for the 1- or 2-arm mobile Panda, generating it on first use."""
    if n_arms not in ROBOT_URDFS:
        raise ValueError(f"n_arms must be 1 or 2, got {n_arms}")
    if inertials not in ARM_INERTIALS:
        raise ValueError(f"inertials must be one of {ARM_INERTIALS}, got {inertials!r}")
    src_dir = mani_skill_panda_dir()
    src = src_dir / ROBOT_URDFS[n_arms]
    if not src.exists():
        raise FileNotFoundError(f"mani-skill robot URDF missing: {src} (is mani-skill==3.0.1 installed?)")
    fraction = face_fraction if simplified_visuals else None
    out_dir = _mesh_cache_dir(fraction)
    text = src.read_text()
    digest = hashlib.sha256(text.encode()).hexdigest()[:12]
    dst = out_dir / f"{src.stem}_{digest}_{inertials}_inertials.urdf"
    if dst.exists():
        return dst

    def replace(match: re.Match) -> str:
        rel = match.group(1)
        mesh = src_dir / rel
        if "/visual/" in rel:
            mesh = mesh.with_suffix(".glb") if mesh.suffix == ".dae" else mesh
            if fraction is not None:
                simplified = out_dir / "meshes" / rel.replace("/", "__")
                simplified = simplified.with_suffix(".glb")
                if not simplified.exists():
                    simplify_mesh_file(mesh, simplified, TORSO_FACE_FRACTION if rel.startswith(TORSO_MESH_DIR) else fraction)
                mesh = simplified
        if not mesh.exists():
            raise FileNotFoundError(f"robot mesh missing: {mesh} (referenced by {src.name})")
        return f'filename="{mesh}"'

    patched = re.sub(r'filename="([^"]+)"', replace, text)
    if inertials == "2021":
        patched = inertials_2021(patched)
    _atomic_write(dst, patched.encode())
    return dst
