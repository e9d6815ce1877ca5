"""MuJoCo models (MJCF, compiled by the `mujoco` package) -> articulations in the kit's PartNet-Mobility layout.

The converter behind the real-object development set (tools/make_real_objects.py). MuJoCo resolves the MJCF
(defaults, classes, `fromto`, mesh frames); `read_compiled` takes the compiled model at qpos 0 as bodies, joints and
geoms in the world frame, and `articulation_spec` turns those into a `ModelSpec`:

- a body with a hinge or slide joint becomes a link (revolute / prismatic); a body without one joins the link of its
  nearest ancestor; bodies fixed to the world join the root link "base";
- every joint is turned so that its closed position (qpos 0) is its lower limit, as the tasks start every joint at
  its lower limit; a slide's travel is capped to a share of its link's depth along the axis;
- geoms that only render (contype = conaffinity = 0) are visual meshes kept as drawn; in a link that has such, the
  colliding geoms only collide (they are the artist's collision proxies); elsewhere a geom renders as it collides;
- handle parts are the geoms named "handle..." and the colliding geoms that touch them; where a link's handle is
  part of an artist mesh, the mesh's triangles inside the handle parts' boxes become the handle's visual; every
  handle shape is named "handle-..." (the tasks find the handle by that name);
- the model is turned about z so that the target parts' handles face -x (the robot stands at negative x).

`mujoco` is needed only to compile (`compile_mjcf`, `read_compiled`); the rest is plain numpy.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from .mesh_utils import Piece, convex_hull
from .urdf import JointSpec, LinkSpec, ModelSpec

ROOT_LINK = "base"
PRIMITIVE_SEGMENTS = 24
HANDLE_TOUCH_M = 0.005  # a colliding geom this close to a handle-named one is part of the handle (a bar's posts)
HANDLE_BOX_MARGIN_M = 0.005  # around the handle parts when picking an artist mesh's handle triangles
SLIDE_TRAVEL_SHARE = 0.85  # of the drawer's depth along its axis: a drawer pulled out no further than it is deep
MOVING_DENSITY_KG_M3 = 500.0  # doors and drawers (their collision volume): particle board, MDF


@dataclass
class Joint:
    name: str
    type: str  # "revolute" or "prismatic"
    axis: np.ndarray  # world frame, unit
    anchor: np.ndarray  # world frame
    lower: float
    upper: float


@dataclass
class Body:
    name: str
    parent: str | None  # None: fixed to the world
    joint: Joint | None = None


@dataclass
class Geom:
    name: str
    body: str
    vertices: np.ndarray  # (n, 3) world frame
    faces: np.ndarray | None  # (m, 3) for a drawn mesh; None: a convex primitive (its hull is the shape)
    rgba: tuple[float, float, float, float]
    renders: bool = True
    collides: bool = True


@dataclass
class Options:
    """How one model converts: which joints to freeze into their parent (e.g. a latch), which kind of joint is the
    task's target, a fixed yaw instead of the automatic one, and a scale."""
    target_type: str = "revolute"
    frozen_joints: tuple[str, ...] = ()
    yaw: float | None = None
    handle_names: tuple[str, ...] = ("handle",)
    density: float = MOVING_DENSITY_KG_M3
    scale: float = 1.0  # uniform, about the world origin (a variant of another size)


# ------------------------------------------------------------------------------------------ reading MuJoCo


def with_angle_unit(xml: str, angle: str = "radian") -> str:
    """MJCF text whose angles read in `angle`. MuJoCo reads degrees unless told otherwise, and files written to be
    included into a world that says "radian" (robosuite's objects) say nothing themselves."""
    compiler = re.search(r"<compiler\b[^>]*>", xml)
    if compiler and "angle=" in compiler.group(0):
        return xml
    if compiler:
        return xml[:compiler.start()] + compiler.group(0).replace("<compiler", f'<compiler angle="{angle}"', 1) + xml[compiler.end():]
    opening = re.search(r"<mujoco\b[^>]*>", xml)
    if opening is None:
        raise ValueError("not MJCF: no <mujoco> element")
    return xml[:opening.end()] + f'<compiler angle="{angle}"/>' + xml[opening.end():]


def compile_mjcf(path=None, xml: str | None = None, angle: str = "radian"):
    """A compiled mujoco.MjModel from MJCF text or a file (its relative asset paths resolve from the file's folder),
    its angles read in `angle` unless the MJCF says otherwise."""
    import mujoco

    if xml is not None:
        return mujoco.MjModel.from_xml_string(with_angle_unit(xml, angle))
    path = Path(path)
    text = path.read_text()
    fixed = with_angle_unit(text, angle)
    if fixed == text:
        return mujoco.MjModel.from_xml_path(str(path))
    beside = path.with_name(f".{path.stem}.{angle}.xml")  # beside the original, so that relative paths still resolve
    beside.write_text(fixed)
    return mujoco.MjModel.from_xml_path(str(beside))


def primitive_points(kind: str, size: np.ndarray, segments: int = PRIMITIVE_SEGMENTS) -> np.ndarray:
    """Points whose convex hull is a MuJoCo primitive, in the geom's frame (MuJoCo sizes: half extents, radius,
    half length along z)."""
    angles = 2 * np.pi * np.arange(segments) / segments
    ring = np.stack([np.cos(angles), np.sin(angles), np.zeros(segments)], 1)
    if kind == "box":
        return np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float) * size[:3]
    if kind == "cylinder":
        r, h = size[0], size[1]
        return np.concatenate([ring * r + [0, 0, -h], ring * r + [0, 0, h]])
    if kind in ("sphere", "ellipsoid", "capsule"):
        lat = np.linspace(-np.pi / 2, np.pi / 2, segments // 2 + 1)
        sphere = np.concatenate([np.stack([np.cos(a) * ring[:, 0], np.cos(a) * ring[:, 1], np.full(segments, np.sin(a))], 1)
                                 for a in lat])
        if kind == "sphere":
            return sphere * size[0]
        if kind == "ellipsoid":
            return sphere * size[:3]
        r, h = size[0], size[1]
        return np.concatenate([sphere[sphere[:, 2] <= 0] * r + [0, 0, -h], sphere[sphere[:, 2] >= 0] * r + [0, 0, h]])
    raise ValueError(f"geom type {kind!r} has no convex shape here (planes and height fields are not furniture)")


def _texture_colour(model, texture: int) -> np.ndarray | None:
    """The mean colour of a texture (its pixels as MuJoCo loaded them), in [0, 1]."""
    if texture < 0 or not hasattr(model, "tex_data"):
        return None
    start, channels = int(model.tex_adr[texture]), int(model.tex_nchannel[texture])
    count = int(model.tex_width[texture] * model.tex_height[texture] * channels)
    pixels = np.asarray(model.tex_data[start:start + count], dtype=np.float64).reshape(-1, channels)
    return pixels[:, :3].mean(0) / 255.0 if len(pixels) else None


def geom_rgba(model, g: int) -> tuple[float, float, float, float]:
    """A geom's colour: its material's (the mean of the material's texture where it has one), else its own."""
    import mujoco

    material = int(model.geom_matid[g])
    if material < 0:
        return tuple(float(v) for v in model.geom_rgba[g])
    rgba = np.array(model.mat_rgba[material], dtype=np.float64)
    texture = int(model.mat_texid[material][int(mujoco.mjtTextureRole.mjTEXROLE_RGB)])
    colour = _texture_colour(model, texture)
    if colour is not None:
        rgba[:3] = rgba[:3] * colour
    return tuple(float(v) for v in rgba)


def read_compiled(model) -> tuple[list[Body], list[Geom]]:
    """Bodies (with their joint) and geoms of a compiled MuJoCo model at qpos 0, in the world frame."""
    import mujoco

    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    kinds = {int(mujoco.mjtGeom.mjGEOM_BOX): "box", int(mujoco.mjtGeom.mjGEOM_CYLINDER): "cylinder",
             int(mujoco.mjtGeom.mjGEOM_SPHERE): "sphere", int(mujoco.mjtGeom.mjGEOM_CAPSULE): "capsule",
             int(mujoco.mjtGeom.mjGEOM_ELLIPSOID): "ellipsoid", int(mujoco.mjtGeom.mjGEOM_MESH): "mesh"}
    joint_types = {int(mujoco.mjtJoint.mjJNT_HINGE): "revolute", int(mujoco.mjtJoint.mjJNT_SLIDE): "prismatic"}

    def body_name(b: int) -> str:
        return model.body(b).name or f"body{b}"

    bodies = []
    for b in range(1, model.nbody):
        parent = int(model.body_parentid[b])
        count = int(model.body_jntnum[b])
        if count > 1:
            raise ValueError(f"body {body_name(b)} has {count} joints: one joint per moving part is convertible")
        if count == 1:
            j = int(model.body_jntadr[b])
            kind = joint_types.get(int(model.jnt_type[j]))
            if kind is None:
                raise ValueError(f"joint {model.joint(j).name} of body {body_name(b)} is a ball or free joint")
            if not model.jnt_limited[j]:
                raise ValueError(f"joint {model.joint(j).name} has no range: a door or drawer stops somewhere")
            lower, upper = (float(v) for v in model.jnt_range[j])
            bodies.append(Body(body_name(b), body_name(parent) if parent else None,
                               Joint(model.joint(j).name or f"joint{j}", kind, np.array(data.xaxis[j]),
                                     np.array(data.xanchor[j]), lower, upper)))
        else:
            bodies.append(Body(body_name(b), body_name(parent) if parent else None))
    geoms = []
    for g in range(model.ngeom):
        kind = kinds.get(int(model.geom_type[g]))
        if kind is None:
            continue
        faces = None
        if kind == "mesh":
            m = int(model.geom_dataid[g])
            start, count = int(model.mesh_vertadr[m]), int(model.mesh_vertnum[m])
            local = np.array(model.mesh_vert[start:start + count], dtype=np.float64)
            fstart, fcount = int(model.mesh_faceadr[m]), int(model.mesh_facenum[m])
            faces = np.array(model.mesh_face[fstart:fstart + fcount], dtype=np.int64)
        else:
            local = primitive_points(kind, np.array(model.geom_size[g], dtype=np.float64))
        world = np.array(data.geom_xpos[g]) + local @ np.array(data.geom_xmat[g]).reshape(3, 3).T
        collides = bool(model.geom_contype[g] or model.geom_conaffinity[g])
        geoms.append(Geom(model.geom(g).name, body_name(int(model.geom_bodyid[g])), world, faces, geom_rgba(model, g),
                          collides=collides))
    return bodies, geoms


# ------------------------------------------------------------------------------------------ to a ModelSpec


def closed_at_lower(joint: Joint) -> Joint:
    """The same joint with its closed position (0) as its lower limit: a range that ends at 0 is mirrored."""
    if joint.lower <= 0.0 <= joint.upper and joint.lower < 0.0 and abs(joint.upper) < 1e-9:
        return replace(joint, axis=-joint.axis, lower=0.0, upper=-joint.lower)
    if not joint.lower <= 1e-9:
        raise ValueError(f"joint {joint.name}: its range {joint.lower:.3f}..{joint.upper:.3f} does not contain the "
                         "closed position 0")
    if joint.lower < -1e-9:
        raise ValueError(f"joint {joint.name}: 0 lies inside its range {joint.lower:.3f}..{joint.upper:.3f}, so "
                         "its closed position is not a limit (freeze it, e.g. a latch)")
    return replace(joint, lower=0.0)


def link_of(bodies: dict[str, Body], name: str | None, frozen: tuple[str, ...]) -> str:
    """The link a body belongs to: its own where it moves, else its nearest moving ancestor's, else the root."""
    while name is not None:
        body = bodies[name]
        if body.joint is not None and body.joint.name not in frozen:
            return body.name
        name = body.parent
    return ROOT_LINK


def _box(vertices: np.ndarray, margin: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    return vertices.min(0) - margin, vertices.max(0) + margin


def _boxes_touch(a: np.ndarray, b: np.ndarray, gap: float) -> bool:
    (alo, ahi), (blo, bhi) = _box(a), _box(b)
    return bool(np.all(alo <= bhi + gap) and np.all(blo <= ahi + gap))


def _box_volume(vertices: np.ndarray) -> float:
    lo, hi = _box(vertices)
    return float(np.prod(hi - lo))


def handle_geoms(geoms: list[Geom], names: tuple[str, ...]) -> set[int]:
    """Indices of a link's handle geoms: those named after a handle, and the colliding geoms that touch them and are
    no larger than the named ones together (a bar's posts, not the leaf they stand on)."""
    named = {i for i, g in enumerate(geoms) if any(n in g.name.lower() for n in names)}
    if not named:
        return set()
    limit = _box_volume(np.concatenate([geoms[j].vertices for j in named]))
    touching = {i for i, g in enumerate(geoms) if g.collides and i not in named and _box_volume(g.vertices) <= limit
                and any(_boxes_touch(g.vertices, geoms[j].vertices, HANDLE_TOUCH_M) for j in named)}
    return named | touching


def split_mesh(vertices: np.ndarray, faces: np.ndarray, boxes: list) -> tuple[np.ndarray, np.ndarray]:
    """(faces inside any box, the other faces) of a drawn mesh, by triangle centroid."""
    centroids = vertices[faces].mean(1)
    inside = np.zeros(len(faces), bool)
    for lo, hi in boxes:
        inside |= np.all((centroids >= lo) & (centroids <= hi), axis=1)
    return faces[inside], faces[~inside]


def _compact(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    used, remap = np.unique(faces, return_inverse=True)
    return vertices[used], remap.reshape(faces.shape)


def _rotation_z(yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def facing_yaw(handle_center: np.ndarray, leaf_points: np.ndarray, normal: np.ndarray | None = None) -> float:
    """The yaw that turns the part's face on the handle's side toward -x. The face normal is given (a drawer's: its
    pull axis), else the leaf's thinnest horizontal direction; it is oriented toward the handle."""
    if normal is None:
        flat = leaf_points[:, :2] - leaf_points[:, :2].mean(0)
        _, vectors = np.linalg.eigh(flat.T @ flat)
        normal = vectors[:, 0]
    normal = np.asarray(normal, dtype=float)[:2]
    side = float((handle_center[:2] - leaf_points[:, :2].mean(0)) @ normal)
    if abs(side) < 1e-4:
        raise ValueError("the handle stands off neither face of its leaf: no side to face the robot")
    normal = normal if side > 0 else -normal
    return math.pi - math.atan2(normal[1], normal[0])


@dataclass
class _Link:
    name: str
    joint: Joint | None
    geoms: list[Geom] = field(default_factory=list)


def _gather_links(bodies: list[Body], geoms: list[Geom], options: Options) -> list[_Link]:
    by_name = {b.name: b for b in bodies}
    links = {ROOT_LINK: _Link(ROOT_LINK, None)}
    for body in bodies:
        name = link_of(by_name, body.name, options.frozen_joints)
        if name not in links:
            links[name] = _Link(name, closed_at_lower(by_name[name].joint))
    for geom in geoms:
        links[link_of(by_name, geom.body, options.frozen_joints)].geoms.append(geom)
    return [link for link in links.values() if link.geoms or link.name == ROOT_LINK]


def _slide_travel(link: _Link, options: Options) -> float:
    """How far a drawer may slide: a share of its box's depth along the axis (its handle left out)."""
    handles = handle_geoms(link.geoms, options.handle_names)
    body = [g for i, g in enumerate(link.geoms) if i not in handles]
    solid = [g.vertices for g in body if g.collides] or [g.vertices for g in body]
    along = np.concatenate(solid) @ link.joint.axis
    return SLIDE_TRAVEL_SHARE * float(along.max() - along.min())


def _pieces(link: _Link, options: Options, colour_key) -> tuple[list, list, list, np.ndarray | None]:
    """(pieces, visual_only, collision_only, handle centre or None) of one link."""
    handles = handle_geoms(link.geoms, options.handle_names)
    drawn = any(not g.collides for g in link.geoms)
    handle_boxes = [_box(link.geoms[i].vertices, HANDLE_BOX_MARGIN_M) for i in handles]
    pieces, visual_only, collision_only, handle_points = [], [], [], []
    for i, geom in enumerate(link.geoms):
        stem = "handle" if i in handles else (geom.name.replace("handle", "grip") or "part")
        name, colour = f"{stem}-{i}", colour_key(geom.rgba)
        if i in handles:
            handle_points.append(geom.vertices)
        if geom.collides:
            vertices, faces = convex_hull(geom.vertices)
            target = collision_only if drawn else pieces
            # a proxy that only collides is named as a handle too, so that contact reports say what was touched
            target.append(Piece(name, vertices, faces, colour))
            continue
        vertices, faces = (geom.vertices, geom.faces) if geom.faces is not None else convex_hull(geom.vertices)
        grip, rest = split_mesh(vertices, faces, handle_boxes) if handle_boxes else (faces[:0], faces)
        for part, part_faces in (("handle", grip), (stem, rest)):
            if len(part_faces):
                v, f = _compact(vertices, part_faces)
                visual_only.append(Piece(f"{part}-{i}{'-drawn' if part == 'handle' else ''}", v, f, colour))
    centre = np.concatenate(handle_points).mean(0) if handle_points else None
    return pieces, visual_only, collision_only, centre


def scaled(bodies: list[Body], geoms: list[Geom], scale: float) -> tuple[list[Body], list[Geom]]:
    """The model `scale` times as large: geoms and joint anchors scaled, slide ranges too."""
    def joint(j: Joint | None) -> Joint | None:
        if j is None:
            return None
        factor = scale if j.type == "prismatic" else 1.0
        return replace(j, anchor=j.anchor * scale, lower=j.lower * factor, upper=j.upper * factor)
    return ([replace(b, joint=joint(b.joint)) for b in bodies], [replace(g, vertices=g.vertices * scale) for g in geoms])


def articulation_spec(name: str, bodies: list[Body], geoms: list[Geom], options: Options) -> tuple[ModelSpec, dict]:
    """The ModelSpec of a converted model, and its info entry: target links (with handle centres) and the rest."""
    if options.scale != 1.0:
        bodies, geoms = scaled(bodies, geoms, options.scale)
    links = _gather_links(bodies, geoms, options)
    colours: dict[tuple, str] = {}

    def colour_key(rgba) -> str:
        key = tuple(round(float(v), 3) for v in rgba)
        return colours.setdefault(key, f"c{len(colours)}")

    built = [(link, *_pieces(link, options, colour_key)) for link in links]
    targets = [(link, centre) for link, _, _, _, centre in built
               if link.joint is not None and link.joint.type == options.target_type and centre is not None]
    if not targets:
        raise ValueError(f"{name}: no {options.target_type} part with a handle")
    if options.yaw is not None:
        yaw = options.yaw
    else:
        link, centre = targets[0]
        handles = handle_geoms(link.geoms, options.handle_names)
        leaf = [g.vertices for i, g in enumerate(link.geoms) if i not in handles and g.collides] or \
            [g.vertices for i, g in enumerate(link.geoms) if i not in handles]
        pull = link.joint.axis if link.joint.type == "prismatic" else None
        yaw = facing_yaw(centre, np.concatenate(leaf), pull)
    turn = _rotation_z(yaw)

    def turned(piece: Piece) -> Piece:
        return Piece(piece.name, piece.vertices @ turn.T, piece.faces, piece.color)

    by_name = {b.name: b for b in bodies}
    link_specs, joint_specs, target_names = [], [], {link.name for link, _ in targets}
    info = {"target_links": [], "other_links": [], "yaw": yaw}
    for link, pieces, visual_only, collision_only, centre in built:
        origin = tuple(turn @ link.joint.anchor) if link.joint is not None else (0.0, 0.0, 0.0)
        link_specs.append(LinkSpec(link.name, origin, [turned(p) for p in pieces],
                                   options.density if link.joint is not None else None,
                                   [turned(p) for p in visual_only], [turned(p) for p in collision_only]))
        if link.joint is None:
            continue
        upper = link.joint.upper if link.joint.type == "revolute" else min(link.joint.upper, _slide_travel(link, options))
        parent = link_of(by_name, by_name[link.name].parent, options.frozen_joints)
        joint_specs.append(JointSpec(link.joint.name, link.joint.type, parent, link.name,
                                     tuple(float(v) for v in turn @ link.joint.axis), link.joint.lower, upper))
        entry = {"link": link.name, "joint": link.joint.name, "type": link.joint.type,
                 "range": [link.joint.lower, upper]}
        if centre is not None:
            entry["handle_center"] = [float(v) for v in turn @ centre]
        info["target_links" if link.name in target_names else "other_links"].append(entry)
    colour_table = {key: rgba for rgba, key in colours.items()}
    return ModelSpec(name, colour_table, link_specs, joint_specs), info
