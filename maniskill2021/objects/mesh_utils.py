"""Convex mesh primitives and a deterministic OBJ writer.

SAPIEN turns every collision mesh into its convex hull, so every piece built here is the convex hull of a
small point set: what is rendered is then exactly what collides.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import ConvexHull

# Micrometre precision keeps files small and makes the text output independent of float noise.
OBJ_DECIMALS = 6
DEFAULT_SEGMENTS = 16


@dataclass(frozen=True)
class Piece:
    """One convex part of a link, expressed in the MODEL frame (the link frame offset is applied on write)."""

    name: str
    vertices: np.ndarray  # (n, 3) float
    faces: np.ndarray  # (m, 3) int, outward winding
    color: str  # key into the model's colour table

    def translated(self, offset) -> "Piece":
        return Piece(self.name, self.vertices + np.asarray(offset, dtype=float), self.faces, self.color)


def convex_hull(points) -> tuple[np.ndarray, np.ndarray]:
    """(vertices, outward-wound triangles) of the convex hull of a 3-D point set."""
    points = np.asarray(points, dtype=float)
    hull = ConvexHull(points)
    faces = hull.simplices.copy()
    tri = points[faces]
    normals = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    inward = np.einsum("ij,ij->i", normals, hull.equations[:, :3]) < 0
    faces[inward] = faces[inward][:, ::-1]
    used, compact = np.unique(faces, return_inverse=True)
    return points[used], compact.reshape(faces.shape).astype(np.int64)


def hull_piece(name: str, points, color: str) -> Piece:
    """Convex hull of points; guarantees the piece is convex whatever the caller passes."""
    vertices, faces = convex_hull(points)
    return Piece(name, vertices, faces, color)


def box_corners(lo, hi) -> np.ndarray:
    lo, hi = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
    return np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])


def box(name: str, lo, hi, color: str) -> Piece:
    """Axis-aligned box between corners lo and hi."""
    return hull_piece(name, box_corners(lo, hi), color)


def box_centered(name: str, center, size, color: str) -> Piece:
    center, half = np.asarray(center, dtype=float), np.asarray(size, dtype=float) / 2
    return box(name, center - half, center + half, color)


def orthonormal_frame(axis) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Two unit vectors perpendicular to axis (and to each other), chosen deterministically."""
    a = np.asarray(axis, dtype=float)
    a = a / np.linalg.norm(a)
    helper = np.array([1.0, 0.0, 0.0]) if abs(a[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    u = np.cross(a, helper)
    u /= np.linalg.norm(u)
    return a, u, np.cross(a, u)


def disc_points(center, axis, radius: float, segments: int) -> np.ndarray:
    _, u, v = orthonormal_frame(axis)
    angles = 2 * np.pi * np.arange(segments) / segments
    return np.asarray(center, dtype=float) + radius * (np.outer(np.cos(angles), u) + np.outer(np.sin(angles), v))


def cylinder(name: str, start, end, radius: float, color: str, segments: int = DEFAULT_SEGMENTS) -> Piece:
    """Cylinder between the centres of its two caps."""
    start, end = np.asarray(start, dtype=float), np.asarray(end, dtype=float)
    axis = end - start
    points = np.vstack([disc_points(start, axis, radius, segments), disc_points(end, axis, radius, segments)])
    return hull_piece(name, points, color)


def beam(name: str, start, end, width: float, height: float, color: str, up=(0.0, 0.0, 1.0)) -> Piece:
    """Rectangular bar from start to end; `height` is measured along the component of `up` normal to the bar."""
    start, end = np.asarray(start, dtype=float), np.asarray(end, dtype=float)
    direction = (end - start) / np.linalg.norm(end - start)
    up = np.asarray(up, dtype=float)
    up = up - direction * np.dot(up, direction)
    up /= np.linalg.norm(up)
    side = np.cross(direction, up)
    offsets = [s * width / 2 * side + t * height / 2 * up for s in (-1, 1) for t in (-1, 1)]
    return hull_piece(name, [p + o for p in (start, end) for o in offsets], color)


def _fmt(value: float) -> str:
    # Adding 0.0 folds -0.0 into 0.0 so the text never depends on the sign of a rounded zero.
    return f"{round(float(value), OBJ_DECIMALS) + 0.0:.{OBJ_DECIMALS}f}"


def face_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    tri = vertices[faces]
    normals = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    lengths = np.linalg.norm(normals, axis=1, keepdims=True)
    return normals / np.where(lengths > 0, lengths, 1.0)


def obj_text(vertices: np.ndarray, faces: np.ndarray) -> str:
    """OBJ with one normal per face, so renderers shade the flat pieces flat instead of smoothing corners."""
    lines = [f"v {_fmt(x)} {_fmt(y)} {_fmt(z)}" for x, y, z in vertices]
    lines += [f"vn {_fmt(x)} {_fmt(y)} {_fmt(z)}" for x, y, z in face_normals(vertices, faces)]
    lines += [f"f {a + 1}//{i + 1} {b + 1}//{i + 1} {c + 1}//{i + 1}" for i, (a, b, c) in enumerate(faces)]
    return "\n".join(lines) + "\n"


def bounds(pieces) -> tuple[np.ndarray, np.ndarray]:
    stacked = np.vstack([p.vertices for p in pieces])
    return stacked.min(axis=0), stacked.max(axis=0)

