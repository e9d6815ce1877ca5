"""Geometry read back from SAPIEN objects: collision AABBs, render-shape boxes, sampled surface points."""
from __future__ import annotations

import numpy as np
import sapien


def _box_corners(half: np.ndarray) -> np.ndarray:
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=np.float64)
    return signs * half


def collision_shape_vertices(shape) -> np.ndarray:
    """Vertices of one collision shape in its owner's (link/actor) frame."""
    if isinstance(shape, sapien.physx.PhysxCollisionShapeBox):
        local = _box_corners(np.asarray(shape.half_size))
    elif isinstance(shape, sapien.physx.PhysxCollisionShapeConvexMesh):
        local = np.asarray(shape.vertices) * np.asarray(shape.scale)
    elif isinstance(shape, sapien.physx.PhysxCollisionShapeSphere):
        local = _box_corners(np.full(3, shape.radius))
    elif isinstance(shape, (sapien.physx.PhysxCollisionShapeCapsule, sapien.physx.PhysxCollisionShapeCylinder)):
        local = _box_corners(np.array([shape.half_length + shape.radius, shape.radius, shape.radius]))
    else:
        return np.zeros((0, 3))
    return transform_points(shape.local_pose, local)


def transform_points(pose: sapien.Pose, pts: np.ndarray) -> np.ndarray:
    m = pose.to_transformation_matrix()
    return pts @ m[:3, :3].T + m[:3, 3]


def body_collision_vertices(component, frame_pose: sapien.Pose | None = None) -> np.ndarray:
    """All collision vertices of a rigid component, in the world, or in `frame_pose` if given."""
    parts = [collision_shape_vertices(s) for s in component.collision_shapes]
    pts = np.concatenate(parts) if parts else np.zeros((0, 3))
    world = transform_points(component.entity_pose, pts)
    if frame_pose is None:
        return world
    return transform_points(frame_pose.inv(), world)


def articulation_aabb(px_art) -> tuple[np.ndarray, np.ndarray]:
    pts = np.concatenate([body_collision_vertices(l) for l in px_art.links])
    return pts.min(0), pts.max(0)


def local_aabb(component) -> tuple[np.ndarray, np.ndarray]:
    pts = body_collision_vertices(component, component.entity_pose)
    return pts.min(0), pts.max(0)


def render_shapes(entity) -> list:
    body = entity.find_component_by_type(sapien.render.RenderBodyComponent)
    return list(body.render_shapes) if body is not None else []


def render_shape_vertices(shape) -> np.ndarray:
    """Vertices of a render shape in its entity's frame (meshes and primitives)."""
    if isinstance(shape, sapien.render.RenderShapeTriangleMesh):
        pts = np.concatenate([np.asarray(p.vertices) for p in shape.parts]) * np.asarray(shape.scale)
    elif isinstance(shape, sapien.render.RenderShapeBox):
        pts = _box_corners(np.asarray(shape.half_size))
    elif isinstance(shape, sapien.render.RenderShapeSphere):
        pts = _box_corners(np.full(3, shape.radius))
    else:
        return np.zeros((0, 3))
    return transform_points(shape.local_pose, pts)


def named_shape_boxes(entity, name_part: str, margin: float) -> np.ndarray:
    """(M, 2, 3) entity-frame AABBs (min, max) of the render shapes whose name contains `name_part`."""
    boxes = []
    for shape in render_shapes(entity):
        if name_part in shape.name:
            v = render_shape_vertices(shape)
            if len(v):
                boxes.append([v.min(0) - margin, v.max(0) + margin])
    return np.asarray(boxes, dtype=np.float64).reshape(-1, 2, 3)


def points_in_boxes(pts_local: np.ndarray, boxes: np.ndarray) -> np.ndarray:
    # one axis at a time over whole columns: np.all over rows of 3 loops 3 elements at a time (6x slower)
    inside = np.zeros(len(pts_local), dtype=bool)
    for lo, hi in boxes:
        box = (pts_local[:, 0] >= lo[0]) & (pts_local[:, 0] <= hi[0])
        for axis in (1, 2):
            box &= pts_local[:, axis] >= lo[axis]
            box &= pts_local[:, axis] <= hi[axis]
        inside |= box
    return inside


def sample_render_surface(entity, n: int, rng: np.random.RandomState, name_part: str | None = None) -> np.ndarray:
    """Uniform surface samples (entity frame) of an entity's render meshes, optionally filtered by shape name."""
    tris = []
    for shape in render_shapes(entity):
        if name_part is not None and name_part not in shape.name:
            continue
        if isinstance(shape, sapien.render.RenderShapeTriangleMesh):
            for part in shape.parts:
                v = transform_points(shape.local_pose, np.asarray(part.vertices) * np.asarray(shape.scale))
                tris.append(v[np.asarray(part.triangles)])
        else:
            v = render_shape_vertices(shape)
            if len(v) == 8:  # a box: use its corners as stand-in samples
                tris.append(np.stack([v[[0, 1, 2]], v[[5, 6, 7]]]))
    if not tris:
        return np.zeros((0, 3))
    t = np.concatenate(tris)
    area = 0.5 * np.linalg.norm(np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]), axis=1)
    if area.sum() <= 0:
        return t.reshape(-1, 3)[:n]
    idx = rng.choice(len(t), size=n, p=area / area.sum())
    u, v = rng.rand(n, 1), rng.rand(n, 1)
    flip = (u + v) > 1
    u, v = np.where(flip, 1 - u, u), np.where(flip, 1 - v, v)
    tri = t[idx]
    return tri[:, 0] + u * (tri[:, 1] - tri[:, 0]) + v * (tri[:, 2] - tri[:, 0])


def yaw_of(pose: sapien.Pose) -> float:
    m = pose.to_transformation_matrix()
    return float(np.arctan2(m[1, 0], m[0, 0]))


def quat_from_yaw(yaw: float) -> np.ndarray:
    return np.array([np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)])


def quat_multiply(a, b) -> np.ndarray:
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return np.array([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2, w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                     w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2, w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2])


def pad(v: np.ndarray, n: int) -> np.ndarray:
    out = np.zeros(n, dtype=np.float64)
    out[: min(len(v), n)] = v[:n]
    return out


def rigid_state(component) -> np.ndarray:
    """13-D [p, q(wxyz), v, w] of a rigid body."""
    pose = component.entity_pose
    return np.concatenate([pose.p, pose.q, component.linear_velocity, component.angular_velocity])


def set_group2_bit(shape, bit: int) -> None:
    """Set a bit of collision-group word 2: two shapes sharing a word-2 bit never collide (SAPIEN/PhysX rule)."""
    g = shape.get_collision_groups()
    g[2] |= 1 << bit
    shape.set_collision_groups(g)
