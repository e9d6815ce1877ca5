"""Articulated model description and its PartNet-Mobility style serialisation (URDF + one OBJ per piece)."""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .mesh_utils import OBJ_DECIMALS, Piece, bounds, convex_hull, obj_text

URDF_NAME = "mobility.urdf"
MESH_DIR = "textured_objs"
JOINT_TYPES = ("revolute", "prismatic", "continuous", "fixed")
URDF_DECIMALS = 6


@dataclass
class LinkSpec:
    name: str
    origin: tuple[float, float, float]  # link frame position in the model frame at qpos = 0 (never rotated)
    pieces: list[Piece] = field(default_factory=list)  # convex: rendered as they collide
    density: float | None = None  # kg/m^3 of its pieces' volume; None: no <inertial>, the loader's default density
    # converted models (artist meshes): shapes that are only rendered (any shape) or only collide (convex)
    visual_only: list[Piece] = field(default_factory=list)
    collision_only: list[Piece] = field(default_factory=list)

    def colliding_pieces(self) -> list[Piece]:
        return self.pieces + self.collision_only


@dataclass
class JointSpec:
    name: str
    type: str
    parent: str
    child: str
    axis: tuple[float, float, float] = (0.0, 0.0, 1.0)
    lower: float = 0.0
    upper: float = 0.0


@dataclass
class ModelSpec:
    name: str
    colors: dict[str, tuple[float, float, float, float]]
    links: list[LinkSpec]
    joints: list[JointSpec]

    def link(self, name: str) -> LinkSpec:
        return next(link for link in self.links if link.name == name)

    def all_pieces(self) -> list[Piece]:
        return [piece for link in self.links for piece in link.pieces + link.visual_only + link.collision_only]

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        return bounds(self.all_pieces())


def _vec(values) -> str:
    # repr of a rounded float is the shortest exact text, so the URDF is stable and loses nothing at 1 um.
    return " ".join(repr(round(float(v), URDF_DECIMALS) + 0.0) for v in values)


def _mesh_file(link: str, piece: str) -> str:
    return f"{MESH_DIR}/{link}-{piece}.obj"


def _validate(spec: ModelSpec) -> None:
    link_names = [link.name for link in spec.links]
    if len(set(link_names)) != len(link_names):
        raise ValueError(f"{spec.name}: duplicate link names {link_names}")
    for link in spec.links:
        names = [p.name for p in link.pieces + link.visual_only + link.collision_only]
        if len(set(names)) != len(names):
            raise ValueError(f"{spec.name}: duplicate piece names in link {link.name}: {names}")
        if not link.colliding_pieces():
            raise ValueError(f"{spec.name}: link {link.name} has no pieces (SAPIEN would give it no mass)")
    for joint in spec.joints:
        if joint.type not in JOINT_TYPES:
            raise ValueError(f"{spec.name}: joint {joint.name} has unknown type {joint.type}")


def mass_properties(pieces: list[Piece], origin, density: float) -> tuple[float, np.ndarray, np.ndarray]:
    """(mass, centre of mass, 3x3 inertia about it) of convex pieces at `density`, in the frame at `origin`."""
    mass, first, second = 0.0, np.zeros(3), np.zeros((3, 3))
    for piece in pieces:
        vertices = piece.vertices - np.asarray(origin, dtype=float)
        centre = vertices.mean(axis=0)  # inside the convex piece: every tetrahedron below is positively oriented
        for a, b, c in vertices[piece.faces]:
            volume = np.dot(a - centre, np.cross(b - centre, c - centre)) / 6.0
            corners = np.array([centre, a, b, c])
            # a tetrahedron's second moment: (sum of outer products + outer product of the sum) / 20
            moment = volume / 20.0 * (corners.T @ corners + np.outer(corners.sum(0), corners.sum(0)))
            mass += volume
            first += volume * corners.mean(axis=0)
            second += moment
    com = first / mass
    second = second - mass * np.outer(com, com)  # about the centre of mass
    inertia = np.trace(second) * np.eye(3) - second
    return density * mass, com, density * inertia


def _rpy(rotation: np.ndarray) -> np.ndarray:
    """URDF roll-pitch-yaw (R = Rz(yaw) Ry(pitch) Rx(roll)) of a rotation matrix."""
    pitch = np.arcsin(-np.clip(rotation[2, 0], -1.0, 1.0))
    return np.array([np.arctan2(rotation[2, 1], rotation[2, 2]), pitch, np.arctan2(rotation[1, 0], rotation[0, 0])])


def _inertial_xml(link: LinkSpec) -> list[str]:
    mass, com, inertia = mass_properties(link.colliding_pieces(), link.origin, link.density)
    # principal axes as the inertial frame: loaders that keep only the diagonal lose nothing
    moments, axes = np.linalg.eigh(inertia)
    if np.linalg.det(axes) < 0:
        axes[:, 0] = -axes[:, 0]
    ixx, iyy, izz = (repr(round(float(v), 9) + 0.0) for v in moments)
    return [f'    <inertial><origin xyz="{_vec(com)}" rpy="{_vec(_rpy(axes))}"/><mass value="{_vec([mass])}"/>'
            f'<inertia ixx="{ixx}" ixy="0" ixz="0" iyy="{iyy}" iyz="0" izz="{izz}"/></inertial>']


def _link_xml(link: LinkSpec, colors) -> list[str]:
    lines = [f'  <link name="{link.name}">']
    if link.density is not None:
        lines += _inertial_xml(link)
    for piece, visual, collision in ([(p, True, True) for p in link.pieces] + [(p, True, False) for p in link.visual_only]
                                     + [(p, False, True) for p in link.collision_only]):
        mesh = f'<geometry><mesh filename="{_mesh_file(link.name, piece.name)}"/></geometry>'
        if visual:
            rgba = _vec(colors[piece.color])
            lines.append(f'    <visual name="{piece.name}"><origin xyz="0 0 0" rpy="0 0 0"/>{mesh}'
                         f'<material name="{piece.color}"><color rgba="{rgba}"/></material></visual>')
        if collision:
            lines.append(f'    <collision name="{piece.name}"><origin xyz="0 0 0" rpy="0 0 0"/>{mesh}</collision>')
    lines.append("  </link>")
    return lines


def _joint_xml(joint: JointSpec, origins: dict) -> list[str]:
    offset = np.asarray(origins[joint.child]) - np.asarray(origins[joint.parent])
    lines = [f'  <joint name="{joint.name}" type="{joint.type}">',
             f'    <origin xyz="{_vec(offset)}" rpy="0 0 0"/>',
             f'    <parent link="{joint.parent}"/>',
             f'    <child link="{joint.child}"/>']
    if joint.type != "fixed":
        lines.append(f'    <axis xyz="{_vec(joint.axis)}"/>')
    if joint.type in ("revolute", "prismatic"):
        # SAPIEN ignores effort/velocity; other URDF parsers require the attributes.
        limits = f'lower="{_vec([joint.lower])}" upper="{_vec([joint.upper])}"'
        lines.append(f'    <limit {limits} effort="0" velocity="0"/>')
    lines.append("  </joint>")
    return lines


def urdf_text(spec: ModelSpec) -> str:
    origins = {link.name: link.origin for link in spec.links}
    lines = ['<?xml version="1.0"?>', f'<robot name="{spec.name}">']
    for link in spec.links:
        lines += _link_xml(link, spec.colors)
    for joint in spec.joints:
        lines += _joint_xml(joint, origins)
    lines.append("</robot>")
    return "\n".join(lines) + "\n"


def model_files(spec: ModelSpec) -> dict[str, str]:
    """Relative path -> file text for the whole model; pure, so regeneration is byte-identical."""
    _validate(spec)
    files = {URDF_NAME: urdf_text(spec)}
    for link in spec.links:
        origin = np.asarray(link.origin, dtype=float)
        for piece in link.pieces + link.collision_only:
            # Hull again after rounding to the file precision: rounding a fine cylinder can dent it by a
            # micrometre, and the collision files must be exactly convex.
            local = np.round(piece.vertices - origin, OBJ_DECIMALS)
            files[_mesh_file(link.name, piece.name)] = obj_text(*convex_hull(local))
        for piece in link.visual_only:  # rendered only: kept as drawn
            files[_mesh_file(link.name, piece.name)] = obj_text(np.round(piece.vertices - origin, OBJ_DECIMALS), piece.faces)
    return files


def write_files(files: dict[str, str], directory: Path) -> None:
    for relative, text in sorted(files.items()):
        path = directory / relative
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
