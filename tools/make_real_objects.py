#!/usr/bin/env python
"""The real-object development set: articulated furniture that pip-installable packages ship inside their wheels,
converted into the kit's PartNet-Mobility layout (objects="devset").

    python tools/make_real_objects.py                    # into $MS2021_DEVSET_DIR or <cache root>/devset
    python tools/make_real_objects.py --list             # what it builds, from which file, under which licence

From the pinned wheels (downloaded with `pip download --no-deps`, nothing installed):
- robosuite 1.5.2, `models/assets/objects/door.xml` and `door_lock.xml`: a hinged door in a frame with a lever
  on a round hub (the lock's latch is frozen shut: a door whose lever does not turn);
- sai-mujoco 0.1.30, `assets/envs/kitchen/v0/fixtures/`: the artist-made microwave (meshes and collision proxies,
  a bar handle moulded into the door mesh), and the box-built hinged-cabinet (two doors), single-door and drawer
  templates. The templates come without fronts and with missing textures: the fronts are boxes sized to the
  carcass, the handle templates (bar, boxed, knob) are put on them, colours stand in for the missing textures;
- variants: other handle templates on the cabinets, scales, leaf widths and heights.

Each model is compiled by the `mujoco` package (a set-up tool for this set, in requirements-dev.txt) and converted
by maniskill2021/objects/mjcf.py into <out>/dataset/<id>/mobility.urdf + meshes; <out>/meta/info_<category>_train.json
lists the models with their target links, handle centres, source file and licence. The build is deterministic:
the same pinned wheels give the same files. benchmarks/real_objects.py scores the HRM on the set.
"""
from __future__ import annotations

import hashlib
import json
import subprocess
import sys
import xml.etree.ElementTree as ET
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

from maniskill2021 import cli
from maniskill2021.objects import mjcf, partnet
from maniskill2021.objects.urdf import model_files, write_files

ROOT = Path(__file__).resolve().parents[1]

WHEELS = {"robosuite": ("1.5.2", "robosuite-1.5.2-py3-none-any.whl", "MIT (Stanford Vision and Learning Lab, UT RPL)"),
          "sai-mujoco": ("0.1.30", "sai_mujoco-0.1.30-py3-none-any.whl", "MIT (ArenaX Labs Inc.)")}
ROBOSUITE_OBJECTS = "robosuite/models/assets/"
SAI_FIXTURES = "sai_mujoco/assets/envs/kitchen/v0/fixtures/"
WOOD_RGBA = "0.62 0.45 0.30 1"  # stand-ins for the templates' missing textures
PAINT_RGBA = "0.86 0.86 0.82 1"
METAL_RGBA = "0.72 0.66 0.45 1"
FRONT_HALF_THICKNESS_M = 0.01
FRONT_GAP_M = 0.01  # between the carcass front and a front's back face
HANDLE_INSET_M = 0.05  # a door handle's distance from the leaf's free edge
# A strip moulded along a leaf's free edge (fridge-like): this wide and proud of the leaf, over this share of the
# leaf's height, and solid to the leaf, so there is nothing to reach behind
STRIP_HALF_WIDTH_M = 0.01
STRIP_HALF_PROUD_M = 0.004
STRIP_HEIGHT_SHARE = 0.9
DRAWER_WALL_INSET_M = 0.025  # the drawer box inside the carcass walls


@dataclass
class Model:
    model_id: str
    category: str  # "cabinet_door" or "cabinet_drawer"
    package: str
    file: str  # inside the wheel
    describe: str
    compose: dict | None = None  # for templates: how the fronts and handles are built
    options: dict = field(default_factory=dict)  # mjcf.Options fields


def door_models() -> list[Model]:
    models = [
        Model("rs-door", "cabinet_door", "robosuite", ROBOSUITE_OBJECTS + "objects/door.xml",
              "door in a frame, lever on a round hub"),
        Model("rs-door-lock", "cabinet_door", "robosuite", ROBOSUITE_OBJECTS + "objects/door_lock.xml",
              "the same door with its latch (frozen)", options={"frozen_joints": ("latch_joint",)}),
        Model("rs-door-x1.4", "cabinet_door", "robosuite", ROBOSUITE_OBJECTS + "objects/door.xml",
              "rs-door at 1.4x", options={"scale": 1.4}),
        Model("rs-door-low-lever-x1.4", "cabinet_door", "robosuite", ROBOSUITE_OBJECTS + "objects/door.xml",
              "rs-door at 1.4x, its lever 1.6x as long on its hub 0.2 m lower (near the floor)",
              compose={"latch_drop": 0.2, "lever_scale": 1.6}, options={"scale": 1.4}),
        Model("sai-microwave", "cabinet_door", "sai-mujoco", SAI_FIXTURES + "microwaves/pack_1/model.xml",
              "artist-made microwave, bar handle moulded into the door mesh"),
        Model("sai-microwave-x1.3", "cabinet_door", "sai-mujoco", SAI_FIXTURES + "microwaves/pack_1/model.xml",
              "sai-microwave at 1.3x", options={"scale": 1.3}),
    ]
    for handle in ("bar", "boxed", "knob"):
        models.append(Model(f"sai-hinge-{handle}", "cabinet_door", "sai-mujoco", SAI_FIXTURES + "cabinets/cabinet_hinge.xml",
                            f"two-door cabinet, {handle} handles", compose={"handle": handle}))
        models.append(Model(f"sai-single-{handle}", "cabinet_door", "sai-mujoco", SAI_FIXTURES + "cabinets/cabinet_single.xml",
                            f"single-door cabinet, {handle} handle", compose={"handle": handle}))
    models += [Model("sai-single-bar-wide", "cabinet_door", "sai-mujoco", SAI_FIXTURES + "cabinets/cabinet_single.xml",
                     "single door 1.6x as wide", compose={"handle": "bar", "stretch": (1.6, 1.0, 1.0)}),
               Model("sai-hinge-knob-tall", "cabinet_door", "sai-mujoco", SAI_FIXTURES + "cabinets/cabinet_hinge.xml",
                     "two-door cabinet 1.8x as tall, knobs", compose={"handle": "knob", "stretch": (1.0, 1.0, 1.8)}),
               Model("sai-single-strip-tall", "cabinet_door", "sai-mujoco", SAI_FIXTURES + "cabinets/cabinet_single.xml",
                     "single door 2.2x as tall, a strip along its free edge, solid to the leaf (fridge-like)",
                     compose={"handle": "strip", "stretch": (1.0, 1.0, 2.2)}),
               Model("sai-single-strip-wide-tall", "cabinet_door", "sai-mujoco", SAI_FIXTURES + "cabinets/cabinet_single.xml",
                     "the tall strip door with a pull 9 cm wide and 5 mm proud: wider than the hand opens (80 mm)",
                     compose={"handle": "strip", "stretch": (1.0, 1.0, 2.2), "strip": (0.045, 0.0025)}),
               Model("sai-single-bar-heavy", "cabinet_door", "sai-mujoco", SAI_FIXTURES + "cabinets/cabinet_single.xml",
                     "single door, bar handle, a leaf 4x as dense (solid hardwood and more)", compose={"handle": "bar"},
                     options={"density": 4 * mjcf.MOVING_DENSITY_KG_M3})]
    return models


def drawer_models() -> list[Model]:
    models = []
    for handle in ("bar", "boxed", "knob"):
        models.append(Model(f"sai-drawer-{handle}", "cabinet_drawer", "sai-mujoco", SAI_FIXTURES + "cabinets/drawer.xml",
                            f"drawer cabinet half as tall, {handle} handle",
                            compose={"handle": handle, "stretch": (1.0, 1.0, 0.5)}, options={"target_type": "prismatic"}))
    models += [Model("sai-drawer-bar-deep", "cabinet_drawer", "sai-mujoco", SAI_FIXTURES + "cabinets/drawer.xml",
                     "the template's full height, bar handle", compose={"handle": "bar"},
                     options={"target_type": "prismatic"}),
               Model("sai-drawer-knob-wide", "cabinet_drawer", "sai-mujoco", SAI_FIXTURES + "cabinets/drawer.xml",
                     "1.8x as wide, 0.4x as tall, knob", compose={"handle": "knob", "stretch": (1.8, 1.0, 0.4)},
                     options={"target_type": "prismatic"})]
    return models


def all_models() -> list[Model]:
    return door_models() + drawer_models()


# ------------------------------------------------------------------------------------------ wheels


def fetch_wheel(package: str, wheels_dir: Path) -> Path:
    version, name, _ = WHEELS[package]
    path = wheels_dir / name
    if not path.exists():
        wheels_dir.mkdir(parents=True, exist_ok=True)
        subprocess.run([sys.executable, "-m", "pip", "download", "--no-deps", "--disable-pip-version-check", "-q",
                        f"{package}=={version}", "-d", str(wheels_dir)], check=True)
    return path


def extract(wheel: Path, prefix: str, out: Path) -> None:
    with zipfile.ZipFile(wheel) as archive:
        for member in archive.namelist():
            if member.startswith(prefix) and not (out / member).exists():
                archive.extract(member, out)


# ------------------------------------------------------------------------------------------ templates


def _floats(text: str | None, default=(0.0, 0.0, 0.0)) -> list[float]:
    return [float(v) for v in text.split()] if text else list(default)


def _fmt(values) -> str:
    return " ".join(f"{v:.5f}" for v in values)


def template_parts(path: Path) -> tuple[list[dict], list[dict]]:
    """(carcass geoms, moving bodies) of a sai-mujoco cabinet template: geoms as {name, type, pos, size}, bodies as
    {name, pos, joint: {name, type, axis, range}}."""
    obj = next(b for b in ET.parse(path).getroot().iter("body") if b.get("name") == "object")
    geoms = [{"name": g.get("name", ""), "type": g.get("type", "sphere"), "pos": _floats(g.get("pos")),
              "size": _floats(g.get("size"))} for g in obj.findall("geom")]
    bodies = []
    for body in obj.findall("body"):
        joint = body.find("joint")
        if joint is None:
            continue
        bodies.append({"name": body.get("name"), "pos": _floats(body.get("pos")),
                       "joint": {"name": joint.get("name"), "type": joint.get("type", "hinge"),
                                 "axis": _floats(joint.get("axis")), "range": _floats(joint.get("range"))}})
    return geoms, bodies


def handle_geoms_xml(path: Path, prefix: str) -> str:
    """The handle template's geoms as MJCF text, their names after `prefix`, coloured (the template's texture file
    is not shipped)."""
    obj = next(b for b in ET.parse(path).getroot().iter("body") if b.get("name") == "object")
    out = []
    for g in obj.findall("geom"):
        attrs = {k: g.get(k) for k in ("type", "pos", "size", "quat") if g.get(k)}
        attrs = {"name": f"{prefix}_{g.get('name', 'handle')}", **attrs}
        out.append("<geom " + " ".join(f'{k}="{v}"' for k, v in attrs.items()) + f' rgba="{METAL_RGBA}"/>')
    return "\n".join(out)


def _stretched(values, stretch) -> list[float]:
    return [v * s for v, s in zip(values, stretch)]


def _geom_xml(name: str, pos, size, rgba: str) -> str:
    return f'<geom name="{name}" type="box" pos="{_fmt(pos)}" size="{_fmt(size)}" rgba="{rgba}"/>'


def compose_cabinet(template: Path, handle_template: Path | None, compose: dict) -> str:
    """MJCF text of a template cabinet with its fronts: a leaf per hinge (from the hinge to the cabinet's middle or
    its far side) or a drawer box with a front, each with the handle template near its free edge (drawers: in the
    middle, a bar turned level), or, for compose["handle"] == "strip", a strip along the leaf's free edge
    (compose["strip"]: its half width and half proudness, m; default STRIP_HALF_WIDTH_M, STRIP_HALF_PROUD_M). Sizes
    stretch by compose["stretch"] (x, y, z); handles keep their size."""
    stretch = compose.get("stretch", (1.0, 1.0, 1.0))
    geoms, bodies = template_parts(template)
    carcass = [_geom_xml(g["name"] or f"panel{i}", _stretched(g["pos"], stretch), _stretched(g["size"], stretch), WOOD_RGBA)
               for i, g in enumerate(geoms) if g["type"] == "box"]
    los = [[p - s for p, s in zip(_stretched(g["pos"], stretch), _stretched(g["size"], stretch))] for g in geoms]
    his = [[p + s for p, s in zip(_stretched(g["pos"], stretch), _stretched(g["size"], stretch))] for g in geoms]
    lo, hi = [min(v[k] for v in los) for k in range(3)], [max(v[k] for v in his) for k in range(3)]
    front_y = lo[1] - FRONT_GAP_M - FRONT_HALF_THICKNESS_M  # the fronts' centre plane (the front faces -y)
    half_height = (hi[2] - lo[2]) / 2 - 0.005
    moving = []
    for body in bodies:
        joint = body["joint"]
        handle = handle_geoms_xml(handle_template, body["name"]) if handle_template is not None else ""
        rng = _fmt(joint["range"])
        if joint["type"] == "slide":
            inner = [lo[0] + DRAWER_WALL_INSET_M, hi[0] - DRAWER_WALL_INSET_M]
            width, depth = (inner[1] - inner[0]) / 2, (hi[1] - lo[1]) / 2 - DRAWER_WALL_INSET_M
            z0, z1 = lo[2] + DRAWER_WALL_INSET_M, hi[2] - DRAWER_WALL_INSET_M
            cy = (lo[1] + hi[1]) / 2
            box = [_geom_xml("drawer_bottom", (0, cy, z0 + 0.01), (width, depth, 0.01), PAINT_RGBA),
                   _geom_xml("drawer_back", (0, hi[1] - DRAWER_WALL_INSET_M - 0.01, (z0 + z1) / 2), (width, 0.01, (z1 - z0) / 2), PAINT_RGBA),
                   _geom_xml("drawer_left", (inner[0] + 0.01, cy, (z0 + z1) / 2), (0.01, depth, (z1 - z0) / 2), PAINT_RGBA),
                   _geom_xml("drawer_right", (inner[1] - 0.01, cy, (z0 + z1) / 2), (0.01, depth, (z1 - z0) / 2), PAINT_RGBA),
                   _geom_xml("front", (0, front_y, 0), ((hi[0] - lo[0]) / 2 - 0.005, FRONT_HALF_THICKNESS_M, half_height), PAINT_RGBA)]
            level = "" if compose["handle"] == "knob" else ' euler="0 1.5708 0"'
            mount = f'<body name="{body["name"]}_handle" pos="{_fmt((0, front_y - FRONT_HALF_THICKNESS_M, 0))}"{level}>{handle}</body>'
            moving.append(f'<body name="{body["name"]}"><joint name="{joint["name"]}" type="slide" axis="{_fmt(joint["axis"])}" '
                          f'range="{rng}" limited="true"/>' + "".join(box) + mount + "</body>")
            continue
        hinge_x = body["pos"][0] * stretch[0]
        # a leaf reaches the middle when the cabinet has a hinge on each side, else the far side
        far_x = 0.0 if len(bodies) > 1 else (lo[0] if hinge_x > 0 else hi[0])
        direction = 1.0 if far_x > hinge_x else -1.0
        width = abs(far_x - hinge_x) - 0.003
        leaf = _geom_xml(f"{body['name']}_leaf", (direction * width / 2, 0, 0), (width / 2, FRONT_HALF_THICKNESS_M, half_height), PAINT_RGBA)
        if compose["handle"] == "strip":
            half_wide, half_proud = compose.get("strip", (STRIP_HALF_WIDTH_M, STRIP_HALF_PROUD_M))
            strip_x = direction * (width - half_wide)
            mount = _geom_xml(f"{body['name']}_handle_strip", (strip_x, -FRONT_HALF_THICKNESS_M - half_proud, 0),
                              (half_wide, half_proud, STRIP_HEIGHT_SHARE * half_height), METAL_RGBA)
        else:
            handle_x = direction * (width - HANDLE_INSET_M)
            mount = f'<body name="{body["name"]}_handle" pos="{_fmt((handle_x, -FRONT_HALF_THICKNESS_M, 0))}">{handle}</body>'
        moving.append(f'<body name="{body["name"]}" pos="{_fmt((hinge_x, front_y, 0))}"><joint name="{joint["name"]}" '
                      f'type="hinge" axis="{_fmt(joint["axis"])}" range="{rng}" limited="true"/>{leaf}{mount}</body>')
    return ('<mujoco model="composed"><compiler angle="radian"/><worldbody><body name="object">'
            + "".join(carcass) + "".join(moving) + "</body></worldbody></mujoco>")


HANDLE_TEMPLATES = {"bar": "handles/bar_handle.xml", "boxed": "handles/boxed_handle.xml", "knob": "handles/knob_handle.xml"}


# ------------------------------------------------------------------------------------------ build


def compose_lever_door(template: Path, compose: dict) -> Path:
    """robosuite's door with its latch (hub and lever) moved down by compose["latch_drop"] metres and its lever
    compose["lever_scale"] times as long (from the hub out), written beside the template (its textures resolve
    from there); returns the file."""
    tree = ET.parse(template)
    latch = next(b for b in tree.getroot().iter("body") if b.get("name") == "latch")
    pos = _floats(latch.get("pos"))
    latch.set("pos", _fmt((pos[0], pos[1], pos[2] - compose["latch_drop"])))
    lever = next(g for g in latch.findall("geom") if g.get("name") == "handle")
    size, at = _floats(lever.get("size")), _floats(lever.get("pos"))
    lever.set("size", _fmt((size[0] * compose["lever_scale"], size[1], size[2])))
    lever.set("pos", _fmt((at[0] * compose["lever_scale"], at[1], at[2])))
    out = template.with_name(f"{template.stem}_composed.xml")
    tree.write(out)
    return out


def compiled(model: Model, src: Path):
    path = src / model.file
    if model.compose is None:
        return mjcf.compile_mjcf(path)
    if model.package == "robosuite":
        return mjcf.compile_mjcf(compose_lever_door(path, model.compose))
    handle = model.compose["handle"]
    template = src / SAI_FIXTURES / HANDLE_TEMPLATES[handle] if handle in HANDLE_TEMPLATES else None
    return mjcf.compile_mjcf(xml=compose_cabinet(path, template, model.compose))


def convert(model: Model, src: Path):
    bodies, geoms = mjcf.read_compiled(compiled(model, src))
    return mjcf.articulation_spec(model.model_id, bodies, geoms, mjcf.Options(**model.options))


def read_meta(out: Path) -> dict:
    """{category: {model id: entry}} of the set's model lists as they are."""
    return {path.name.removeprefix("info_").removesuffix("_train.json"): json.loads(path.read_text())
            for path in sorted((out / "meta").glob("info_*_train.json"))}


def meta_entry(model: Model, info: dict, files: dict) -> dict:
    version, _, licence = WHEELS[model.package]
    digest = hashlib.sha256("".join(f"{k}\n{files[k]}" for k in sorted(files)).encode()).hexdigest()[:16]
    return {**info, "scale": 1.0, "num_target_links": len(info["target_links"]), "describe": model.describe,
            "source": {"package": model.package, "version": version, "file": model.file, "compose": model.compose,
                       "options": {k: list(v) if isinstance(v, tuple) else v for k, v in model.options.items()}},
            "licence": licence, "files_sha256": digest}


def build(out: Path, models: list[Model], keep_others: bool = False) -> dict:
    """Write `models` into the set at `out`; with keep_others (a rebuild of a few models), the set's other models
    stay listed, else the set lists these models alone."""
    wheels, src = out / "wheels", out / "src"
    for package in sorted({m.package for m in models}):
        prefix = ROBOSUITE_OBJECTS if package == "robosuite" else SAI_FIXTURES
        extract(fetch_wheel(package, wheels), prefix, src)
    meta: dict = read_meta(out) if keep_others else {}
    for model in models:
        spec, info = convert(model, src)
        files = model_files(spec)
        write_files(files, out / "dataset" / model.model_id)
        meta.setdefault(model.category, {})[model.model_id] = meta_entry(model, info, files)
        print(f"{model.model_id:22s} {model.category:15s} {len(info['target_links'])} target(s), "
              f"{len(spec.links)} links: {model.describe}")
    (out / "meta").mkdir(parents=True, exist_ok=True)
    for category, entries in meta.items():
        (out / "meta" / f"info_{category}_train.json").write_text(json.dumps(entries, indent=1, sort_keys=True) + "\n")
    return meta


def main(argv=None) -> int:
    p = cli.parser(__doc__)
    p.add_argument("--out", type=Path, default=None, help="default: $MS2021_DEVSET_DIR or <cache root>/devset")
    p.add_argument("--only", nargs="+", default=None, help="build these model ids only")
    p.add_argument("--list", action="store_true", help="list the models and exit")
    args = p.parse_args(argv)
    models = all_models()
    if args.only:
        unknown = set(args.only) - {m.model_id for m in models}
        if unknown:
            p.error(f"unknown model ids {sorted(unknown)}; known: {[m.model_id for m in models]}")
        models = [m for m in models if m.model_id in args.only]
    if args.list:
        for m in models:
            print(f"{m.model_id:22s} {m.category:15s} {m.package} {WHEELS[m.package][0]}: {m.file} ({m.describe})")
        return 0
    out = args.out or partnet.devset_dir()
    meta = build(out, models, keep_others=args.only is not None)
    print(f"{sum(len(v) for v in meta.values())} models in {out} (objects='devset')")
    return 0


if __name__ == "__main__":
    sys.exit(main())
