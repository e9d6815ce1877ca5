"""Where a handle can be grasped, from its points: the parts of the handle that stand off the front face far
enough for the fingers, each with the axis the fingers open along; ranked, so that a plan whose grasp closed on
nothing or slipped tries the next one (another part of the handle, the other orientation, a long part's ends)
and never the same one twice.

The front is described as the cabinet perception gives it: `normal` the horizontal unit normal of the face
toward the robot, `face` the face's depth along it near the handle. Points are world coordinates (m).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .cabinet_perception import UP, lateral_axis

MIN_STANDOFF_M = 0.008  # handle points this far in front of the face or more are graspable
FINGER_ROOM_M = 0.018  # a part standing off this far leaves the finger pads room behind it: all such rank alike
OUTER_LAYER_M = 0.025  # of those, the outermost layer this deep: the part the finger pads close on
PART_CELL_M = 0.01  # grid cell for splitting the layer into parts (touching cells are one part)
MIN_PART_POINTS = 5
LONG_PART_M = 0.07  # a part this long also offers its ends (a lever's free end, a long bar's ends)
END_INSET_M = 0.02  # an end grasp this far in from the part's end
SQUAT_ASPECT = 1.4  # a part no longer than this times its width is squat (a knob): both orientations
KEY_CELL_M = 0.015  # two grasps closer than this, with the same axis, are the same grasp
KEY_ANGLE_BINS = 6  # axis directions are the same below 180/6 = 30 degrees apart


@dataclass(frozen=True)
class GraspCandidate:
    center: np.ndarray  # (3,) at the part's outer surface
    opening_axis: np.ndarray  # (3,) unit, in the face plane: the fingers open along it (across the part)
    kind: str  # "across" (the part's middle), "end" (toward one end of a long part), "turned" (a squat part)
    standoff: float  # m in front of the face: room for the fingers behind the part
    points: int  # how many handle points the part has
    length: float  # the part's extent along its long axis
    origin: np.ndarray  # (3,) the graspable handle points' centroid: keys are relative to it

    def key(self) -> tuple:
        """The grasp's identity: where on the handle (a 1.5 cm grid relative to the handle's centroid, so that a
        drawer pulled a little or a leaf turned a little keeps it) and how the fingers open."""
        angle = np.arctan2(self.opening_axis[2], np.linalg.norm(self.opening_axis[:2])) % np.pi
        return (tuple(np.round((self.center - self.origin) / KEY_CELL_M).astype(int)),
                int(angle // (np.pi / KEY_ANGLE_BINS)) % KEY_ANGLE_BINS)


def split_parts(uv: np.ndarray, cell: float = PART_CELL_M) -> list[np.ndarray]:
    """Index arrays of the connected parts of planar points: points in touching grid cells (8-neighbourhood)."""
    cells = np.floor(uv / cell).astype(np.int64)
    keys = {tuple(c) for c in cells}
    label: dict[tuple, int] = {}
    for start in sorted(keys):
        if start in label:
            continue
        label[start] = len(set(label.values()))
        stack = [start]
        while stack:
            cx, cy = stack.pop()
            for dx in (-1, 0, 1):
                for dy in (-1, 0, 1):
                    neighbour = (cx + dx, cy + dy)
                    if neighbour in keys and neighbour not in label:
                        label[neighbour] = label[start]
                        stack.append(neighbour)
    ids = np.array([label[tuple(c)] for c in cells])
    return [np.flatnonzero(ids == k) for k in range(ids.max() + 1)] if len(ids) else []


def part_axes(uv: np.ndarray) -> tuple[np.ndarray, float, float]:
    """(long axis unit in the plane, length, width) of a part's points (5th-95th percentiles)."""
    centred = uv - uv.mean(0)
    if len(uv) < 2 or not np.any(centred):
        return np.array([0.0, 1.0]), 0.0, 0.0
    _, vectors = np.linalg.eigh(centred.T @ centred)
    long_axis = vectors[:, 1]
    along, across = centred @ long_axis, centred @ vectors[:, 0]
    length = float(np.subtract(*np.percentile(along, [95, 5])))
    width = float(np.subtract(*np.percentile(across, [95, 5])))
    return long_axis, length, width


def grasp_candidates(handle_pts: np.ndarray, normal: np.ndarray, face: float | None) -> list[GraspCandidate]:
    """Ranked grasps of a handle: for every part of its outer layer, the middle with the fingers opening across
    it, the ends of a long part, the other orientation of a squat part. Ranked by room behind the part (up to
    FINGER_ROOM_M, beyond which all are alike), then its size; an end comes after its part's middle. Empty when
    no point stands off the face."""
    pts = np.asarray(handle_pts, dtype=np.float64)
    if len(pts) == 0:
        return []
    lateral, up = lateral_axis(normal), UP
    depth = pts @ normal
    standing = pts[depth > face + MIN_STANDOFF_M] if face is not None else pts
    if len(standing) < MIN_PART_POINTS:
        return []
    origin = standing.mean(0)
    uv_all = np.column_stack([standing @ lateral, standing @ up])
    candidates = []
    for part in split_parts(uv_all):
        if len(part) < MIN_PART_POINTS:
            continue
        part_pts = standing[part]
        part_depth = part_pts @ normal
        outer = float(part_depth.max())
        points = part_pts[part_depth > outer - OUTER_LAYER_M]  # the part's outer layer: what the pads close on
        plane = uv_all[part][part_depth > outer - OUTER_LAYER_M]
        long_axis, length, width = part_axes(plane)
        middle = 0.5 * (np.percentile(plane, 5, axis=0) + np.percentile(plane, 95, axis=0))
        standoff = outer - face if face is not None else outer - float((standing @ normal).min())

        def at(uv_point: np.ndarray, outer: float = outer) -> np.ndarray:
            return uv_point[0] * lateral + uv_point[1] * up + outer * normal

        def in_3d(direction: np.ndarray) -> np.ndarray:
            return (direction[0] * lateral + direction[1] * up) / max(np.linalg.norm(direction), 1e-9)

        common = dict(standoff=float(standoff), points=len(points), length=length, origin=origin)
        if length < SQUAT_ASPECT * max(width, 1e-6):  # a knob: no long axis to go by, the face's axes instead
            extent = np.percentile(plane, 95, axis=0) - np.percentile(plane, 5, axis=0)
            first = np.array([0.0, 1.0]) if extent[0] >= extent[1] else np.array([1.0, 0.0])
            candidates.append(GraspCandidate(at(middle), in_3d(first), "across", **common))
            candidates.append(GraspCandidate(at(middle), in_3d(first[::-1]), "turned", **common))
            continue
        across = np.array([-long_axis[1], long_axis[0]])
        candidates.append(GraspCandidate(at(middle), in_3d(across), "across", **common))
        if length > LONG_PART_M:
            for end in (1.0, -1.0):
                offset = end * (0.5 * length - END_INSET_M) * long_axis
                candidates.append(GraspCandidate(at(middle + offset), in_3d(across), "end", **common))
    order = {"across": 0, "turned": 1, "end": 2}
    return sorted(candidates, key=lambda c: (-min(c.standoff, FINGER_ROOM_M), -c.points, order[c.kind]))


def untried(candidates: list[GraspCandidate], tried: set) -> list[GraspCandidate]:
    """The candidates not yet tried, in rank order: a grasp is tried once, whatever happened to it."""
    return [c for c in candidates if c.key() not in tried]
